// `magloc sim study` on the real binary: a tiny grid run in two shards and merged gives what
// the unsharded run gives (JSON and table), and merges of parts that are not one whole grid
// are usage errors (exit 2). Lockstep, seeded.
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"

namespace {

using magloc::test::CliResult;
using magloc::test::RunMagloc;
using magloc::test::TempDir;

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
    "sim study --sensors future --errors none,realistic --coil-models physical --alternation "
    "off,on --allocation-rows 6 --estimators kalman --heights-mm 20 --path hold --duration 0.2 "
    "--seed 1";

std::string OtherGrid() {
  std::string g = kGrid;
  const std::string from = "--heights-mm 20";
  g.replace(g.find(from), from.size(), "--heights-mm 40");
  return g;
}

TEST(StudyCli, TwoShardsMergeToTheUnshardedRun) {
  TempDir dir("magloc_study_cli_");
  ASSERT_TRUE(dir.ok());
  const CliResult whole = RunMagloc(std::string(kGrid) + " --json");
  ASSERT_EQ(whole.status, 0) << whole.err;
  const nlohmann::json w = Parse(whole.out);
  ASSERT_EQ(w["cells"].size(), 4u);
  const std::string p0 = dir.Path("part0.json"), p1 = dir.Path("part1.json");
  ASSERT_EQ(RunMagloc(std::string(kGrid) + " --shard 0/2 --out " + p0).status, 0);
  ASSERT_EQ(RunMagloc(std::string(kGrid) + " --shard 1/2 --out " + p1).status, 0);
  for (int i = 0; i < 2; ++i) {
    const nlohmann::json part = Parse(magloc::test::ReadFile(i == 0 ? p0 : p1));
    EXPECT_EQ(part["shard"]["index"], i);
    EXPECT_EQ(part["shard"]["count"], 2);
    ASSERT_EQ(part["cells"].size(), 2u);
    for (const auto& c : part["cells"]) EXPECT_EQ(c["cell"]["index"].get<int>() % 2, i);
  }
  const CliResult merged = RunMagloc("sim study --json --merge " + p1 + " " + p0);
  ASSERT_EQ(merged.status, 0) << merged.err;
  EXPECT_EQ(WithoutWallClock(Parse(merged.out)), WithoutWallClock(w));
  // The table too (it carries no wall-clock figure).
  const CliResult table = RunMagloc(kGrid);
  const CliResult merged_table = RunMagloc("sim study --merge " + p0 + " " + p1);
  ASSERT_EQ(table.status, 0) << table.err;
  ASSERT_EQ(merged_table.status, 0) << merged_table.err;
  EXPECT_EQ(merged_table.out, table.out);
  // The verdicts differ between cells (the test can tell a merge that shuffled them): the
  // physical model with the realistic coil error and no alternation falls within 0.2 s (the
  // residual gate rejects its poses), the others hold. (The HMC5983 without alternation fell
  // here while its overload offsets outlived the next measurement's set/reset.)
  bool any_stable = false, any_fell = false;
  for (const auto& c : w["cells"]) (c["stable"].get<bool>() ? any_stable : any_fell) = true;
  EXPECT_TRUE(any_stable && any_fell) << table.out;
}

TEST(StudyCli, IncompleteOrMixedPartsAreUsageErrors) {
  TempDir dir("magloc_study_cli_");
  ASSERT_TRUE(dir.ok());
  const std::string p0 = dir.Path("part0.json"), q1 = dir.Path("other1.json");
  ASSERT_EQ(RunMagloc(std::string(kGrid) + " --shard 0/2 --out " + p0).status, 0);
  EXPECT_EQ(RunMagloc("sim study --merge " + p0).status, 2);             // Shard 1/2 missing.
  EXPECT_EQ(RunMagloc("sim study --merge " + p0 + " " + p0).status, 2);  // Shard 0/2 twice.
  ASSERT_EQ(RunMagloc(OtherGrid() + " --shard 1/2 --out " + q1).status, 0);
  EXPECT_EQ(RunMagloc("sim study --merge " + p0 + " " + q1).status, 2);  // Another grid.
  EXPECT_EQ(RunMagloc("sim study --merge " + p0 + " --sensors future").status, 2);
  EXPECT_EQ(RunMagloc("sim study --merge " + p0 + " --seed 2").status, 2);  // The grid's own.
  EXPECT_EQ(RunMagloc(std::string(kGrid) + " --shard 2/2").status, 2);
  EXPECT_EQ(RunMagloc("sim study --allocation-rows 4,5").status, 2);
  EXPECT_EQ(RunMagloc("sim study --merge " + dir.Path("nonexistent.json")).status, 2);
}

}  // namespace
