// The controller alone (watchdog, windows, idle); the closed loop is tested in tests/runtime.
#include <gtest/gtest.h>

#include "magloc/control/levitation_controller.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"

namespace magloc::control {
namespace {

localize::PoseEstimate Pose(double t_s, const Eigen::Vector3d& p) {
  localize::PoseEstimate e;
  e.utime_sample = static_cast<std::int64_t>(t_s * 1e6);
  e.pose.position_m = p;
  e.pose.direction = Eigen::Vector3d::UnitZ();
  e.status = localize::EstimateStatus::kOk;
  return e;
}

class ControllerTest : public ::testing::Test {
 protected:
  ControllerTest()
      : rig_(LoadRig(DefaultRigPath())),
        coils_(std::make_shared<const physics::CoilArrayField>(physics::MakeCoilArray(rig_))) {}
  Rig rig_;
  std::shared_ptr<const physics::CoilArrayField> coils_;
};

TEST_F(ControllerTest, IdleWithoutPoseAndHoldsWeightAtTheSetpoint) {
  LevitationController c(rig_, coils_, ControllerConfig{});
  Setpoint sp;
  sp.position_m = Eigen::Vector3d(0, 0, 0.08);
  EXPECT_EQ(c.Step(0.0, sp).state, ControllerState::kIdle);
  EXPECT_EQ(c.Step(0.0, sp).currents_A.cwiseAbs().maxCoeff(), 0.0);
  c.OnPose(Pose(0.0, sp.position_m));
  const ControlOutput& o = c.Step(0.0, sp);
  EXPECT_EQ(o.state, ControllerState::kLevitating);
  ASSERT_TRUE(o.feasible);
  // At the setpoint and at rest the force asked for is the weight, and the model's wrench of
  // the allocated currents delivers it.
  const double weight = rig_.magnet.Mass_kg() * 9.80665;
  EXPECT_NEAR(o.wrench(2), weight, 1e-9);
  WrenchMatrix6 A;
  MagnetPose pose;
  pose.position_m = sp.position_m;
  FillWrenchMatrix(*coils_, pose, rig_.magnet.Moment_Am2(), &A);
  const Wrench got = A * o.currents_A;
  EXPECT_NEAR(got(2), weight, 1e-6 * weight);
  EXPECT_NEAR(got(0), 0.0, 1e-6 * weight);
  EXPECT_LE(o.currents_A.cwiseAbs().maxCoeff(), 4.0);
}

TEST_F(ControllerTest, WatchdogRampsCurrentsToZeroAndSaysWhy) {
  ControllerConfig cfg;
  cfg.watchdog_timeout_s = 0.02;
  LevitationController c(rig_, coils_, cfg);
  Setpoint sp;
  sp.position_m = Eigen::Vector3d(0, 0, 0.08);
  c.OnPose(Pose(0.0, sp.position_m));
  const double peak = c.Step(0.0, sp).currents_A.cwiseAbs().maxCoeff();
  ASSERT_GT(peak, 0.1);
  double t = 0.0;
  const double dt = 1.0 / cfg.rate_hz;
  ControllerState state = ControllerState::kLevitating;
  double last_max = peak;
  bool ramped_monotonically = true;
  for (int k = 0; k < 400; ++k) {
    t += dt;
    const ControlOutput& o = c.Step(t, sp);
    state = o.state;
    if (state == ControllerState::kWatchdog) {
      const double mx = o.currents_A.cwiseAbs().maxCoeff();
      if (mx > last_max + 1e-12) ramped_monotonically = false;
      last_max = mx;
      EXPECT_STRNE(o.reason, "");
    }
  }
  EXPECT_EQ(state, ControllerState::kWatchdog);
  EXPECT_EQ(c.watchdog_trips(), 1);
  EXPECT_TRUE(ramped_monotonically);
  EXPECT_EQ(last_max, 0.0);  // 400 cycles at 40 A/s / 800 Hz = 20 A of ramp.
  // A late pose does not silently re-arm it.
  c.OnPose(Pose(t, sp.position_m));
  EXPECT_EQ(c.Step(t + dt, sp).state, ControllerState::kWatchdog);
}

TEST_F(ControllerTest, RejectsBadEstimatesAndConfig) {
  LevitationController c(rig_, coils_, ControllerConfig{});
  localize::PoseEstimate e = Pose(0.0, Eigen::Vector3d(0, 0, std::nan("")));
  c.OnPose(e);
  e = Pose(0.0, Eigen::Vector3d(0, 0, 0.08));
  e.status = localize::EstimateStatus::kImplausible;
  c.OnPose(e);
  EXPECT_EQ(c.rejected_estimates(), 2);
  EXPECT_EQ(c.Step(0.0, Setpoint{}).state, ControllerState::kIdle);
  ControllerConfig bad;
  bad.rate_hz = -1;
  EXPECT_THROW(LevitationController(rig_, coils_, bad), std::invalid_argument);
  bad = ControllerConfig{};
  bad.alternation.enabled = true;
  bad.alternation.window_s = 0.03;
  EXPECT_THROW(LevitationController(rig_, coils_, bad), std::invalid_argument);
}

TEST_F(ControllerTest, AlternationWindowsZeroTheCurrents) {
  ControllerConfig cfg;
  cfg.alternation.enabled = true;
  cfg.alternation.period_s = 0.02;
  cfg.alternation.window_s = 0.006;
  cfg.alternation.settle_s = 0.002;
  EXPECT_TRUE(cfg.alternation.InWindow(0.041));
  EXPECT_FALSE(cfg.alternation.InWindow(0.047));
  LevitationController c(rig_, coils_, cfg);
  Setpoint sp;
  sp.position_m = Eigen::Vector3d(0, 0, 0.08);
  c.OnPose(Pose(0.040, sp.position_m));
  const ControlOutput& o = c.Step(0.041, sp);
  EXPECT_EQ(o.state, ControllerState::kSensingWindow);
  EXPECT_EQ(o.currents_A.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(c.Step(0.047, sp).state, ControllerState::kLevitating);
}

// Issue 21 (1): the phase t - P floor(t / P) in doubles put the window's first cycle a whole
// period late whenever t / P rounded just below an integer (1.16 / 0.02 = 57.999...: 72 of
// 1500 periods). The runtime's control times are n * dt of the plant step (125 us, 800 Hz).
TEST_F(ControllerTest, AlternationWindowOpensOnTheFirstCycleOfEveryPeriod) {
  AlternationConfig a;
  a.enabled = true;
  a.period_s = 0.02;
  a.window_s = 0.004;
  a.settle_s = 0.002;
  EXPECT_TRUE(a.InWindow(1.16));
  const double dt = 1e-6 * 125.0;
  const long steps_per_period = 160, steps_per_cycle = 10;
  int late = 0, early = 0, long_windows = 0;
  for (long k = 0; k < 1500; ++k) {
    const long n0 = k * steps_per_period;
    if (!a.InWindow(static_cast<double>(n0) * dt)) ++late;
    if (k > 0 && a.InWindow(static_cast<double>(n0 - steps_per_cycle) * dt)) ++early;
    // The window is 4 ms: cycles 0..3 of the period are quiet, cycle 4 drives.
    if (a.InWindow(static_cast<double>(n0 + 4 * steps_per_cycle) * dt)) ++long_windows;
  }
  EXPECT_EQ(late, 0);
  EXPECT_EQ(early, 0);
  EXPECT_EQ(long_windows, 0);
}

}  // namespace
}  // namespace magloc::control

namespace magloc::control {
namespace {

class KalmanControllerTest : public ::testing::Test {
 protected:
  KalmanControllerTest()
      : rig_(LoadRig(DefaultRigPath())),
        coils_(std::make_shared<const physics::CoilArrayField>(physics::MakeCoilArray(rig_))) {}
  Rig rig_;
  std::shared_ptr<const physics::CoilArrayField> coils_;
};

TEST_F(KalmanControllerTest, AbsurdPosesAreRejectedCountedAndTheLoopRecovers) {
  ControllerConfig cfg;
  ASSERT_EQ(cfg.estimator, EstimatorKind::kKalman);
  LevitationController c(rig_, coils_, cfg);
  Setpoint sp;
  sp.position_m = Eigen::Vector3d(0, 0, 0.082);
  const double dt = 1.0 / cfg.rate_hz;
  const ControlOutput* o = nullptr;
  int k = 0;
  for (; k < 80; ++k) {
    c.OnPose(Pose(k * dt, sp.position_m));
    o = &c.Step(k * dt, sp);
  }
  ASSERT_EQ(o->state, ControllerState::kLevitating);
  ASSERT_TRUE(c.design().ok) << c.design().error;
  const CoilVector hover = o->currents_A;
  // A finite pose at 1e200 m, one just beyond the workspace margin, one NaN: each rejected,
  // counted and reported; the currents stay the hover currents.
  for (const Eigen::Vector3d& bad : {Eigen::Vector3d(1e200, 0, 0.08),
                                     Eigen::Vector3d(0, 0, rig_.workspace.z_max_m + 0.011),
                                     Eigen::Vector3d(0, std::nan(""), 0.08)}) {
    c.OnPose(Pose(k * dt, bad));
    o = &c.Step(k * dt, sp);
    ++k;
    EXPECT_EQ(o->state, ControllerState::kLevitating);
    EXPECT_TRUE(o->currents_A.allFinite());
    EXPECT_TRUE(std::isfinite(o->residual));
    EXPECT_LT((o->currents_A - hover).cwiseAbs().maxCoeff(), 0.05);
    EXPECT_LT((o->estimate.position_m - sp.position_m).norm(), 1e-4);
  }
  EXPECT_EQ(c.rejected_estimates(), 3);
  EXPECT_EQ(c.estimator().fault_count(estimate::Fault::kOutsideWorkspace), 2);
  // Good poses again: still levitating, no watchdog.
  for (int j = 0; j < 20; ++j, ++k) {
    c.OnPose(Pose(k * dt, sp.position_m));
    o = &c.Step(k * dt, sp);
  }
  EXPECT_EQ(o->state, ControllerState::kLevitating);
  EXPECT_EQ(c.watchdog_trips(), 0);
  // Only absurd poses for longer than the timeout: the watchdog trips and says why.
  const int n_bad = static_cast<int>(1.5 * cfg.watchdog_timeout_s / dt);
  for (int j = 0; j < n_bad; ++j, ++k) {
    c.OnPose(Pose(k * dt, Eigen::Vector3d(0, 0, 1e200)));
    o = &c.Step(k * dt, sp);
  }
  EXPECT_EQ(o->state, ControllerState::kWatchdog);
  EXPECT_EQ(c.watchdog_trips(), 1);
  EXPECT_STRNE(o->reason, "");
}

// Issue 21 (6): with alternation an estimate comes once a period (20 ms); the 50 ms watchdog
// allowed 2.5 of them, so three rejected frames in a row dropped the magnet. The timeout in
// force is at least 5 estimate periods.
TEST_F(KalmanControllerTest, AlternationWatchdogAllowsFiveEstimatePeriods) {
  ControllerConfig cfg;
  cfg.alternation.enabled = true;
  cfg.alternation.period_s = 0.02;
  cfg.alternation.window_s = 0.004;
  cfg.alternation.settle_s = 0.002;
  ASSERT_EQ(cfg.watchdog_timeout_s, 0.05);
  LevitationController c(rig_, coils_, cfg);
  EXPECT_NEAR(c.config().watchdog_timeout_s, 0.1, 1e-12);
  Setpoint sp;
  sp.position_m = Eigen::Vector3d(0, 0, 0.082);
  const double dt = 1.0 / cfg.rate_hz;
  const int per_period = 16;  // 800 Hz, 20 ms
  const ControlOutput* o = nullptr;
  int j = 0;
  // One pose a period (at the window's fourth cycle, sampled the cycle before); the frames of
  // periods 20, 21 and 22 are absurd (rejected), the rest good.
  for (; j < 40 * per_period; ++j) {
    if (j % per_period == 3) {
      const int period = j / per_period;
      const bool bad = period >= 20 && period <= 22;
      c.OnPose(Pose((j - 1) * dt, bad ? Eigen::Vector3d(0, 0, 1e200) : sp.position_m));
    }
    o = &c.Step(j * dt, sp);
  }
  EXPECT_EQ(c.rejected_estimates(), 3);
  EXPECT_EQ(c.watchdog_trips(), 0) << "three rejected frames in a row";
  EXPECT_NE(o->state, ControllerState::kWatchdog);
  // No poses at all: it trips after 5 periods (100 ms) of the last good sample, not before.
  const int last_sample_cycle = (j - per_period) / per_period * per_period + 2;
  const double last_sample = last_sample_cycle * dt;
  for (; c.watchdog_trips() == 0 && j < 80 * per_period; ++j) o = &c.Step(j * dt, sp);
  ASSERT_EQ(c.watchdog_trips(), 1);
  const double tripped_after = (j - 1) * dt - last_sample;
  EXPECT_GT(tripped_after, 0.1);
  EXPECT_LT(tripped_after, 0.1 + 2 * dt);
}

}  // namespace
}  // namespace magloc::control
