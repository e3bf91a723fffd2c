// The hardware loop rehearsed end to end, as two processes on one machine:
//   magloc virtual-board --link PATH --plant --lcm URL     (the plant behind the firmware core)
//   magloc levitate --sensors serial:PATH --coils lcm --tracker lcm --lcm URL --duration 5
// The frames go through the firmware core, the 107-byte frames (the second test: the wide
// frames of the future sensor), the pty and the decoder; the
// currents and the Optotrak over udpm on loopback. Stability is checked against the plant's
// MAGLOC_TRUTH (levitate scores against it). Real time on a shared machine: the loop asks for
// the 6th allocation row, as `demo` does, so the tilt is passively stable and a control cycle
// lost to the hypervisor costs micrometres rather than the magnet (with 5 rows the tilt mode is
// +193 /s, e-folding in 5 ms). 0.3 mT along the axis, not the default 1 mT: at this height 1 mT
// needs the full 4 A at hover (11 % of cycles infeasible, current steps of 8 A), 0.3 mT 3.4 A
// with the fastest open-loop mode at +39 /s (30 s runs, 2026-12-18). When the run still missed
// many deadlines, or
// the plant bridge stalled, the test is skipped with the figures, so a slow machine alone
// cannot fail it.
#include <cctype>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"

namespace {

// A multicast group of its own and a port per test process, so neither a demo on the default
// group nor another run of this suite on the same machine (a plant bridge publishing
// MAGLOC_CURRENTS_MEASURED) can mix in.
const std::string kUrl =
    "udpm://239.255.76.69:" + std::to_string(20000 + ::getpid() % 20000) + "?ttl=0";

using magloc::test::ChildProcess;
using magloc::test::RunShell;
using magloc::test::TempDir;
using magloc::test::WaitForPath;

/// More than 10 control deadlines missed (12.5 ms of control lost against a tilt that e-folds
/// in 4-5 ms; healthy runs here miss 0-5): the machine decided.
std::string TooSlow(const nlohmann::json& j) {
  const long cycles = j["deadlines"]["cycles"].get<long>();
  const long skipped = j["deadlines"]["skipped_cycles"].get<long>();
  if (skipped > 10) {
    return "machine too slow for real time: " + std::to_string(skipped) + " of " +
           std::to_string(cycles + skipped) + " control deadlines missed";
  }
  return "";
}

/// The plant bridge's own stalls ("N resyncs" in its last line): a plant that stopped in time
/// while the controller ran on is the machine, not the loop.
long PlantResyncs(const std::string& log_path) {
  std::ifstream in(log_path);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string log = ss.str();
  const std::size_t at = log.rfind(" resyncs");
  if (at == std::string::npos) return 0;
  std::size_t b = at;
  while (b > 0 && std::isdigit(static_cast<unsigned char>(log[b - 1])) != 0) --b;
  return b < at ? std::stol(log.substr(b, at - b)) : 0;
}

TEST(HardwareLoopTest, LevitatesThroughTheVirtualBoardAndTheBusForFiveSeconds) {
  TempDir dir("magloc_loop_");
  ASSERT_TRUE(dir.ok());
  const std::string link = dir.Path("due"), board_log = dir.Path("board.log");
  ChildProcess board({MAGLOC_BIN, "virtual-board", "--link", link, "--plant", "--lcm", kUrl,
                      "--path", "circle", "--coil-model-error", "realistic", "--no-self-test"},
                     board_log);
  ASSERT_TRUE(board.ok());
  ASSERT_TRUE(WaitForPath(link)) << "the board never made its link";
  const magloc::test::CliResult run =
      RunShell(std::string(MAGLOC_BIN) + " levitate --sensors serial:" + link +
               " --coils lcm --tracker lcm --lcm '" + kUrl +
               "' --localizer optotrak --alongside maglev --path circle --duration 5 "
               "--allocation-rows 6 --field-along-axis-mT 0.3 --json");
  const int board_status = board.Stop();
  const long plant_resyncs = PlantResyncs(board_log);
  const std::string& out = run.out;
  const int status = run.status;
  ASSERT_FALSE(out.empty()) << "levitate printed nothing (status " << status << ")";
  const nlohmann::json j = nlohmann::json::parse(out);
  if (!j["stable"].get<bool>()) {
    std::string slow = TooSlow(j);
    if (slow.empty() && plant_resyncs > 0) {
      slow = "machine too slow for real time: the plant bridge stalled " +
             std::to_string(plant_resyncs) + " times";
    }
    if (!slow.empty()) GTEST_SKIP() << slow << "; " << j["failure"].get<std::string>();
  }
  // On a failure, the figures that say whether the machine or the loop decided it.
  EXPECT_TRUE(j["stable"].get<bool>())
      << j["failure"].get<std::string>() << "\ndeadlines: " << j["deadlines"].dump()
      << "\nenvironment: " << j["environment"].dump() << "\nplant bridge resyncs: " << plant_resyncs
      << "\nlevitate stderr: " << run.err << "\nboard: " << magloc::test::ReadFile(board_log);
  EXPECT_EQ(status, 0) << run.err;
  EXPECT_EQ(board_status, 0);
  // Scored against the plant's truth, not the controller's own estimate.
  EXPECT_TRUE(j["truth_scored"].get<bool>());
  EXPECT_GE(j["sim_time_s"].get<double>(), 4.9);
  EXPECT_LT(j["tracking_error_mm"]["rms"].get<double>(), 1.0);
  // The live frames reached the maglev localizer through the pty and the decoder.
  EXPECT_GT(j["frames"].get<long>(), 300);  // ~150 Hz for 5 s
  EXPECT_GT(j["localization_error_mm"]["maglev"]["estimates"].get<long>(), 300);
  // The Optotrak bridge's poses reached the loop: nominally 4000 (800 Hz for 5 s); a CI
  // rehearsal delivered 2854 of a stable run, so the bound asks only for well over a third.
  EXPECT_GT(j["localization_error_mm"]["optotrak"]["estimates"].get<long>(), 1500);
  EXPECT_EQ(j["watchdog_trips"].get<int>(), 0);
}

// Maglev in the loop with the future sensor, over the wide frames: the virtual board's 16
// simulated future sensors (+-100 G, 0.05 mG, 1 kHz, 1 ms windows) behind the firmware core,
// 228-byte frames carrying each window's time and length, the pty, the decoder; the
// controller follows the maglev localizer, which subtracts G times the measured currents
// averaged over each frame's window. That subtraction must be right to about 1e-4 of the coil
// field, so the rehearsal removes what the pty cannot give: the coils are exact (no coil-model
// error), the board's clock is the host's (--host-clock: a synchronized board; mapping a free
// board clock from arrival times is off by the link's smallest delay), the sensors read the
// plant's history 0.5 ms back, exactly averaged over their windows, and the amplifier bridge
// reports every plant step (8 kHz). Same skip policy as above, plus the bridge's currents
// stalling (more than 10 windows still uncovered after the monitor's 4 ms wait).
//
// It was disabled until 2026-12-22: it fell in most attempts on this 2-core machine under
// load, in the pick-up, because liblcm's reader threads (one per LCM device, started when it
// subscribes) ran SCHED_OTHER beside the loop's SCHED_FIFO threads and the CPU hogs, so the
// measured currents came late and the localizer waited for them or went without. With the LCM
// devices built under runtime::ScopedThreadFifo (both processes), two busy loops beside it:
// 8 of 8 runs held (before: 6 of 8, the two others with 22 and 30 windows uncovered), and a
// 30 s run waited for currents 3 times (3.9 ms in all) against 580 times (163 ms) before.
TEST(HardwareLoopTest, MaglevInTheLoopWithTheFutureSensorForFiveSeconds) {
  TempDir dir("magloc_wide_");
  ASSERT_TRUE(dir.ok());
  const std::string link = dir.Path("due"), board_log = dir.Path("board.log");
  ChildProcess board(
      {MAGLOC_BIN, "virtual-board", "--link", link, "--plant", "--lcm", kUrl, "--path", "circle",
       "--coil-model-error", "none", "--no-self-test", "--sensor", "future", "--host-clock",
       "--view-delay-ms", "0.5", "--measured-rate-hz", "8000"},
      board_log);
  ASSERT_TRUE(board.ok());
  ASSERT_TRUE(WaitForPath(link)) << "the board never made its link";
  const magloc::test::CliResult run =
      RunShell(std::string(MAGLOC_BIN) + " levitate --sensors serial:" + link +
               " --coils lcm --tracker lcm --lcm '" + kUrl +
               "' --localizer maglev --sensor future --board-clock-is-host --path circle "
               "--duration 5 --coil-model-error none --coil-model-uncertainty 0.0001 "
               "--allocation-rows 6 --field-along-axis-mT 0.3 --json");
  // (The lab states its coil model to 1e-4: the residual gate's allowance is the lab's word,
  // --coil-model-uncertainty; it was --coil-model-error's draw before issue 21, which a live
  // loop has no world for. With the default 0.02 one full-suite run on the loaded machine
  // let bad poses through: maglev max 42 mm, rms 1.9 mm.)
  const int board_status = board.Stop();
  const long plant_resyncs = PlantResyncs(board_log);
  ASSERT_FALSE(run.out.empty()) << "levitate printed nothing (status " << run.status << ")\n"
                                << run.err;
  const nlohmann::json j = nlohmann::json::parse(run.out);
  const nlohmann::json& maglev = j["localization_error_mm"]["maglev"];
  const std::string figures =
      "deadlines: " + j["deadlines"].dump() + "\nenvironment: " + j["environment"].dump() +
      "\nplant bridge resyncs: " + std::to_string(plant_resyncs) + "\nmaglev: " + maglev.dump() +
      "\nlink: " + j["link"].dump() + "\nlevitate stderr: " + run.err +
      "\nboard: " + magloc::test::ReadFile(board_log);
  if (!j["stable"].get<bool>()) {
    std::string slow = TooSlow(j);
    if (slow.empty() && plant_resyncs > 0) {
      slow = "machine too slow for real time: the plant bridge stalled " +
             std::to_string(plant_resyncs) + " times";
    }
    const long uncovered = j["link"]["current_monitor"]["windows_uncovered"].get<long>();
    if (slow.empty() && uncovered > 10) {
      slow = "machine too slow for real time: the measured currents of " +
             std::to_string(uncovered) + " frame windows had not arrived 4 ms later";
    }
    if (!slow.empty()) {
      GTEST_SKIP() << slow << "; " << j["failure"].get<std::string>() << "\n" << figures;
    }
  }
  EXPECT_TRUE(j["stable"].get<bool>()) << j["failure"].get<std::string>() << "\n" << figures;
  EXPECT_EQ(run.status, 0) << run.err;
  EXPECT_EQ(board_status, 0);
  EXPECT_TRUE(j["truth_scored"].get<bool>());
  EXPECT_GE(j["sim_time_s"].get<double>(), 4.9);
  EXPECT_LT(j["tracking_error_mm"]["rms"].get<double>(), 1.0) << figures;
  // Wide frames at about 1 kHz reached the maglev localizer, and it is what flies.
  EXPECT_GT(j["frames"].get<long>(), 2500) << figures;
  EXPECT_GT(maglev["estimates"].get<long>(), 2500) << figures;
  EXPECT_GT(maglev["good_fraction"].get<double>(), 0.9) << figures;
  EXPECT_LT(maglev["rms"].get<double>(), 1.0) << figures;
  EXPECT_EQ(j["watchdog_trips"].get<int>(), 0) << figures;
}

TEST(HardwareLoopTest, WithoutTheAmplifierBridgeItSaysSo) {
  // A board without --plant streams but nobody applies currents or measures them.
  TempDir dir("magloc_loop_");
  ASSERT_TRUE(dir.ok());
  const std::string link = dir.Path("due");
  ChildProcess board({MAGLOC_BIN, "virtual-board", "--link", link, "--no-self-test"});
  ASSERT_TRUE(board.ok());
  ASSERT_TRUE(WaitForPath(link));
  const magloc::test::CliResult r =
      RunShell(std::string(MAGLOC_BIN) + " levitate --sensors serial:" + link +
               " --coils lcm --tracker none --localizer maglev --lcm '" + kUrl + "' --duration 1");
  board.Stop();
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("no MAGLOC_CURRENTS_MEASURED arrived"), std::string::npos) << r.err;
}

TEST(HardwareLoopTest, BadDeviceCombinationsAreUsageErrors) {
  magloc::test::CliResult r =
      magloc::test::RunMagloc("levitate --sensors sim --coils lcm --duration 1");
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("--sensors sim goes with --coils sim"), std::string::npos) << r.err;
  r = magloc::test::RunMagloc("levitate --sensors serial:/nonexistent --coils lcm --tracker sim");
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("--tracker sim"), std::string::npos) << r.err;
}

}  // namespace
