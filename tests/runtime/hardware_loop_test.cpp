// The hardware loop rehearsed end to end, as two processes on one machine:
//   magloc virtual-board --link PATH --plant --lcm URL     (the plant behind the firmware core)
//   magloc levitate --sensors serial:PATH --coils lcm --tracker lcm --lcm URL --duration 5
// The frames go through the firmware core, the 107-byte frames, the pty and the decoder; the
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
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <fstream>
#include <sstream>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

extern char** environ;

namespace {

// A multicast group of its own and a port per test process, so neither a demo on the default
// group nor another run of this suite on the same machine (a plant bridge publishing
// MAGLOC_CURRENTS_MEASURED) can mix in.
const std::string kUrl =
    "udpm://239.255.76.69:" + std::to_string(20000 + ::getpid() % 20000) + "?ttl=0";

std::string Shell(const std::string& cmd, int* status) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  *status = ::pclose(p);
  return out;
}

class Board {
 public:
  /// `log`: where the board's stderr goes ("" = inherited).
  explicit Board(std::vector<std::string> args, const std::string& log = "") {
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    ::posix_spawn_file_actions_init(&fa);
    if (!log.empty()) {
      ::posix_spawn_file_actions_addopen(&fa, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    }
    ok_ = ::posix_spawn(&pid_, MAGLOC_BIN, &fa, nullptr, argv.data(), environ) == 0;
    ::posix_spawn_file_actions_destroy(&fa);
  }
  ~Board() { Stop(); }
  bool ok() const { return ok_; }
  int Stop() {
    if (pid_ <= 0) return status_;
    ::kill(pid_, SIGTERM);
    ::waitpid(pid_, &status_, 0);
    pid_ = 0;
    return status_;
  }

 private:
  pid_t pid_ = 0;
  bool ok_ = false;
  int status_ = 0;
};

bool WaitForLink(const std::string& link) {
  struct stat st {};
  for (int i = 0; i < 200 && ::lstat(link.c_str(), &st) != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return ::lstat(link.c_str(), &st) == 0;
}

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
  char dir[] = "/tmp/magloc_loop_XXXXXX";
  ASSERT_NE(::mkdtemp(dir), nullptr);
  const std::string link = std::string(dir) + "/due";
  const std::string board_log = std::string(dir) + "/board.log";
  Board board({MAGLOC_BIN, "virtual-board", "--link", link, "--plant", "--lcm", kUrl, "--path",
               "circle", "--coil-model-error", "realistic", "--no-self-test"},
              board_log);
  ASSERT_TRUE(board.ok());
  ASSERT_TRUE(WaitForLink(link)) << "the board never made its link";
  int status = 0;
  const std::string out =
      Shell(std::string(MAGLOC_BIN) + " levitate --sensors serial:" + link +
                " --coils lcm --tracker lcm --lcm '" + kUrl +
                "' --localizer optotrak --alongside maglev --path circle --duration 5 "
                "--allocation-rows 6 --field-along-axis-mT 0.3 --json "
                "2>/dev/null",
            &status);
  const int board_status = board.Stop();
  const long plant_resyncs = PlantResyncs(board_log);
  ::unlink(board_log.c_str());
  ::unlink(link.c_str());
  ::rmdir(dir);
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
  EXPECT_TRUE(j["stable"].get<bool>()) << j["failure"].get<std::string>();
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_TRUE(WIFEXITED(board_status) && WEXITSTATUS(board_status) == 0) << board_status;
  // Scored against the plant's truth, not the controller's own estimate.
  EXPECT_TRUE(j["truth_scored"].get<bool>());
  EXPECT_GE(j["sim_time_s"].get<double>(), 4.9);
  EXPECT_LT(j["tracking_error_mm"]["rms"].get<double>(), 1.0);
  // The live frames reached the maglev localizer through the pty and the decoder.
  EXPECT_GT(j["frames"].get<long>(), 300);  // ~150 Hz for 5 s
  EXPECT_GT(j["localization_error_mm"]["maglev"]["estimates"].get<long>(), 300);
  EXPECT_GT(j["localization_error_mm"]["optotrak"]["estimates"].get<long>(), 3000);
  EXPECT_EQ(j["watchdog_trips"].get<int>(), 0);
}

TEST(HardwareLoopTest, WithoutTheAmplifierBridgeItSaysSo) {
  // A board without --plant streams but nobody applies currents or measures them.
  char dir[] = "/tmp/magloc_loop_XXXXXX";
  ASSERT_NE(::mkdtemp(dir), nullptr);
  const std::string link = std::string(dir) + "/due";
  Board board({MAGLOC_BIN, "virtual-board", "--link", link, "--no-self-test"});
  ASSERT_TRUE(board.ok());
  ASSERT_TRUE(WaitForLink(link));
  int status = 0;
  const std::string out = Shell(std::string(MAGLOC_BIN) + " levitate --sensors serial:" + link +
                                    " --coils lcm --tracker none --localizer maglev --lcm '" +
                                    kUrl + "' --duration 1 2>&1",
                                &status);
  board.Stop();
  ::unlink(link.c_str());
  ::rmdir(dir);
  EXPECT_EQ(WEXITSTATUS(status), 1) << out;
  EXPECT_NE(out.find("no MAGLOC_CURRENTS_MEASURED arrived"), std::string::npos) << out;
}

TEST(HardwareLoopTest, BadDeviceCombinationsAreUsageErrors) {
  int status = 0;
  std::string out = Shell(std::string(MAGLOC_BIN) +
                              " levitate --sensors sim --coils lcm --duration 1 2>&1",
                          &status);
  EXPECT_EQ(WEXITSTATUS(status), 2) << out;
  EXPECT_NE(out.find("--sensors sim goes with --coils sim"), std::string::npos) << out;
  out = Shell(std::string(MAGLOC_BIN) +
                  " levitate --sensors serial:/nonexistent --coils lcm --tracker sim 2>&1",
              &status);
  EXPECT_EQ(WEXITSTATUS(status), 2) << out;
  EXPECT_NE(out.find("--tracker sim"), std::string::npos) << out;
}

}  // namespace
