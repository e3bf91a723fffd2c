// `magloc sim study` on the real binary: a tiny grid run in two shards and merged gives what
// the unsharded run gives (JSON and table), and merges of parts that are not one whole grid
// are usage errors (exit 2). Lockstep, seeded.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace {

struct Result {
  int status = -1;
  std::string out;
};

Result Magloc(const std::string& args) {
  const std::string cmd = std::string(MAGLOC_BIN) + " " + args + " 2>/dev/null";
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  while (std::fgets(buf, sizeof(buf), p) != nullptr) r.out += buf;
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

nlohmann::json Parse(const std::string& text) {
  auto j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << text;
  return j;
}

/// The wall-clock figure of a run (lockstep speed) is the only key that may differ.
nlohmann::json WithoutWallClock(nlohmann::json study) {
  for (auto& c : study["cells"]) c.erase("realtime_factor");
  return study;
}

const char* kGrid =
    "sim study --sensors hmc5983,future --errors none --coil-models physical --alternation "
    "off,on --allocation-rows 6 --estimators kalman --heights-mm 20 --path hold --duration 0.2 "
    "--seed 1";

std::string OtherGrid() {
  std::string g = kGrid;
  const std::string from = "--heights-mm 20";
  g.replace(g.find(from), from.size(), "--heights-mm 40");
  return g;
}

class StudyCli : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/magloc_study_cli_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    std::system(("rm -rf '" + dir_ + "'").c_str());
  }
  std::string dir_;
};

TEST_F(StudyCli, TwoShardsMergeToTheUnshardedRun) {
  const Result whole = Magloc(std::string(kGrid) + " --json");
  ASSERT_EQ(whole.status, 0) << whole.out;
  const nlohmann::json w = Parse(whole.out);
  ASSERT_EQ(w["cells"].size(), 4u);
  const std::string p0 = dir_ + "/part0.json", p1 = dir_ + "/part1.json";
  ASSERT_EQ(Magloc(std::string(kGrid) + " --shard 0/2 --out " + p0).status, 0);
  ASSERT_EQ(Magloc(std::string(kGrid) + " --shard 1/2 --out " + p1).status, 0);
  for (int i = 0; i < 2; ++i) {
    std::ifstream f(i == 0 ? p0 : p1);
    std::stringstream ss;
    ss << f.rdbuf();
    const nlohmann::json part = Parse(ss.str());
    EXPECT_EQ(part["shard"]["index"], i);
    EXPECT_EQ(part["shard"]["count"], 2);
    ASSERT_EQ(part["cells"].size(), 2u);
    for (const auto& c : part["cells"]) EXPECT_EQ(c["cell"]["index"].get<int>() % 2, i);
  }
  const Result merged = Magloc("sim study --json --merge " + p1 + " " + p0);
  ASSERT_EQ(merged.status, 0) << merged.out;
  EXPECT_EQ(WithoutWallClock(Parse(merged.out)), WithoutWallClock(w));
  // The table too (it carries no wall-clock figure).
  const Result table = Magloc(kGrid);
  const Result merged_table = Magloc("sim study --merge " + p0 + " " + p1);
  ASSERT_EQ(table.status, 0);
  ASSERT_EQ(merged_table.status, 0);
  EXPECT_EQ(merged_table.out, table.out);
  // The verdicts differ between cells (the test can tell a merge that shuffled them): the
  // HMC5983 without alternation saturates and falls within 0.2 s, the others hold.
  bool any_stable = false, any_fell = false;
  for (const auto& c : w["cells"]) (c["stable"].get<bool>() ? any_stable : any_fell) = true;
  EXPECT_TRUE(any_stable && any_fell) << table.out;
}

TEST_F(StudyCli, IncompleteOrMixedPartsAreUsageErrors) {
  const std::string p0 = dir_ + "/part0.json", q1 = dir_ + "/other1.json";
  ASSERT_EQ(Magloc(std::string(kGrid) + " --shard 0/2 --out " + p0).status, 0);
  EXPECT_EQ(Magloc("sim study --merge " + p0).status, 2);          // Shard 1/2 missing.
  EXPECT_EQ(Magloc("sim study --merge " + p0 + " " + p0).status, 2);  // Shard 0/2 twice.
  ASSERT_EQ(Magloc(OtherGrid() + " --shard 1/2 --out " + q1).status, 0);
  EXPECT_EQ(Magloc("sim study --merge " + p0 + " " + q1).status, 2);  // Another grid.
  EXPECT_EQ(Magloc("sim study --merge " + p0 + " --sensors future").status, 2);
  EXPECT_EQ(Magloc("sim study --merge " + p0 + " --seed 2").status, 2);  // The grid's own.
  EXPECT_EQ(Magloc(std::string(kGrid) + " --shard 2/2").status, 2);
  EXPECT_EQ(Magloc("sim study --allocation-rows 4,5").status, 2);
  EXPECT_EQ(Magloc("sim study --merge " + dir_ + "/nonexistent.json").status, 2);
}

}  // namespace
