// The coil test of section 4.2.2 run in place on a simulated plant (`--coil-model
// calibrated[:FRAMES]` / `empirical[:FRAMES]` on `sim levitate`, `demo`, `levitate --sensors
// sim`, the study): the plant's (perturbed) coils driven step by step, read by the run's own
// sensor model, analysed, and either each coil identified (gain, centre, tilt) or the measured
// gain matrix kept as the lab's coil model. The figures say how far each model is from the
// plant; the caller prints them.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/calib/coil_identification.h"
#include "magloc/core/coil_model_error.h"
#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/recorded_sample.h"

namespace magloc::sim {

struct InPlaceCoilTestConfig {
  int frames_per_step = 32;
  /// True: keep the measured gain matrix (empirical); false: identify every coil.
  bool empirical = false;
  std::string sensor = "hmc5983";  ///< The run's sensor (sensors::SensorSpecByName).
  CoilModelError coil_error;       ///< The plant's coils: the nominal ones perturbed so.
  std::uint64_t seed = 1;          ///< The run's seed (coil perturbation; the test's noise).
  physics::CoilModelKind plant_field = physics::CoilModelKind::kTable;
  physics::CoilModelKind model_field = physics::CoilModelKind::kTable;
  /// "" when usable, else "key: what is wrong".
  std::string Validate() const;
};

struct InPlaceCoilTestResult {
  /// The measured gain matrix (3S x N, T/A): the coil model when `empirical`.
  std::shared_ptr<const Eigen::MatrixXd> empirical_G;
  /// The identified coils (a coil that failed keeps its nominal parameters); empty when
  /// `empirical`.
  std::vector<CoilSpec> identified_coils;
  int failed_coils = 0;
  calib::CoilParameterError identified_vs_plant;  ///< When identified.
  calib::CoilParameterError nominal_vs_plant;
  /// Relative error of each gain matrix against the plant's (calib::GainMatrixRelativeError).
  double identified_G_error = 0.0;  ///< When identified.
  double empirical_G_error = 0.0;
  double physical_G_error = 0.0;  ///< The nominal coils' model.
  /// What the lab knows of each model's error, from the test's own data (no truth): the
  /// identified coils' G against the measured G (the fit's residual, noise included), and the
  /// measured G's own noise (its predicted 1-sigma per entry, mean |error| over mean |G|), both
  /// weighted as calib::GainMatrixRelativeError.
  double identified_residual = 0.0;  ///< When identified.
  double empirical_noise = 0.0;
};

/// @throws std::invalid_argument for an invalid config or an unknown sensor.
InPlaceCoilTestResult RunInPlaceCoilTest(const Rig& rig, const InPlaceCoilTestConfig& config);

/// The board's coil test on a simulated plant (`magloc coil-test --source sim`): the plant's
/// coils are the rig's perturbed by `coil_error` (seeded), their field computed exactly, and the
/// board's sensor reads every step (the HMC5983 at gain 7: rated range masked, post-overload
/// offsets, set/reset; calib::CoilTestSimOptions' rate, noise and quantization).
struct BoardCoilTestConfig {
  int frames_per_step = 8;
  CoilModelError coil_error;
  std::uint64_t seed = 1;
  /// "" when usable, else "--flag: what is wrong".
  std::string Validate() const;
};

struct BoardCoilTestRun {
  std::vector<sensors::RecordedSample> samples;  ///< What the board recorded.
  std::vector<CoilSpec> plant_coils;             ///< The truth, for scoring an analysis.
  Eigen::MatrixXd plant_G;                       ///< 3S x N (T/A), exact field.
};

/// `progress(done, total)` per simulated step. @throws std::invalid_argument for a bad config.
BoardCoilTestRun SimulateBoardCoilTest(const Rig& rig, const BoardCoilTestConfig& config,
                                       const std::function<void(int, int)>& progress = nullptr);

}  // namespace magloc::sim
