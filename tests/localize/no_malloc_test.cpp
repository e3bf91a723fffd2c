// Proves that a warm-started Solve() allocates nothing. This target compiles
// src/localize/lm_localizer.cpp itself with EIGEN_RUNTIME_NO_MALLOC defined (see
// CMakeLists.txt), so the localizer, its header-only TinySolver core (dipole_fit.h) and the
// G I product all run with Eigen's allocation check armed: any heap allocation by Eigen
// inside the guarded region aborts the test. The check is an eigen_assert, so this target is
// compiled with NDEBUG undefined (and the death test below proves the guard is live).
#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "EIGEN_RUNTIME_NO_MALLOC must be defined for this test"
#endif
#ifdef NDEBUG
#error "NDEBUG disables eigen_assert and with it the allocation check"
#endif

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "magloc/core/rig.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sim_paths.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::localize {
namespace {

void CheckWarmSolvesDoNotAllocate(const Rig& rig, LocalizerKind kind, bool background) {
  const physics::CoilArrayField coils = physics::MakeCoilArray(rig, physics::CoilModelKind::kExact);
  const Eigen::MatrixXd G = physics::GainMatrix(rig, coils);
  sensors::SimulatedArrayConfig cfg;
  cfg.spec = sensors::FutureSensor();
  cfg.truth = sensors::TruthModel::kDipole;
  sensors::SimulatedSensorArray array(rig, cfg, G);
  const auto path = sensors::HandTrajectory(rig.workspace, 20, 0.002, 3);
  // The dipole localizer does not remove coil field: give it coil-free readings.
  Eigen::VectorXd I =
      Eigen::VectorXd::Constant(rig.num_coils(), kind == LocalizerKind::kDipole ? 0.0 : 0.5);
  std::vector<sensors::SensorFrame> frames(path.size());
  for (std::size_t k = 0; k < path.size(); ++k) {
    array.SetTruth(path[k], I);
    array.Read(&frames[k], 0);
  }
  LocalizerOptions opt;
  opt.kind = kind;
  opt.sensor = cfg.spec;
  opt.fit_background = background;
  LmLocalizer loc(rig, opt, G);
  LocalizerInput in;
  in.currents_A = &I;
  in.frame = &frames[0];
  in.given_direction = &path[0].direction;
  PoseEstimate e = loc.Solve(in);  // Cold start, allowed to warm up anything lazily.
  ASSERT_TRUE(e.status == EstimateStatus::kColdStart) << ToString(e.status) << " " << e.reason;
  for (std::size_t k = 1; k < frames.size(); ++k) {
    in.frame = &frames[k];
    in.given_direction = &path[k].direction;
    Eigen::internal::set_is_malloc_allowed(false);
    e = loc.Solve(in);
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(e.status, EstimateStatus::kOk) << e.reason;
  }
  // A cold start inside the guard too (the grid scan and its LM solves).
  loc.Reset();
  Eigen::internal::set_is_malloc_allowed(false);
  e = loc.Solve(in);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(e.status, EstimateStatus::kColdStart) << e.reason;
}

TEST(NoMalloc, MaglevWarmSolve16) {
  CheckWarmSolvesDoNotAllocate(LoadRig(DefaultRigPath()), LocalizerKind::kMaglev, false);
}
TEST(NoMalloc, DipoleBackgroundWarmSolve16) {
  CheckWarmSolvesDoNotAllocate(LoadRig(DefaultRigPath()), LocalizerKind::kDipole, true);
}
TEST(NoMalloc, GivenOrientationWarmSolve16) {
  CheckWarmSolvesDoNotAllocate(LoadRig(DefaultRigPath()), LocalizerKind::kGivenOrientation, false);
}
TEST(NoMalloc, MaglevWarmSolve64) {
  CheckWarmSolvesDoNotAllocate(LoadRig(ModelsDir() + "/rig_64_sensors.yaml"), LocalizerKind::kMaglev,
                               false);
}

// The guard works: an allocation inside it aborts (death test).
TEST(NoMallocDeathTest, GuardCatchesAllocation) {
  EXPECT_DEATH(
      {
        Eigen::internal::set_is_malloc_allowed(false);
        Eigen::VectorXd v(100);
        v.setZero();
      },
      "");
}

}  // namespace
}  // namespace magloc::localize
