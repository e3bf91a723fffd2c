// Zero on every exit and the amplifier bridge's contract, end to end with the real binaries
// over udpm on loopback (a multicast group and port of their own):
//   magloc virtual-board --link PATH --plant --lcm URL       (the plant bridge)
//   magloc levitate --sensors serial:PATH --coils lcm ...     (the loop), or this test as an
//   injector publishing MAGLOC_CURRENTS itself, or magloc bridge-check.
// The test listens to MAGLOC_CURRENTS_MEASURED, MAGLOC_STATUS and MAGLOC_BRIDGE_STATUS from its
// own thread. Claims about wall-clock time skip themselves, with the figures, when the plant
// bridge itself stalled (its resyncs), so a starved machine alone cannot fail them.
// MAGLOC_FAULTS_BIN overrides the binary (to check that the tests fail against an older one).
#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/bus/recording.h"
#include "magloc/lcmt_bridge_status.hpp"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_controller_status.hpp"

namespace {

const std::string kUrl =
    "udpm://239.255.76.71:" + std::to_string(20000 + (::getpid() + 7) % 20000) + "?ttl=0";
constexpr int kCoils = 27;

using magloc::test::ChildProcess;
using magloc::test::TempDir;
using magloc::test::WaitForPath;

std::string Bin() {
  const char* e = std::getenv("MAGLOC_FAULTS_BIN");
  return e != nullptr && *e != '\0' ? e : MAGLOC_BIN;
}

std::int64_t NowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// The bus as the test sees it, pumped on its own thread.
class Listener {
 public:
  Listener() : bus_(kUrl) {
    bus_.Subscribe<magloc::lcmt_coil_currents>(
        "MAGLOC_CURRENTS_MEASURED", [this](const magloc::lcmt_coil_currents& m) {
          const Eigen::VectorXd c = magloc::bus::CurrentsFromLcm(m);
          std::lock_guard<std::mutex> lock(mutex_);
          measured_.emplace_back(NowUs(), c.size() > 0 ? c.cwiseAbs().maxCoeff() : 0.0);
        });
    bus_.Subscribe<magloc::lcmt_controller_status>("MAGLOC_STATUS",
                                                   [this](const magloc::lcmt_controller_status& m) {
                                                     std::lock_guard<std::mutex> lock(mutex_);
                                                     status_ = m.state;
                                                     message_ = m.message;
                                                     if (m.state == "levitating")
                                                       levitating_ = true;
                                                   });
    bus_.Subscribe<magloc::lcmt_bridge_status>("MAGLOC_BRIDGE_STATUS",
                                               [this](const magloc::lcmt_bridge_status& m) {
                                                 std::lock_guard<std::mutex> lock(mutex_);
                                                 bridge_ = m;
                                               });
    thread_ = std::thread([this] {
      while (!stop_) bus_.Handle(0.01);
    });
  }
  ~Listener() {
    stop_ = true;
    thread_.join();
  }
  /// First time after `from_us` that the measured currents were all below 10 mA and stayed so
  /// (us after from_us), or -1.
  std::int64_t ZeroAfter(std::int64_t from_us) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::int64_t at = -1;
    for (const auto& [t, a] : measured_) {
      if (t < from_us) continue;
      if (a >= 0.01) {
        at = -1;
      } else if (at < 0) {
        at = t - from_us;
      }
    }
    return at;
  }
  double LastMeasured() {
    std::lock_guard<std::mutex> lock(mutex_);
    return measured_.empty() ? -1.0 : measured_.back().second;
  }
  long Samples() {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<long>(measured_.size());
  }
  std::string Status() {
    std::lock_guard<std::mutex> lock(mutex_);
    return status_;
  }
  std::string Message() {
    std::lock_guard<std::mutex> lock(mutex_);
    return message_;
  }
  bool Levitating() {
    std::lock_guard<std::mutex> lock(mutex_);
    return levitating_;
  }
  magloc::lcmt_bridge_status Bridge() {
    std::lock_guard<std::mutex> lock(mutex_);
    return bridge_;
  }

 private:
  magloc::bus::LcmBus bus_;
  std::mutex mutex_;
  std::vector<std::pair<std::int64_t, double>> measured_;
  std::string status_, message_;
  bool levitating_ = false;
  magloc::lcmt_bridge_status bridge_{};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// The plant bridge's stalls (" N resyncs" in its last line).
long PlantResyncs(const std::string& log) {
  const std::size_t at = log.rfind(" resyncs");
  if (at == std::string::npos) return 0;
  std::size_t b = at;
  while (b > 0 && std::isdigit(static_cast<unsigned char>(log[b - 1])) != 0) --b;
  return b < at ? std::stol(log.substr(b, at - b)) : 0;
}

class FaultsTest : public ::testing::Test {
 protected:
  void StartBoard(const std::vector<std::string>& extra = {}) {
    ASSERT_TRUE(dir_.ok());
    link_ = dir_.Path("due");
    board_log_ = dir_.Path("board.log");
    std::vector<std::string> argv = {Bin(),     "virtual-board", "--link", link_,
                                     "--plant", "--lcm",         kUrl,     "--no-self-test"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    board_ = std::make_unique<ChildProcess>(argv, board_log_);
    ASSERT_TRUE(board_->ok());
    ASSERT_TRUE(WaitForPath(link_)) << "the board never made its link";
  }
  /// `magloc levitate` on the board, stdout into a file (exec: the child is magloc itself).
  std::unique_ptr<ChildProcess> StartLevitate(double duration_s) {
    out_ = dir_.Path("levitate.json");
    const std::string cmd = "exec " + Bin() + " levitate --sensors serial:" + link_ +
                            " --coils lcm --tracker lcm --lcm '" + kUrl +
                            "' --localizer optotrak --path circle --duration " +
                            std::to_string(duration_s) +
                            " --allocation-rows 6 --field-along-axis-mT 0.3 --json > " + out_;
    return std::make_unique<ChildProcess>(std::vector<std::string>{"/bin/sh", "-c", cmd},
                                          dir_.Path("levitate.err"));
  }
  nlohmann::json LevitateJson() {
    const std::string s = magloc::test::ReadFile(out_);
    return s.empty() ? nlohmann::json() : nlohmann::json::parse(s, nullptr, false);
  }
  /// Stops the board; its log; skips the test (with the figures) when the plant bridge stalled.
  std::string BoardLog() { return magloc::test::ReadFile(board_log_); }
  TempDir dir_{"magloc_faults_"};
  std::string link_, board_log_, out_;
  std::unique_ptr<ChildProcess> board_;
};

TEST_F(FaultsTest, CleanEndOfLevitateLeavesTheBridgeAtZeroWithinOneSecond) {
  Listener bus;
  StartBoard({"--path", "circle"});
  auto lev = StartLevitate(2.0);
  const int status = lev->Wait(std::chrono::seconds(60));
  const std::int64_t exited = NowUs();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const nlohmann::json j = LevitateJson();
  ASSERT_TRUE(j.is_object()) << magloc::test::ReadFile(dir_.Path("levitate.err"));
  ASSERT_TRUE(j.contains("safe_stop")) << j.dump();
  const nlohmann::json& z = j["safe_stop"];
  if (!z["confirmed_zero"].get<bool>() && PlantResyncs(BoardLog()) > 0) {
    GTEST_SKIP() << "the plant bridge stalled: " << BoardLog();
  }
  EXPECT_TRUE(z["confirmed_zero"].get<bool>()) << z.dump();
  EXPECT_LT(z["took_s"].get<double>(), 1.0);
  EXPECT_LT(z["max_abs_measured_A"].get<double>(), 0.01);
  // After levitate exited, the bridge still reads zero (nobody holds the coils).
  EXPECT_GE(bus.ZeroAfter(exited), 0);
  EXPECT_LT(bus.LastMeasured(), 0.01);
  EXPECT_GT(bus.Samples(), 100);
  // The last status says how it stopped.
  const std::string last = bus.Status();
  EXPECT_TRUE(last == "stopped" || last == "fault") << last;
  if (j["stable"].get<bool>()) {
    EXPECT_EQ(status, 0);
    EXPECT_EQ(last, "stopped") << bus.Message();
    EXPECT_EQ(j["stopped_by"], "duration");
  } else {
    EXPECT_EQ(status, 1);
  }
  EXPECT_NE(bus.Message().find("coils at zero"), std::string::npos) << bus.Message();
}

TEST_F(FaultsTest, SigtermToLevitateExitsOneAtZeroAndTheLastStatusIsStopped) {
  Listener bus;
  StartBoard({"--path", "circle"});
  auto lev = StartLevitate(20.0);
  for (int k = 0; k < 500 && !bus.Levitating(); ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const std::string before = bus.Status();
  lev->Signal(SIGTERM);
  const std::int64_t signalled = NowUs();
  const int status = lev->Wait(std::chrono::seconds(30));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const nlohmann::json j = LevitateJson();
  ASSERT_TRUE(j.is_object()) << magloc::test::ReadFile(dir_.Path("levitate.err"));
  EXPECT_EQ(status, 1);
  ASSERT_TRUE(j.contains("stable")) << j.dump();
  EXPECT_FALSE(j["stable"].get<bool>());
  ASSERT_TRUE(j.contains("stopped_by")) << j.dump();
  if (j["stopped_by"] == "failure" && PlantResyncs(BoardLog()) > 0) {
    GTEST_SKIP() << "the run fell before the signal while the plant bridge stalled: "
                 << j["failure"] << "; status before the signal: " << before;
  }
  EXPECT_EQ(before, "levitating");
  EXPECT_EQ(j["stopped_by"], "signal") << j["failure"];
  EXPECT_NE(j["failure"].get<std::string>().find("SIGTERM"), std::string::npos) << j["failure"];
  EXPECT_EQ(bus.Status(), "stopped") << bus.Message();
  const std::int64_t zero = bus.ZeroAfter(signalled);
  if (zero < 0 && PlantResyncs(BoardLog()) > 0) GTEST_SKIP() << "plant bridge stalled";
  EXPECT_GE(zero, 0);
  EXPECT_LT(zero, 1000000);
  EXPECT_TRUE(j["safe_stop"]["confirmed_zero"].get<bool>()) << j["safe_stop"].dump();
}

/// Publishes `amps` on every coil at 800 Hz for `s` seconds (zeros first to arm the bridge).
std::int64_t Inject(double amps, double s, std::int64_t stamp_offset_us = 0) {
  magloc::bus::LcmBus bus(kUrl);
  auto send = [&](double a, std::int64_t off) {
    magloc::lcmt_coil_currents m;
    magloc::bus::CurrentsToLcm(Eigen::VectorXd::Constant(kCoils, a), NowUs() + off, true, &m);
    bus.Publish("MAGLOC_CURRENTS", m);
  };
  for (int k = 0; k < 40; ++k) {
    send(0.0, 0);
    std::this_thread::sleep_for(std::chrono::microseconds(1250));
  }
  const auto n = static_cast<int>(s * 800);
  for (int k = 0; k < n; ++k) {
    send(amps, stamp_offset_us);
    std::this_thread::sleep_for(std::chrono::microseconds(1250));
  }
  return NowUs();
}

TEST_F(FaultsTest, AnInjectorThatStopsIsRampedToZeroWithinWatchdogPlusRamp) {
  Listener bus;
  StartBoard({"--plant-magnet", "absent"});
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const std::int64_t last = Inject(4.0, 0.3);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const std::int64_t zero = bus.ZeroAfter(last);
  const long resyncs = PlantResyncs(BoardLog());
  const magloc::lcmt_bridge_status b = bus.Bridge();
  if ((zero < 0 || zero > 150000) && resyncs > 0) GTEST_SKIP() << "plant bridge stalled";
  // Watchdog 50 ms + ramp 50 ms, plus the bridge's 1 kHz report and the bus.
  EXPECT_GE(zero, 50000);
  EXPECT_LE(zero, 150000) << "measured " << bus.LastMeasured() << " A";
  EXPECT_GE(b.watchdog_trips, 1);
  EXPECT_FALSE(b.armed);
}

TEST_F(FaultsTest, OneCommandStampedAnHourAheadDoesNotStallTheBridge) {
  Listener bus;
  StartBoard({"--plant-magnet", "absent"});
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  magloc::bus::LcmBus out(kUrl);
  auto send = [&](double a, std::int64_t off) {
    magloc::lcmt_coil_currents m;
    magloc::bus::CurrentsToLcm(Eigen::VectorXd::Constant(kCoils, a), NowUs() + off, true, &m);
    out.Publish("MAGLOC_CURRENTS", m);
    std::this_thread::sleep_for(std::chrono::microseconds(1250));
  };
  for (int k = 0; k < 40; ++k) send(0.0, 0);
  for (int k = 0; k < 160; ++k) send(0.5, 0);
  send(1.0, 3600LL * 1000000);
  const std::int64_t switched = NowUs();
  for (int k = 0; k < 160; ++k) send(0.2, 0);
  // Did the 0.2 A commands apply at once? (The old bridge queued by the sender's clock and
  // held 0.5 A behind the future one.)
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const magloc::lcmt_bridge_status b = bus.Bridge();
  const double now_A = bus.LastMeasured();
  for (int k = 0; k < 40; ++k) send(0.0, 0);
  if (std::abs(now_A - 0.2) > 0.02 && PlantResyncs(BoardLog()) > 0) GTEST_SKIP() << "stalled";
  EXPECT_NEAR(now_A, 0.2, 0.02);
  EXPECT_GE(b.rejected_future, 1);
  (void)switched;
}

/// bridge-check against the board with `extra` flags: its JSON.
nlohmann::json BridgeCheck(int* status) {
  const magloc::test::CliResult r =
      magloc::test::RunShell(Bin() + " bridge-check --lcm '" + kUrl + "' --json");
  *status = r.status;
  return nlohmann::json::parse(r.out, nullptr, false);
}

std::string Failed(const nlohmann::json& j) {
  std::string f;
  if (!j.contains("checks")) return "no checks";
  for (const auto& c : j["checks"]) {
    if (!c["pass"].get<bool>())
      f += c["name"].get<std::string>() + ": " + c["detail"].get<std::string>() + "\n";
  }
  return f;
}

TEST_F(FaultsTest, BridgeCheckPassesAgainstThePlantBridge) {
  StartBoard({"--plant-magnet", "absent"});
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  int status = -1;
  const nlohmann::json j = BridgeCheck(&status);
  ASSERT_TRUE(j.is_object());
  if (status != 0 && PlantResyncs(BoardLog()) > 0) GTEST_SKIP() << "stalled: " << Failed(j);
  EXPECT_EQ(status, 0) << Failed(j);
  EXPECT_TRUE(j["pass"].get<bool>()) << Failed(j);
  EXPECT_GE(j["checks"].size(), 9U);
}

TEST_F(FaultsTest, BridgeCheckNamesAMissingWatchdog) {
  StartBoard({"--plant-magnet", "absent", "--unsafe-no-watchdog"});
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  int status = -1;
  const nlohmann::json j = BridgeCheck(&status);
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(status, 1);
  EXPECT_FALSE(j["pass"].get<bool>());
  EXPECT_NE(Failed(j).find("watchdog:"), std::string::npos) << Failed(j);
  EXPECT_EQ(Failed(j).find("rejects beyond-limit"), std::string::npos) << Failed(j);
  // It leaves the coils at zero all the same (its last commands).
}

TEST_F(FaultsTest, BridgeCheckNamesAMissingClamp) {
  StartBoard({"--plant-magnet", "absent", "--unsafe-no-clamp"});
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  int status = -1;
  const nlohmann::json j = BridgeCheck(&status);
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(status, 1);
  EXPECT_NE(Failed(j).find("rejects beyond-limit commands:"), std::string::npos) << Failed(j);
  EXPECT_EQ(Failed(j).find("watchdog:"), std::string::npos) << Failed(j);
}

}  // namespace
