// Control-cycle cost: wrench matrix, allocation, and a whole controller Step.
#include <benchmark/benchmark.h>

#include "magloc/control/levitation_controller.h"
#include "magloc/physics/coil_field.h"

namespace {
using namespace magloc;

void BM_ControllerStep(benchmark::State& state) {
  const Rig rig = LoadRig(DefaultRigPath());
  auto coils = std::make_shared<const physics::CoilArrayField>(physics::MakeCoilArray(rig));
  control::LevitationController c(rig, coils, control::ControllerConfig{});
  control::Setpoint sp;
  sp.position_m = Eigen::Vector3d(0.01, 0.0, 0.08);
  localize::PoseEstimate e;
  e.status = localize::EstimateStatus::kOk;
  e.pose.position_m = Eigen::Vector3d(0.011, 0.001, 0.079);
  double t = 0.0;
  for (auto _ : state) {
    e.utime_sample = static_cast<std::int64_t>(t * 1e6);
    c.OnPose(e);
    benchmark::DoNotOptimize(c.Step(t, sp).currents_A.data());
    t += 1.0 / 800.0;
  }
}
BENCHMARK(BM_ControllerStep);

}  // namespace
BENCHMARK_MAIN();
