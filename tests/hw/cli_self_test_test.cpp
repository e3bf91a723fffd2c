// `magloc sensors --source serial:PATH --self-test` against `magloc virtual-board` on a real pty,
// as a lab would run it at bring-up: one chip with a weak bias strap, one not fitted. The
// faulty chip is reported as failing with its measured response, the absent one by name, the
// rest pass with the datasheet's nominal response, and the exit status is 1; a healthy board
// gives exit status 0.
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"

namespace magloc {
namespace {

using test::RunShell;

// `magloc virtual-board --link DIR/due EXTRA...`, stopped with SIGTERM when destroyed.
class Board {
 public:
  explicit Board(const std::vector<std::string>& extra) : link_(dir_.Path("due")) {
    std::vector<std::string> args = {MAGLOC_BIN, "virtual-board", "--link", link_};
    args.insert(args.end(), extra.begin(), extra.end());
    process_ = std::make_unique<test::ChildProcess>(args);
    ready_ = dir_.ok() && process_->ok() && test::WaitForPath(link_);
  }
  bool ready() const { return ready_; }
  const std::string& link() const { return link_; }

 private:
  test::TempDir dir_{"magloc_selftest_"};
  std::string link_;
  std::unique_ptr<test::ChildProcess> process_;
  bool ready_ = false;
};

TEST(CliSelfTest, FaultyAndAbsentChipsOnTheVirtualBoard) {
  // The magnet far away: the self-test wants no saturating field (datasheet).
  Board board({"--magnet", "0,0,400,0,0,1", "--absent", "7", "--faulty-bias", "5"});
  ASSERT_TRUE(board.ready()) << "the board never made its link";
  const std::string cmd = std::string(MAGLOC_BIN) + " sensors --source serial:" + board.link() +
                          " --self-test";
  const test::CliResult r = RunShell(cmd + " 2>&1");
  const std::string& out = r.out;
  EXPECT_EQ(r.status, 1) << out;
  EXPECT_NE(out.find("bias-strap self-test at gain 5 (390 LSB/Ga): pass = every axis in "
                     "243..575 LSB"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("     5  FAIL      13"), std::string::npos) << out;
  EXPECT_NE(out.find("     7  absent"), std::string::npos) << out;
  EXPECT_NE(out.find("     0  pass      45"), std::string::npos) << out;
  EXPECT_NE(out.find("self-test: 14 pass, 1 fail, 1 absent (7)"), std::string::npos) << out;
  EXPECT_NE(out.find("magloc: sensors: --self-test: 1 of 15 sensors failed"), std::string::npos)
      << out;

  // The same as JSON: every sensor listed once, the faulty one's response out of the window.
  const test::CliResult rj = RunShell(cmd + " --json");
  EXPECT_EQ(rj.status, 1) << rj.err;
  const nlohmann::json j = nlohmann::json::parse(rj.out);
  EXPECT_EQ(j["limits_lsb"], nlohmann::json::array({243, 575}));
  ASSERT_EQ(j["sensors"].size(), 16u);
  for (int s = 0; s < 16; ++s) {
    const nlohmann::json& e = j["sensors"][static_cast<size_t>(s)];
    EXPECT_EQ(e["index"].get<int>(), s);
    const std::string want = s == 5 ? "fail" : s == 7 ? "absent" : "pass";
    EXPECT_EQ(e["result"].get<std::string>(), want) << s;
    if (s == 7) continue;
    for (int a = 0; a < 3; ++a) {
      const int v = e["response_lsb"][static_cast<size_t>(a)].get<int>();
      const int nominal = a == 2 ? 421 : 452;
      EXPECT_NEAR(v, s == 5 ? 0.3 * nominal : nominal, 1.5) << s << " " << a;
    }
  }
  EXPECT_EQ(j["failed"].get<int>(), 1);
  EXPECT_EQ(j["absent"], nlohmann::json::array({7}));
}

TEST(CliSelfTest, HealthyBoardPasses) {
  Board board({"--magnet", "0,0,400,0,0,1", "--no-self-test"});
  ASSERT_TRUE(board.ready());
  const test::CliResult r = RunShell(std::string(MAGLOC_BIN) +
                                     " sensors --source serial:" + board.link() + " --self-test");
  EXPECT_EQ(r.status, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("self-test: 16 pass, 0 fail, 0 absent\n"), std::string::npos) << r.out;
}

TEST(CliSelfTest, BadFlagIsAUsageError) {
  const test::CliResult r = test::RunMagloc("virtual-board --link /tmp/unused --faulty-bias 16");
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("--faulty-bias: '16' is not a sensor index 0..15"), std::string::npos)
      << r.err;
  const test::CliResult both =
      test::RunMagloc("sensors --source serial:/nonexistent --self-test --once");
  EXPECT_EQ(both.status, 2) << both.err;
}

}  // namespace
}  // namespace magloc
