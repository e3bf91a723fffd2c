#include "magloc/sim/in_place_coil_test.h"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "magloc/calib/coil_test.h"
#include "magloc/core/units.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::sim {

std::string InPlaceCoilTestConfig::Validate() const {
  if (frames_per_step < 1 || frames_per_step > 1024) {
    return fmt::format("frames_per_step: must be in 1..1024, got {}", frames_per_step);
  }
  return "";
}

namespace {

// The measured G's relative noise as calib::GainMatrixRelativeError weighs an error (sum |dG| /
// sum |G| over the entries whose field at 0.8 A is within 8.1 G): a Gaussian error of sigma has
// mean |dG| = sigma sqrt(2 / pi).
double MeasuredGainNoise(const calib::CoilTestAnalysis& a) {
  const Eigen::MatrixXd& G = a.empirical_G;
  double sum_abs = 0.0;
  long n = 0;
  for (Eigen::Index i = 0; i < G.size(); ++i) {
    const double g = std::abs(G.data()[i]);
    if (!std::isfinite(g) || g * 0.8 > 8.1e-4) continue;
    sum_abs += g;
    ++n;
  }
  if (!(sum_abs > 0.0)) return 0.0;
  return std::sqrt(2.0 / kPi) * a.predicted_gain_sigma_TpA * static_cast<double>(n) / sum_abs;
}

}  // namespace

InPlaceCoilTestResult RunInPlaceCoilTest(const Rig& rig, const InPlaceCoilTestConfig& config) {
  if (const std::string e = config.Validate(); !e.empty()) throw std::invalid_argument(e);
  const sensors::SensorSpec spec = sensors::SensorSpecByName(config.sensor);
  Rig plant_rig = rig;
  plant_rig.coils = PerturbCoils(rig.coils, config.coil_error, config.seed);
  const Eigen::MatrixXd plant_G =
      physics::GainMatrix(plant_rig, physics::MakeCoilArray(plant_rig, config.plant_field));
  const Eigen::MatrixXd model_G =
      physics::GainMatrix(rig, physics::MakeCoilArray(rig, config.model_field));
  // The run's own sensor reads the test: its rate, noise, quantization, range and overloads.
  calib::CoilTestSimOptions t;
  t.frames_per_step = config.frames_per_step;
  t.rate_hz = spec.rate_Hz > 0 ? spec.rate_Hz : 1000.0;
  t.noise_T = spec.noise_floor_T;
  t.lsb_T = spec.lsb_T;
  t.max_count = spec.lsb_T > 0 ? spec.max_count : 1 << 30;
  t.range_T = spec.range_T;
  t.overload_offset_sigma_T = spec.overload_offset_sigma_T;
  t.set_reset_period_s = spec.set_reset_period_s;
  t.seed = config.seed + 7919;  // the test's noise, apart from the run's
  const calib::CoilTestAnalysis a =
      calib::AnalyzeCoilTest(rig, calib::SimulateCoilTest(rig, plant_G, t), model_G, spec);

  InPlaceCoilTestResult r;
  r.empirical_noise = MeasuredGainNoise(a);
  r.empirical_G = std::make_shared<const Eigen::MatrixXd>(a.empirical_G);
  r.empirical_G_error = calib::GainMatrixRelativeError(a.empirical_G, plant_G);
  r.physical_G_error = calib::GainMatrixRelativeError(model_G, plant_G);
  r.nominal_vs_plant = calib::CompareCoils(rig.coils, plant_rig.coils);
  if (config.empirical) return r;
  calib::CoilIdentificationOptions io;
  io.field = config.model_field;
  const calib::CoilIdentification id = calib::IdentifyCoils(rig, a, io);
  r.identified_coils = id.Specs();
  r.failed_coils = id.failed;
  r.identified_vs_plant = calib::CompareCoils(id, plant_rig.coils);
  Rig id_rig = rig;
  id_rig.coils = r.identified_coils;
  const Eigen::MatrixXd id_G =
      physics::GainMatrix(id_rig, physics::MakeCoilArray(id_rig, config.model_field));
  r.identified_G_error = calib::GainMatrixRelativeError(id_G, plant_G);
  r.identified_residual = calib::GainMatrixRelativeError(id_G, a.empirical_G);
  return r;
}

std::string BoardCoilTestConfig::Validate() const {
  if (frames_per_step < 1 || frames_per_step > 1000) {
    return fmt::format("--frames-per-step: expected 1..1000, got {}", frames_per_step);
  }
  return "";
}

BoardCoilTestRun SimulateBoardCoilTest(const Rig& rig, const BoardCoilTestConfig& config,
                                       const std::function<void(int, int)>& progress) {
  if (const std::string e = config.Validate(); !e.empty()) throw std::invalid_argument(e);
  BoardCoilTestRun run;
  Rig plant_rig = rig;
  plant_rig.coils = PerturbCoils(rig.coils, config.coil_error, config.seed);
  run.plant_coils = plant_rig.coils;
  run.plant_G = physics::GainMatrix(
      plant_rig, physics::MakeCoilArray(plant_rig, physics::CoilModelKind::kExact));
  calib::CoilTestSimOptions o;
  o.frames_per_step = config.frames_per_step;
  o.seed = config.seed;
  const sensors::SensorSpec hmc = sensors::Hmc5983Gain7();
  o.range_T = hmc.range_T;
  o.overload_offset_sigma_T = hmc.overload_offset_sigma_T;
  o.set_reset_period_s = hmc.set_reset_period_s;
  run.samples = calib::SimulateCoilTest(rig, run.plant_G, o, progress);
  return run;
}

}  // namespace magloc::sim
