// The live coil test, as a lab runs it, rehearsed on the virtual board: `magloc virtual-board
// --plant --plant-magnet absent|held` (the amplifiers and the plant behind the firmware core,
// over udpm on loopback) and `magloc coil-test --source serial:PTY --run without|with`, then
// `coil-test --analyze WITHOUT --analyze WITH`. The plant's coils differ from the model
// (realistic error): the empirical model from the two runs must fit the pair steps better
// than the physical one, and localize the held magnet at the Optotrak's pose.
#include <unistd.h>

#include <cmath>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"
#include "magloc/core/rig.h"

namespace magloc {
namespace {

using nlohmann::json;

// A group and a port of this test process's own, so no other run on the machine mixes in.
const std::string kUrl =
    "udpm://239.255.76.72:" + std::to_string(20000 + ::getpid() % 20000) + "?ttl=0";

// 5 levels per coil (-0.8, -0.4, 0, 0.4, 0.8 A), 3 frames each: 270 steps, ~12 s a run.
const std::string kQuick = " --max-A 0.8 --step-A 0.4 --frames-per-step 3";

json RunLive(const test::TempDir& dir, const std::string& magnet, const std::string& run) {
  const std::string link = dir.Path("due_" + run);
  test::ChildProcess board({MAGLOC_BIN, "virtual-board", "--link", link, "--plant",
                            "--plant-magnet", magnet, "--lcm", kUrl, "--no-self-test"},
                           dir.Path("board_" + run + ".err"));
  EXPECT_TRUE(board.ok());
  EXPECT_TRUE(test::WaitForPath(link)) << "the board never made its link";
  const test::CliResult r =
      test::RunMagloc("coil-test --source serial:" + link + " --run " + run + " --lcm '" + kUrl +
                      "' --out " + dir.Path(run + ".lcmlog") + kQuick + " --json");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(board.Stop(), 0) << test::ReadFile(dir.Path("board_" + run + ".err"));
  return json::parse(r.out, nullptr, false);
}

TEST(CoilTestCli, TheTwoLiveRunsOnTheVirtualBoardGiveAnEmpiricalModelBetterThanThePhysical) {
  test::TempDir dir("magloc_coil_test_");
  ASSERT_TRUE(dir.ok());
  for (const auto& [magnet, run] : {std::pair<std::string, std::string>{"absent", "without"},
                                    std::pair<std::string, std::string>{"held", "with"}}) {
    SCOPED_TRACE(run);
    const json j = RunLive(dir, magnet, run);
    ASSERT_FALSE(j.is_discarded());
    EXPECT_TRUE(j["completed"].get<bool>()) << j.dump();
    EXPECT_EQ(j["steps"].get<int>(), 270);
    EXPECT_EQ(j["steps_total"].get<int>(), 270);
    EXPECT_EQ(j["frames"].get<int>(), 810);
    EXPECT_GT(j["frames_settling"].get<int>(), 0);
    // Every frame taken with the flowing currents (MAGLOC_CURRENTS_MEASURED) the step's.
    EXPECT_LE(j["current_check"]["worst_current_error_A"].get<double>(), 0.05);
  }
  const test::CliResult a = test::RunMagloc("coil-test --analyze " + dir.Path("without.lcmlog") +
                                            " --analyze " + dir.Path("with.lcmlog") + " --json");
  ASSERT_EQ(a.status, 0) << a.err;
  const json j = json::parse(a.out);
  EXPECT_EQ(j["steps"]["without_magnet"].get<int>(), 270);
  EXPECT_EQ(j["steps"]["with_magnet"].get<int>(), 270);
  const json& rel = j["relative_error"];
  for (const char* run : {"without_magnet", "with_magnet"}) {
    const double phys = rel["physical"][run]["overall"].get<double>();
    const double emp = rel["empirical"][run]["overall"].get<double>();
    EXPECT_LT(emp, 0.5 * phys) << run;
    EXPECT_LT(emp, 0.05) << run;  // 5 levels, 1 LSB = 4.3 mG quantization
  }
  // The held magnet: the Optotrak's pose is the plant's launch fixture (the start of the
  // default circle, 40 mm above the coil tops), and the empirical model localizes it.
  const Rig rig = LoadRig(DefaultRigPath());
  const json& loc = j["localization"]["empirical"];
  EXPECT_NEAR(loc["truth_mm"][2].get<double>(), 1e3 * rig.coil_top_z_m() + 40.0, 0.1);
  EXPECT_EQ(loc["failed"].get<int>(), 0);
  EXPECT_LT(loc["median_position_error_mm"].get<double>(), 2.0);
  EXPECT_GT(j["localization"]["physical"]["median_position_error_mm"].get<double>(),
            loc["median_position_error_mm"].get<double>());

  // The control: the run without the magnet alone has no with-magnet steps.
  const test::CliResult w =
      test::RunMagloc("coil-test --analyze " + dir.Path("without.lcmlog") + " --json");
  ASSERT_EQ(w.status, 0) << w.err;
  EXPECT_EQ(json::parse(w.out)["steps"]["with_magnet"].get<int>(), 0);
}

TEST(CoilTestCli, ALiveRunNeedsItsRunABoardAndLeavesNoLogWhenNothingWasRecorded) {
  test::TempDir dir("magloc_coil_test_");
  ASSERT_TRUE(dir.ok());
  const std::string out = dir.Path("x.lcmlog");
  const test::CliResult no_run =
      test::RunMagloc("coil-test --source serial:" + dir.Path("due") + " --out " + out);
  EXPECT_EQ(no_run.status, 2);
  EXPECT_NE(no_run.err.find("--run"), std::string::npos) << no_run.err;
  const test::CliResult no_board = test::RunMagloc("coil-test --source serial:" + dir.Path("due") +
                                                   " --run without --out " + out);
  EXPECT_EQ(no_board.status, 1);
  EXPECT_NE(no_board.err.find("No such file"), std::string::npos) << no_board.err;
  const test::CliResult too_much = test::RunMagloc("coil-test --source serial:" + dir.Path("due") +
                                                   " --run without --max-A 5 --out " + out);
  EXPECT_EQ(too_much.status, 2);
  EXPECT_NE(too_much.err.find("beyond coil 0's limit of 4 A"), std::string::npos) << too_much.err;
  // A board but no amplifier bridge on the bus: nothing flows, the run stops saying so.
  {
    const std::string link = dir.Path("lonely_due");
    test::ChildProcess board({MAGLOC_BIN, "virtual-board", "--link", link, "--no-self-test"});
    ASSERT_TRUE(board.ok());
    ASSERT_TRUE(test::WaitForPath(link));
    const test::CliResult no_bridge =
        test::RunMagloc("coil-test --source serial:" + link + " --run without --lcm '" + kUrl +
                        "' --out " + out + kQuick);
    EXPECT_EQ(no_bridge.status, 1);
    EXPECT_NE(no_bridge.err.find("is the amplifier bridge running?"), std::string::npos)
        << no_bridge.err;
    EXPECT_NE(no_bridge.err.find("nothing recorded"), std::string::npos) << no_bridge.err;
    EXPECT_FALSE(test::PathExists(out));
    EXPECT_EQ(board.Stop(), 0);
  }
  const test::CliResult sim_run = test::RunMagloc("coil-test --source sim --run with --out " + out);
  EXPECT_EQ(sim_run.status, 2);
  EXPECT_FALSE(test::PathExists(out));
}

}  // namespace
}  // namespace magloc
