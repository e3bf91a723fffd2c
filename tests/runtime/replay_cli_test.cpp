// `magloc replay` of a `magloc demo [--in-process] --record` log reproduces the live maglev
// estimates (same inputs, same localizer): the demo runs the closed loop on the simulated
// clock and records its frames, the measured currents of every plant step and its estimates;
// the replay runs the runtime over replay devices of that log (monitor mode). This test reads
// both logs itself and matches the estimates by sample time.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "magloc/bus/recording.h"
#include "magloc/core/pose.h"

#include "../support/magloc_cli.h"

namespace {

using Result = magloc::test::CliResult;

std::string Tmp(const std::string& name) {
  return "/tmp/magloc_replay_cli_test_" + std::to_string(::getpid()) + "_" + name;
}

Result Magloc(const std::string& args) { return magloc::test::RunMagloc(args); }

struct Match {
  long live = 0, replayed = 0, matched = 0, status_differs = 0;
  double max_position_m = 0.0, max_direction_rad = 0.0;
};

// The estimates of `channel` in two logs, matched by sample time.
Match Compare(const std::string& live_log, const std::string& replay_log,
              const std::string& channel) {
  const magloc::bus::Recording live = magloc::bus::LoadRecording(live_log);
  const magloc::bus::Recording rep = magloc::bus::LoadRecording(replay_log);
  Match m;
  const auto l = live.estimates.find(channel);
  const auto r = rep.estimates.find(channel);
  if (l == live.estimates.end() || r == rep.estimates.end()) return m;
  std::map<std::int64_t, const magloc::localize::PoseEstimate*> by_time;
  for (const auto& e : r->second) by_time[e.utime_sample] = &e;
  m.live = static_cast<long>(l->second.size());
  m.replayed = static_cast<long>(r->second.size());
  for (const auto& e : l->second) {
    const auto it = by_time.find(e.utime_sample);
    if (it == by_time.end()) continue;
    ++m.matched;
    if (it->second->status != e.status) ++m.status_differs;
    m.max_position_m =
        std::max(m.max_position_m, (it->second->pose.position_m - e.pose.position_m).norm());
    m.max_direction_rad = std::max(
        m.max_direction_rad, magloc::AngleBetween(it->second->pose.direction, e.pose.direction));
  }
  return m;
}

class ReplayCliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    log_ = new std::string(Tmp("demo.lcmlog"));
    // 1.5 s of the demo (Optotrak in the loop, maglev beside it on the future sensor), on the
    // simulated clock; memq: nothing leaves the process (the recording is written in it).
    demo_ =
        new Result(Magloc("demo --in-process --duration 1.5 --viewer off --lcm memq:// "
                          "--json --record " +
                          *log_));
  }
  static void TearDownTestSuite() {
    std::remove(log_->c_str());
    delete log_;
    delete demo_;
  }
  static std::string* log_;
  static Result* demo_;
};
std::string* ReplayCliTest::log_ = nullptr;
Result* ReplayCliTest::demo_ = nullptr;

TEST_F(ReplayCliTest, ReplayReproducesTheLiveMaglevEstimatesToOneMicrometre) {
  ASSERT_EQ(demo_->status, 0) << demo_->err;
  const auto demo = nlohmann::json::parse(demo_->out);
  const auto& live_stats = demo["localization_error_mm"]["maglev"];
  const long live_frames = live_stats["estimates"].get<long>();
  const long live_good =
      std::lround(live_stats["good_fraction"].get<double>() * static_cast<double>(live_frames));
  ASSERT_GT(live_frames, 1000);  // 1.5 s at 1 kHz

  const std::string out = Tmp("replayed.lcmlog");
  const Result r = Magloc("replay " + *log_ + " --fast --json --out " + out);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["algo"], "maglev");
  EXPECT_EQ(j["currents"], "MAGLOC_CURRENTS_MEASURED");
  EXPECT_EQ(j["sensor"], "future");
  EXPECT_EQ(j["window_us"], 1000);

  const Match m = Compare(*log_, out, "MAGLOC_POSE_MAGLEV");
  std::printf(
      "replay vs live: %ld live, %ld replayed, %ld matched by sample time, %ld status "
      "differences, max position difference %.3g m, max direction difference %.3g rad\n",
      m.live, m.replayed, m.matched, m.status_differs, m.max_position_m, m.max_direction_rad);
  // Every live estimate was recorded and has its replayed twin.
  EXPECT_EQ(m.live, live_frames);
  EXPECT_EQ(m.matched, m.live);
  EXPECT_EQ(m.replayed, m.live);
  EXPECT_EQ(m.status_differs, 0);
  EXPECT_LT(m.max_position_m, 1e-6);
  EXPECT_LT(m.max_direction_rad, 1e-6);
  // The replay's own comparison says the same, and its gates passed what the live run's did.
  EXPECT_EQ(j["live"]["matched"].get<long>(), m.matched);
  EXPECT_LT(j["live"]["max_position_difference_m"].get<double>(), 1e-6);
  EXPECT_EQ(j["converged"].get<long>(), live_good);
  std::remove(out.c_str());
}

TEST_F(ReplayCliTest, AShorterCurrentWindowDoesNotReproduceTheLiveEstimates) {
  // The control: the same replay with the frames taken to average 0.9 ms instead of their
  // 1 ms (the localizer subtracts G x the measured currents over a window a tenth short) must
  // miss the 1 um the comparison above asks for. (With no window at all, the frames' centre
  // instant, not one estimate passes the localizer's gates: exit 1.)
  ASSERT_EQ(demo_->status, 0) << demo_->err;
  const std::string out = Tmp("short_window.lcmlog");
  const Result r = Magloc("replay " + *log_ + " --fast --json --window-ms 0.9 --out " + out);
  ASSERT_EQ(r.status, 0) << r.err;
  const Match m = Compare(*log_, out, "MAGLOC_POSE_MAGLEV");
  std::printf(
      "0.9 ms window: %ld matched, %ld status differences, max position difference "
      "%.3g m\n",
      m.matched, m.status_differs, m.max_position_m);
  EXPECT_EQ(m.matched, m.live);
  EXPECT_GT(m.max_position_m, 1e-6);
  EXPECT_GT(m.status_differs, 0);
  std::remove(out.c_str());
  const Result none = Magloc("replay " + *log_ + " --fast --window-ms 0");
  EXPECT_EQ(none.status, 1) << none.err;
  EXPECT_NE(none.err.find("0 of"), std::string::npos) << none.err;
}

// The same for the real-time demo: threads on the wall clock, SCHED_FIFO where permitted,
// everything published over udpm on loopback (a port of this process's own), recorded in the
// process (runtime::RecordingOutbox: a recorder on udpm loses messages on a busy machine).
// `--as-live` solves only the frames the live localizer thread solved (it skips frames when it
// falls behind), so the warm starts are the live ones. The claim is the recording and the
// replay, not real time: a run that fell (a starved machine) is skipped with its reason.
TEST(ReplayCliRealtimeTest, ReplayOfARealTimeDemoReproducesEveryLiveEstimate) {
  const std::string log = Tmp("realtime_demo.lcmlog");
  const std::string url =
      "udpm://239.255.76.70:" + std::to_string(20000 + ::getpid() % 20000) + "?ttl=0";
  const Result demo =
      Magloc("demo --duration 1.5 --viewer off --json --lcm " + url + " --record " + log);
  if (demo.status == 1 && demo.err.find("levitation failed") != std::string::npos) {
    std::remove(log.c_str());
    GTEST_SKIP() << "the real-time demo fell (a starved machine?): " << demo.err;
  }
  ASSERT_EQ(demo.status, 0) << demo.err;
  const auto d = nlohmann::json::parse(demo.out);
  EXPECT_EQ(d["scheduler"], "realtime");
  const long live_frames = d["localization_error_mm"]["maglev"]["estimates"].get<long>();
  ASSERT_GT(live_frames, 1000);

  const std::string out = Tmp("realtime_replayed.lcmlog");
  const Result r = Magloc("replay " + log + " --fast --as-live --json --out " + out);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const Match m = Compare(log, out, "MAGLOC_POSE_MAGLEV");
  std::printf(
      "real-time demo: %ld live, %ld frames skipped live, %ld replayed, %ld matched, "
      "%ld status differences, max position difference %.3g m\n",
      m.live, j["as_live"]["skipped"].get<long>(), m.replayed, m.matched, m.status_differs,
      m.max_position_m);
  EXPECT_EQ(m.live, live_frames);  // every live estimate is in the recording
  EXPECT_EQ(m.matched, m.live);
  EXPECT_EQ(m.replayed, m.live);
  EXPECT_EQ(m.status_differs, 0);
  EXPECT_LT(m.max_position_m, 1e-6);
  EXPECT_LT(m.max_direction_rad, 1e-6);
  std::remove(log.c_str());
  std::remove(out.c_str());
}

}  // namespace
