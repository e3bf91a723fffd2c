// The replay devices (runtime/replay_devices.h) on a simulated clock, and the runtime's
// monitor mode over them: the figures below are worked by hand from the samples given.
#include <gtest/gtest.h>

#include <memory>

#include "magloc/core/rig.h"
#include "magloc/runtime/replay_devices.h"
#include "magloc/runtime/runtime.h"

namespace magloc::runtime {
namespace {

sensors::SensorFrame FrameAt(std::int64_t utime_sample, int sensors = 2) {
  sensors::SensorFrame f;
  f.Reset(sensors, utime_sample);
  return f;
}

TEST(ReplayEnvironment, StepsThroughEveryEventInOrderThenPastTheEnd) {
  ReplayEnvironment env({300, 100, 200, 200});
  EXPECT_EQ(env.utime(), 100);
  EXPECT_DOUBLE_EQ(env.span_s(), 200e-6);
  std::vector<std::int64_t> seen{env.utime()};
  for (int k = 0; k < 4; ++k) {
    env.Integrate();
    seen.push_back(env.utime());
  }
  // Two events at 200: two steps there; after the last, one step a second past it.
  EXPECT_EQ(seen, (std::vector<std::int64_t>{100, 200, 200, 300, 1000300}));
  EXPECT_THROW(ReplayEnvironment({}), std::invalid_argument);
}

TEST(ReplaySensorArray, AFrameIsReadableAtTheEndOfItsWindow) {
  devices::SimClock clock;
  std::vector<sensors::SensorFrame> frames{FrameAt(1000), FrameAt(2000)};
  frames[1].window_us = 400;  // its own window is kept
  ReplaySensorArray array(frames, 1000, &clock, "test");
  EXPECT_EQ(array.ReadyUtime(0), 1500);
  EXPECT_EQ(array.ReadyUtime(1), 2200);
  sensors::SensorFrame f;
  clock.Set(1499);
  EXPECT_EQ(array.Read(&f, 0.0), sensors::ReadStatus::kTimeout);
  clock.Set(1500);
  ASSERT_EQ(array.Read(&f, 0.0), sensors::ReadStatus::kOk);
  EXPECT_EQ(f.utime_sample, 1000);
  EXPECT_EQ(f.window_us, 1000);
  EXPECT_EQ(array.Read(&f, 0.0), sensors::ReadStatus::kTimeout);
  clock.Set(5000);
  ASSERT_EQ(array.Read(&f, 0.0), sensors::ReadStatus::kOk);
  EXPECT_EQ(f.window_us, 400);
  EXPECT_EQ(array.Read(&f, 0.0), sensors::ReadStatus::kEnd);
}

TEST(ReplayCurrentMonitor, CommandedCurrentsHoldAndAverageExactly) {
  // 0 A before 100 us, 1 A from 100, 3 A from 200.
  std::vector<StampedCurrents> s{{100, Eigen::VectorXd::Constant(1, 1.0)},
                                 {200, Eigen::VectorXd::Constant(1, 3.0)}};
  ReplayCurrentMonitor m(s, ReplayCurrentMonitor::Model::kHold);
  Eigen::VectorXd c;
  ASSERT_TRUE(m.Currents(50, 50, &c));
  EXPECT_DOUBLE_EQ(c(0), 0.0);
  ASSERT_TRUE(m.Currents(199, 199, &c));
  EXPECT_DOUBLE_EQ(c(0), 1.0);
  ASSERT_TRUE(m.Currents(200, 200, &c));
  EXPECT_DOUBLE_EQ(c(0), 3.0);
  // [50, 250]: 50 us of 0, 100 of 1, 50 of 3 -> (100 + 150) / 200.
  ASSERT_TRUE(m.Currents(50, 250, &c));
  EXPECT_DOUBLE_EQ(c(0), 1.25);
}

TEST(ReplayCurrentMonitor, MeasuredCurrentsAreLinearBetweenSamples) {
  std::vector<StampedCurrents> s{{100, Eigen::VectorXd::Constant(1, 1.0)},
                                 {200, Eigen::VectorXd::Constant(1, 3.0)}};
  ReplayCurrentMonitor m(s, ReplayCurrentMonitor::Model::kLinear);
  Eigen::VectorXd c;
  ASSERT_TRUE(m.Currents(150, 150, &c));
  EXPECT_DOUBLE_EQ(c(0), 2.0);
  // [100, 200]: the mean of the ramp; [0, 100]: the first sample held.
  ASSERT_TRUE(m.Currents(100, 200, &c));
  EXPECT_DOUBLE_EQ(c(0), 2.0);
  ASSERT_TRUE(m.Currents(0, 100, &c));
  EXPECT_DOUBLE_EQ(c(0), 1.0);
  EXPECT_THROW(ReplayCurrentMonitor({}, ReplayCurrentMonitor::Model::kLinear),
               std::invalid_argument);
}

TEST(ReplayTrackerAndPoses, GiveWhatWasSampledByNowAndNoneBeforeTheFirst) {
  devices::SimClock clock;
  localize::PoseEstimate a, b;
  a.utime_sample = 200;
  a.pose.position_m = Eigen::Vector3d(0, 0, 0.02);
  b.utime_sample = 100;
  b.pose.position_m = Eigen::Vector3d(0, 0, 0.01);
  ReplayTracker tracker({a, b}, &clock);
  localize::PoseEstimate e;
  clock.Set(99);
  EXPECT_FALSE(tracker.Read(&e, 0.0));
  clock.Set(250);
  ASSERT_TRUE(tracker.Read(&e, 0.0));
  EXPECT_EQ(e.utime_sample, 100);  // in sample order
  ASSERT_TRUE(tracker.Read(&e, 0.0));
  EXPECT_EQ(e.utime_sample, 200);
  EXPECT_FALSE(tracker.Read(&e, 0.0));

  ReplayPoses poses({{200, a.pose}, {100, b.pose}});
  MagnetPose p;
  EXPECT_FALSE(poses.TruthAt(99, &p));
  ASSERT_TRUE(poses.TruthAt(199, &p));
  EXPECT_DOUBLE_EQ(p.position_m.z(), 0.01);
  ASSERT_TRUE(poses.TruthAt(1000, &p));
  EXPECT_DOUBLE_EQ(p.position_m.z(), 0.02);
}

// A localizer that reports the coil currents it was given as its position (x = coil 0).
class EchoLocalizer final : public localize::Localizer {
 public:
  std::string name() const override { return "maglev"; }
  localize::PoseEstimate Solve(const localize::LocalizerInput& in) override {
    localize::PoseEstimate e;
    e.pose.position_m = Eigen::Vector3d((*in.currents_A)(0), 0.0, 0.05);
    e.status = localize::EstimateStatus::kOk;
    return e;
  }
  void Reset() override {}
};

TEST(RuntimeMonitorMode, SolvesEveryReplayedFrameWithItsWindowCurrentsAndScoresThem) {
  const Rig rig = LoadRig(DefaultRigPath());
  const int nc = rig.num_coils();
  devices::SimClock clock;
  // Frames at 1000 and 2000 us, 1 ms windows; currents ramp 0 A at 0 us to 3 A at 3000 us.
  ReplaySensorArray array({FrameAt(1000, rig.num_sensors()), FrameAt(2000, rig.num_sensors())},
                          1000, &clock, "test");
  ReplayCurrentMonitor currents(
      {{0, Eigen::VectorXd::Zero(nc)}, {3000, Eigen::VectorXd::Constant(nc, 3.0)}},
      ReplayCurrentMonitor::Model::kLinear);
  // Truth: x = 1 (then 2) at the frames: the first estimate is 0 off, the second 0 too.
  MagnetPose t1, t2;
  t1.position_m = Eigen::Vector3d(1.0, 0, 0.05);
  t2.position_m = Eigen::Vector3d(2.0, 0, 0.05);
  ReplayPoses truth({{1000, t1}, {2000, t2}});
  const std::vector<std::int64_t> events = ReplayEvents(array, nullptr);
  // The first window's start, then each frame's end of window.
  EXPECT_EQ(events, (std::vector<std::int64_t>{500, 1500, 2500}));
  ReplayEnvironment env(events);
  Devices d;
  d.clock = &clock;
  d.sensors = &array;
  d.currents = &currents;
  d.truth = &truth;
  RuntimeConfig rc;
  rc.monitor_only = true;
  rc.subtract_background = false;
  rc.score_after_s = 0.0;
  rc.duration_s = env.span_s() + 0.5;
  std::vector<NamedLocalizer> locs;
  locs.push_back({"maglev", std::make_unique<EchoLocalizer>()});
  Runtime rt(rig, nullptr, rc, d, std::move(locs));  // no coil driver, no controller
  long hooks = 0;
  const RunResult r = rt.RunLockstep(&env, &clock, [&](const CycleSnapshot& s) {
    EXPECT_EQ(s.control, nullptr);
    ++hooks;
    return true;
  });
  EXPECT_EQ(r.scheduler, "lockstep-monitor");
  EXPECT_EQ(r.frames, 2);
  EXPECT_EQ(hooks, 2);
  EXPECT_EQ(r.control_cycles, 0);
  const LocalizerStats& st = r.localizers.at("maglev");
  EXPECT_EQ(st.estimates, 2);
  ASSERT_EQ(st.position_m.count, 2);
  // Window means of the ramp: [500, 1500] -> 1 A, [1500, 2500] -> 2 A: the truth exactly.
  EXPECT_NEAR(st.position_m.max, 0.0, 1e-12);
  EXPECT_THROW(rt.RunRealtime(&env), std::invalid_argument);
}

TEST(ReplaySession, TakesTheMeasuredCurrentsAndFallsBackToTheCommandedHeld) {
  ReplayStreams streams;
  streams.commanded = {{100, Eigen::VectorXd::Constant(2, 1.0)},
                       {200, Eigen::VectorXd::Constant(2, 3.0)}};
  {
    ReplaySession commanded_only(streams, 2);
    EXPECT_EQ(commanded_only.currents_channel(), "MAGLOC_CURRENTS");
    EXPECT_TRUE(commanded_only.currents_are_commanded());
    EXPECT_EQ(commanded_only.currents().model(), ReplayCurrentMonitor::Model::kHold);
    EXPECT_EQ(commanded_only.reference(), nullptr);
  }
  streams.measured = {{100, Eigen::VectorXd::Constant(2, 0.5)},
                      {200, Eigen::VectorXd::Constant(2, 2.5)}};
  MagnetPose p;
  p.position_m = Eigen::Vector3d(0, 0, 0.03);
  streams.velmex = {{100, p}};
  localize::PoseEstimate o;
  o.utime_sample = 100;
  streams.optotrak = {o};
  ReplaySession s(streams, 2);
  EXPECT_EQ(s.currents_channel(), "MAGLOC_CURRENTS_MEASURED");
  EXPECT_FALSE(s.currents_are_commanded());
  Eigen::VectorXd c;
  ASSERT_TRUE(s.currents().Currents(150, 150, &c));
  EXPECT_DOUBLE_EQ(c(1), 1.5);
  // The Optotrak is the reference before the Velmex (and MAGLOC_TRUTH before both).
  EXPECT_EQ(s.reference_channel(), "MAGLOC_POSE_OPTOTRAK");
  streams.truth = {{100, p}};
  EXPECT_EQ(ReplaySession(streams, 2).reference_channel(), "MAGLOC_TRUTH");
}

TEST(ErrorStats, QuantilesFromTheHistogramAreWithinHalfABin) {
  ErrorStats s;
  for (int k = 1; k <= 100; ++k) s.Add(1e-6 * k);  // 1 .. 100 um
  s.Finish();
  EXPECT_DOUBLE_EQ(s.mean, 50.5e-6);
  EXPECT_NEAR(s.median, 50e-6, 0.025 * 50e-6);
  EXPECT_NEAR(s.p95, 95e-6, 0.025 * 95e-6);
  EXPECT_DOUBLE_EQ(s.max, 100e-6);
}

}  // namespace
}  // namespace magloc::runtime
