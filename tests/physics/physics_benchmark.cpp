// Google Benchmark: field, Jacobian, gain matrix G and wrench matrix A(pose) evaluation.
#include <benchmark/benchmark.h>

#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"

namespace magloc::physics {
namespace {

const Rig& DefaultRig() {
  static const Rig rig = LoadRig(DefaultRigPath());
  return rig;
}

MagnetPose Pose() {
  MagnetPose pose;
  pose.position_m = {0.01, -0.005, 0.08};
  pose.direction = Eigen::Vector3d(0.1, 0.2, 1.0).normalized();
  return pose;
}

void BM_DipoleField(benchmark::State& state) {
  const Eigen::Vector3d m(0.0, 0.02, 0.207), p(0.01, 0.0, 0.08), x(0.019, -0.057, 0.0);
  for (auto _ : state) benchmark::DoNotOptimize(DipoleField(m, p, x));
}
BENCHMARK(BM_DipoleField);

void BM_DipoleFieldWithJacobians(benchmark::State& state) {
  const Eigen::Vector3d u = Eigen::Vector3d(0.1, 0.2, 1.0).normalized(), p(0.01, 0.0, 0.08),
                        x(0.019, -0.057, 0.0);
  Eigen::Matrix3d Jp, Ju;
  for (auto _ : state) {
    benchmark::DoNotOptimize(DipoleFieldWithJacobians(0.208, p, u, x, &Jp, &Ju));
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_DipoleFieldWithJacobians);

void BM_CylinderField(benchmark::State& state) {
  const MagnetPose pose = Pose();
  const Eigen::Vector3d x(0.019, -0.057, 0.0);
  for (auto _ : state) benchmark::DoNotOptimize(CylinderMagnetField(DefaultRig().magnet, pose, x));
}
BENCHMARK(BM_CylinderField);

void BM_LoopField(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(LoopFieldRZ(0.01, 1.0, 0.03, -0.02));
}
BENCHMARK(BM_LoopField);

void BM_CoilFieldPerAmp(benchmark::State& state) {
  const auto kind = static_cast<CoilModelKind>(state.range(0));
  const CoilArrayField coils = MakeCoilArray(DefaultRig(), kind);
  const Eigen::Vector3d x(0.019, -0.057, 0.0);
  for (auto _ : state) benchmark::DoNotOptimize(coils.FieldPerAmp(9, x));
  state.SetLabel(kind == CoilModelKind::kTable ? "table" : "exact");
}
BENCHMARK(BM_CoilFieldPerAmp)->Arg(static_cast<int>(CoilModelKind::kTable))
    ->Arg(static_cast<int>(CoilModelKind::kExact));

void BM_CoilFieldWithGradient(benchmark::State& state) {
  const auto kind = static_cast<CoilModelKind>(state.range(0));
  const CoilArrayField coils = MakeCoilArray(DefaultRig(), kind);
  const Eigen::Vector3d x(0.01, -0.005, 0.08);
  Eigen::Matrix3d G;
  for (auto _ : state) {
    benchmark::DoNotOptimize(coils.FieldPerAmpWithGradient(9, x, &G));
    benchmark::ClobberMemory();
  }
  state.SetLabel(kind == CoilModelKind::kTable ? "table" : "exact");
}
BENCHMARK(BM_CoilFieldWithGradient)->Arg(static_cast<int>(CoilModelKind::kTable))
    ->Arg(static_cast<int>(CoilModelKind::kExact));

void BM_GainMatrix(benchmark::State& state) {
  const auto kind = static_cast<CoilModelKind>(state.range(0));
  const CoilArrayField coils = MakeCoilArray(DefaultRig(), kind);
  for (auto _ : state) benchmark::DoNotOptimize(GainMatrix(DefaultRig(), coils));
  state.SetLabel(kind == CoilModelKind::kTable ? "table" : "exact");
}
BENCHMARK(BM_GainMatrix)->Arg(static_cast<int>(CoilModelKind::kTable))
    ->Arg(static_cast<int>(CoilModelKind::kExact))->Unit(benchmark::kMicrosecond);

void BM_WrenchMatrix(benchmark::State& state) {
  const auto kind = static_cast<CoilModelKind>(state.range(0));
  const CoilArrayField coils = MakeCoilArray(DefaultRig(), kind);
  const MagnetPose pose = Pose();
  const double m = DefaultRig().magnet.Moment_Am2();
  for (auto _ : state) benchmark::DoNotOptimize(WrenchMatrix(coils, pose, m));
  state.SetLabel(kind == CoilModelKind::kTable ? "table" : "exact");
}
BENCHMARK(BM_WrenchMatrix)->Arg(static_cast<int>(CoilModelKind::kTable))
    ->Arg(static_cast<int>(CoilModelKind::kExact))->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace magloc::physics

BENCHMARK_MAIN();
