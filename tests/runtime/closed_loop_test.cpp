// The closed loop in lockstep: the runtime over the simulated world (sim::RunSimulated).
#include <gtest/gtest.h>

#include "magloc/localize/lm_localizer.h"
#include "magloc/sim/sim_run.h"

namespace magloc::sim {
namespace {

using control::ControllerState;
using control::ParseCoilModelError;
using control::PathKind;
using runtime::RunResult;

LocalizerFactory LmFactory() {
  return [](const std::string& name, const Rig& rig, const sensors::SensorSpec& spec,
            const Eigen::MatrixXd& gain) {
    localize::LocalizerOptions o;
    o.kind = localize::LocalizerKindByName(name);
    o.sensor = spec;
    return localize::MakeLocalizer(rig, o, gain);
  };
}

TEST(ClosedLoopTest, OptotrakHoldsWithoutModelError) {
  const Rig rig = LoadRig(DefaultRigPath());
  LevitationSimConfig cfg;
  cfg.coil_error = ParseCoilModelError("none");
  cfg.path.kind = PathKind::kHold;
  cfg.duration_s = 1.5;
  const RunResult r = RunSimulated(rig, cfg, nullptr, Scheduler::kLockstep);
  EXPECT_TRUE(r.stable) << r.failure;
  EXPECT_LT(r.tracking_m.rms, 0.05e-3);
  EXPECT_LE(r.max_abs_current_A, 4.0);
  EXPECT_EQ(r.watchdog_trips, 0);
  EXPECT_NEAR(r.control_rate_hz, 800.0, 2.0);
}

TEST(ClosedLoopTest, OptotrakFollowsTheCircleWithRealisticModelError) {
  const Rig rig = LoadRig(DefaultRigPath());
  LevitationSimConfig cfg;
  cfg.coil_error = ParseCoilModelError("realistic");
  cfg.path.kind = PathKind::kCircle;
  cfg.duration_s = 2.0;
  const RunResult r = RunSimulated(rig, cfg, nullptr, Scheduler::kLockstep);
  EXPECT_TRUE(r.stable) << r.failure;
  EXPECT_LT(r.tracking_m.rms, 0.5e-3);
  EXPECT_LT(r.orientation_rad.rms, 0.05);
}

TEST(ClosedLoopTest, LosingThePoseTripsTheWatchdogAndTheMagnetFalls) {
  const Rig rig = LoadRig(DefaultRigPath());
  LevitationSimConfig cfg;
  cfg.coil_error = ParseCoilModelError("none");
  cfg.path.kind = PathKind::kHold;
  cfg.duration_s = 1.0;
  cfg.optotrak.dropout_after_s = 0.3;
  // Without poses the tilt runs away within ~30 ms; let the run go on until the magnet lands
  // so the watchdog (50 ms) is seen.
  cfg.envelope_m = 1.0;
  cfg.envelope_rad = 4.0;
  double tripped_at = -1.0;
  double current_at_end = 1.0;
  const RunResult r = RunSimulated(rig, cfg, nullptr, Scheduler::kLockstep,
                                   [&](const runtime::CycleSnapshot& s) {
    if (s.control->state == ControllerState::kWatchdog && tripped_at < 0.0) tripped_at = s.t_s;
    current_at_end = s.control->currents_A.cwiseAbs().maxCoeff();
    return true;
  });
  EXPECT_FALSE(r.stable);
  EXPECT_EQ(r.watchdog_trips, 1) << r.failure << " at " << r.fell_at_s;
  // Trips one timeout (50 ms) after the last pose, give or take a cycle.
  EXPECT_NEAR(tripped_at, 0.35, 0.003);
  EXPECT_NE(r.failure.find("fell"), std::string::npos) << r.failure;
  EXPECT_LT(current_at_end, 4.0);
}

TEST(ClosedLoopTest, MaglevLocalizerOnTheFutureSensorClosesTheLoopWithAnExactCoilModel) {
  const Rig rig = LoadRig(DefaultRigPath());
  LevitationSimConfig cfg;
  cfg.control_source = "maglev";
  cfg.sensor = "future";
  cfg.coil_error = ParseCoilModelError("none");
  cfg.duration_s = 1.5;
  const RunResult r = RunSimulated(rig, cfg, LmFactory(), Scheduler::kLockstep);
  EXPECT_TRUE(r.stable) << r.failure;
  EXPECT_LT(r.tracking_m.rms, 1e-3);
  EXPECT_GT(r.localizers.at("maglev").good, 1400);
}

// An eddy lag of 1 ms in the plant: unmodelled, the coil field the localizer subtracts is off
// by tau dI/dt (tens of gauss) and the loop falls; the same lag in the localizer stage's model
// (runtime::LaggedCurrents) subtracts what the sensors saw and the loop holds as without a lag.
TEST(ClosedLoopTest, AnEddyLagModelledInTheLocalizerStageKeepsTheFutureSensorLoop) {
  const Rig rig = LoadRig(DefaultRigPath());
  LevitationSimConfig cfg;
  cfg.control_source = "maglev";
  cfg.sensor = "future";
  cfg.coil_error = ParseCoilModelError("none");
  cfg.duration_s = 1.5;
  const RunResult none = RunSimulated(rig, cfg, LmFactory(), Scheduler::kLockstep);
  ASSERT_TRUE(none.stable) << none.failure;
  cfg.eddy_tau_s = 1e-3;
  const RunResult unmodelled = RunSimulated(rig, cfg, LmFactory(), Scheduler::kLockstep);
  EXPECT_FALSE(unmodelled.stable);
  cfg.eddy_model_tau_s = 1e-3;
  const RunResult modelled = RunSimulated(rig, cfg, LmFactory(), Scheduler::kLockstep);
  EXPECT_TRUE(modelled.stable) << modelled.failure;
  EXPECT_NEAR(modelled.tracking_m.rms, none.tracking_m.rms, 0.1 * none.tracking_m.rms);
  EXPECT_EQ(modelled.localizers.at("maglev").good, none.localizers.at("maglev").good);
}

TEST(ClosedLoopTest, Hmc5983SaturatesWhenTheCoilsWork) {
  const Rig rig = LoadRig(DefaultRigPath());
  LevitationSimConfig cfg;
  cfg.magnetic_localizers = {"maglev"};
  cfg.sensor = "hmc5983";
  cfg.coil_error = ParseCoilModelError("none");
  cfg.duration_s = 1.0;
  // Every frame reaches a cycle's snapshot as new (a 6 ms conversion never completes on a
  // control cycle's plant step; `record --path levitate` records the frames it is shown).
  long shown = 0;
  const RunResult r = RunSimulated(rig, cfg, LmFactory(), Scheduler::kLockstep,
                                   [&](const runtime::CycleSnapshot& c) {
                                     shown += c.new_frame ? 1 : 0;
                                     return true;
                                   });
  EXPECT_TRUE(r.stable) << r.failure;  // The Optotrak flies it.
  // Coils at ~1-4 A make tens of gauss at the sensors; the HMC5983 reads +-8.1 G.
  EXPECT_GT(r.saturated_axis_fraction, 0.1);
  EXPECT_GT(r.frames, 150);
  EXPECT_EQ(shown, r.frames) << "frames 6.25 ms apart, cycles 1.25 ms: each one shown once";
}

TEST(ClosedLoopTest, AlternationWithTheOptotrakHoldsAndCostsTracking) {
  const Rig rig = LoadRig(DefaultRigPath());
  LevitationSimConfig cfg;
  cfg.coil_error = ParseCoilModelError("none");
  cfg.path.kind = PathKind::kHold;
  cfg.duration_s = 1.5;
  const RunResult plain = RunSimulated(rig, cfg, nullptr, Scheduler::kLockstep);
  cfg.controller.alternation.enabled = true;
  cfg.controller.alternation.period_s = 0.02;
  cfg.controller.alternation.window_s = 0.006;
  cfg.controller.alternation.settle_s = 0.003;
  const RunResult alt = RunSimulated(rig, cfg, nullptr, Scheduler::kLockstep);
  EXPECT_TRUE(alt.stable) << alt.failure;
  // The magnet falls ~0.18 mm in each 6 ms window, so tracking is worse than without.
  EXPECT_GT(alt.tracking_m.max, 0.05e-3);
  EXPECT_GT(alt.tracking_m.rms, 2.0 * plain.tracking_m.rms);
}

}  // namespace
}  // namespace magloc::sim
