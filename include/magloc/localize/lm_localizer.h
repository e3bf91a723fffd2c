// LmLocalizer: the Levenberg-Marquardt magnet localizers of section 3.7, behind Localizer.
//
//   kind kDipole           - the original algorithm (Hu et al.): fit a dipole to the readings.
//   kind kMaglev           - the thesis's new algorithm: fit a dipole to B_measured - G I, with
//                            G the 3S x N coil gain matrix (constant per rig, given at
//                            construction) and I the currents of the frame (one product/frame).
//   kind kGivenOrientation - position only, the direction comes with the input (IMU, 4.2.1);
//                            coil field removed too when G is given.
//   fit_background         - the uniform background field as 3 more unknowns (any kind).
//
// Per solve: target t = reading (- G I); weights w = 1/sigma from the noise model
// (sensor_spec.h ReadingSigma_T: floor, quantization and the proportional part, from the
// measured reading) or a constant 1/(1 G) when unweighted (the thesis); invalid axes get w = 0.
// Warm start from the previous good estimate; if there is none, or the warm result fails a
// gate, a cold start: the grid scan of dipole_fit.h over the workspace (every grid_spacing_m,
// plus the workspace's edges), then LM from the cold_candidates best grid points, keeping the
// lowest cost. Gates (status kImplausible, reason says which):
//   "outside space"  - position outside the workspace grown by workspace_margin_m;
//   "residual high"  - chi2 > n + gate_sigmas sqrt(2 n) + gate_floor, where chi2 is
//                      sum (r/sigma)^2 (noise-weighted) or n sum r^2 / sum sigma^2
//                      (unweighted: the aggregate residual against the aggregate noise), with
//                      sigma^2 = noise^2 + (model_error_fraction |t|)^2
//                      + (coil_model_error_fraction |G I|)^2 (dipole-vs-cylinder and coil-model
//                      error, which no noise model covers).
// Cold-started estimates that pass carry kColdStart; the next warm solve confirms them (kOk).
// Covariance: (J^T J)^-1 at the solution, times the residual variance when unweighted.
//
// Solve() allocates nothing, throws nothing, logs nothing (tests/localize/no_malloc_test.cpp).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/core/rig.h"
#include "magloc/localize/dipole_fit.h"
#include "magloc/localize/localizer.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::localize {

enum class LocalizerKind { kDipole, kMaglev, kGivenOrientation };
enum class Weighting { kNoise, kNone };
/// "dipole" | "maglev" | "given-orientation". @throws std::invalid_argument.
LocalizerKind LocalizerKindByName(const std::string& name);
const char* ToString(LocalizerKind kind);
/// "noise" | "none". @throws std::invalid_argument.
Weighting WeightingByName(const std::string& name);

struct LocalizerOptions {
  LocalizerKind kind = LocalizerKind::kMaglev;
  Weighting weighting = Weighting::kNoise;
  bool fit_background = false;
  /// The noise model the weights and the residual gate assume (background_T unused).
  sensors::SensorSpec sensor = sensors::IdealSensor();
  sensors::NoiseModel noise;
  /// Lower bound of any sigma (T).
  double min_sigma_T = 1e-9;
  /// Unweighted residuals are in units of this field (T): 1 G.
  double unweighted_scale_T = 1e-4;
  double model_error_fraction = 3e-3;
  double coil_model_error_fraction = 1e-4;
  double gate_sigmas = 8.0;
  double gate_floor = 20.0;
  double workspace_margin_m = 0.01;
  /// Cold start: grid spacing (m) and how many of the best grid points LM starts from.
  double grid_spacing_m = 0.04;
  int cold_candidates = 3;
  /// Fewest valid axes a solve accepts (more than the unknowns).
  int min_valid_axes = 9;
  FitOptions fit;
};

class LmLocalizer final : public Localizer {
 public:
  /// `gain_matrix` (3S x N, T/A) is required for kMaglev, optional for kGivenOrientation.
  /// @throws std::invalid_argument for a missing/mis-sized G or an unusable rig.
  LmLocalizer(const Rig& rig, LocalizerOptions options,
              Eigen::MatrixXd gain_matrix = Eigen::MatrixXd());
  ~LmLocalizer() override;

  std::string name() const override;
  PoseEstimate Solve(const LocalizerInput& input) override;
  void Reset() override { have_last_ = false; }

  const LocalizerOptions& options() const { return options_; }
  /// The background field fitted in the last solve (T; zero unless fit_background).
  const Eigen::Vector3d& background_T() const { return last_background_T_; }
  int num_grid_points() const { return static_cast<int>(grid_.size()); }

 private:
  bool Plausible(const FitResult& fit, const char** reason) const;

  LocalizerOptions options_;
  Workspace workspace_;
  FitGeometry geometry_;
  Eigen::MatrixXd gain_;
  std::unique_ptr<FitCoreBase> core_;
  std::vector<Eigen::Vector3d> grid_;
  FitData data_;
  Eigen::VectorXd coil_field_T_;
  FitResult warm_, cold_;
  bool have_last_ = false;
  MagnetPose last_;
  Eigen::Vector3d last_background_T_ = Eigen::Vector3d::Zero();
};

/// The options the runtime's localizers fly with, made in this one place for every user (the
/// levitation runs, replay, calibration validation, the coil test, `record --localizer`):
/// `kind`, noise weighting and gates from `sensor`'s noise model, and a residual gate that
/// allows for a coil model wrong by `coil_model_error_fraction` (never below 1e-4); every other
/// field at its default.
LocalizerOptions RuntimeLocalizerOptions(LocalizerKind kind, const sensors::SensorSpec& sensor,
                                         double coil_model_error_fraction);

/// Builds an LmLocalizer for `kind` with default options otherwise.
std::unique_ptr<Localizer> MakeLocalizer(const Rig& rig, const LocalizerOptions& options,
                                         const Eigen::MatrixXd& gain_matrix = Eigen::MatrixXd());

}  // namespace magloc::localize
