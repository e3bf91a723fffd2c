// Localizer solves per second, one thread. Warm: frames along the hand
// trajectory 2 ms apart, each solve warm-started from the previous. Cold: random workspace
// poses with Reset() before each solve. Future sensor noise, cylinder truth, exact coil model.
#include <random>

#include <benchmark/benchmark.h>

#include "magloc/core/rig.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sim_paths.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::localize {
namespace {

struct Fixture {
  Rig rig = LoadRig(DefaultRigPath());
  Eigen::MatrixXd G;
  std::vector<sensors::SensorFrame> warm, cold;
  std::vector<Eigen::VectorXd> currents;
  std::vector<Eigen::Vector3d> warm_dir, cold_dir;
  static constexpr int kFrames = 1000;

  Fixture() {
    G = physics::GainMatrix(rig, physics::MakeCoilArray(rig, physics::CoilModelKind::kExact));
    sensors::SimulatedArrayConfig cfg;
    cfg.spec = sensors::FutureSensor();
    sensors::SimulatedSensorArray array(rig, cfg, G);
    const auto path = sensors::HandTrajectory(rig.workspace, kFrames, 0.002, 1);
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<double> u(-4.0, 4.0);
    warm.resize(kFrames);
    cold.resize(kFrames);
    for (int k = 0; k < kFrames; ++k) {
      Eigen::VectorXd I(rig.num_coils());
      for (int i = 0; i < I.size(); ++i) I[i] = u(rng);
      currents.push_back(I);
      array.SetTruth(path[static_cast<std::size_t>(k)], I);
      array.Read(&warm[static_cast<std::size_t>(k)], 0);
      warm_dir.push_back(path[static_cast<std::size_t>(k)].direction);
      const MagnetPose p = sensors::RandomWorkspacePose(rig.workspace, &rng);
      array.SetTruth(p, I);
      array.Read(&cold[static_cast<std::size_t>(k)], 0);
      cold_dir.push_back(p.direction);
    }
  }
};

const Fixture& F() {
  static const Fixture f;
  return f;
}

// Both kinds see readings with coil field in them; the dipole kind gets G I subtracted here
// (outside the timing) so that it fits the same magnet-only problem: the maglev-dipole
// difference is then exactly the cost of removing the coil field inside Solve().
void Run(benchmark::State& state, LocalizerKind kind, bool warm) {
  const Fixture& f = F();
  LocalizerOptions opt;
  opt.kind = kind;
  opt.sensor = sensors::FutureSensor();
  LmLocalizer loc(f.rig, opt, kind == LocalizerKind::kDipole ? Eigen::MatrixXd() : f.G);
  std::vector<sensors::SensorFrame> frames = warm ? f.warm : f.cold;
  if (kind == LocalizerKind::kDipole) {
    for (std::size_t k = 0; k < frames.size(); ++k) {
      frames[k].field_T.head(48) -= f.G * f.currents[k];
    }
  }
  std::size_t k = 0;
  long iters = 0;
  for (auto _ : state) {
    if (!warm) loc.Reset();
    LocalizerInput in;
    in.frame = &frames[k];
    in.currents_A = &f.currents[k];
    in.given_direction = warm ? &f.warm_dir[k] : &f.cold_dir[k];
    const PoseEstimate e = loc.Solve(in);
    iters += e.iterations;
    benchmark::DoNotOptimize(e.pose.position_m.data());
    if (++k == frames.size()) k = 0;
  }
  state.counters["solves_per_second"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["lm_iterations"] = static_cast<double>(iters) / state.iterations();
}

void BM_DipoleWarm(benchmark::State& s) { Run(s, LocalizerKind::kDipole, true); }
void BM_MaglevWarm(benchmark::State& s) { Run(s, LocalizerKind::kMaglev, true); }
void BM_GivenOrientationWarm(benchmark::State& s) { Run(s, LocalizerKind::kGivenOrientation, true); }
void BM_DipoleCold(benchmark::State& s) { Run(s, LocalizerKind::kDipole, false); }
void BM_MaglevCold(benchmark::State& s) { Run(s, LocalizerKind::kMaglev, false); }
void BM_GivenOrientationCold(benchmark::State& s) { Run(s, LocalizerKind::kGivenOrientation, false); }
BENCHMARK(BM_DipoleWarm);
BENCHMARK(BM_MaglevWarm);
BENCHMARK(BM_GivenOrientationWarm);
BENCHMARK(BM_DipoleCold);
BENCHMARK(BM_MaglevCold);
BENCHMARK(BM_GivenOrientationCold);

}  // namespace
}  // namespace magloc::localize

BENCHMARK_MAIN();
