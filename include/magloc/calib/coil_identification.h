// Identifies each coil's physical parameters — field gain, winding centre, axis tilt — from the
// coil test of section 4.2.2, so that the field of the coils everywhere (G at the sensors and
// the wrench matrix A(pose) at the magnet) comes from one identified model rather than only G
// at the sensors.
//
// Data: coil i's column of the empirical gain matrix (CoilTestAnalysis::empirical_G: per sensor
// axis k, the least-squares slope of the single steps of coil i through the zero-current
// baseline), entries with >= min_steps unsaturated steps, each with the 1-sigma noise
// sigma_G = CoilTestAnalysis::predicted_gain_sigma_TpA.
// Model: G_k(p_i) = g s_k . B1(x_k - c; a), B1 the per-ampere field of the coil type
// (physics::CoilFieldModel, the table or the exact evaluator) at sensor position x_k projected
// on sensor axis s_k, with
//   p_i = (g, c - c0 [mm], t1, t2 [mrad]),  a = TiltAxis(a0, t1, t2) (core/coil_model_error.h),
// about the nominal coil (c0, a0). This is the same parameterization as PerturbCoils, so in
// simulation the plant's coils are exactly representable and the fit converges to them.
// Fit: per coil, ceres::Problem, LM, residuals (G_emp - G_model) / sigma_G under a Cauchy loss
// (scale 3 sigma: one chip with a post-overload offset must not pull the fit), central numeric
// differences (the field models are not templated). Covariance: ceres::Covariance of the six
// parameters, i.e. (J^T J)^-1 in sigma-normalized residuals, inflated by the squared robust
// residual scale (1.4826 median |r|) when it exceeds 1 (the data noisier than predicted).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/calib/coil_test.h"
#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"

namespace magloc::calib {

struct CoilIdentificationOptions {
  physics::CoilModelKind field = physics::CoilModelKind::kTable;
  int min_steps = 4;         ///< Entries of empirical_G with fewer unsaturated steps are unused.
  bool fit_tilt = true;      ///< False: gain and centre only (tilt held at the nominal axis).
  int max_iterations = 50;
  double cauchy_scale = 3.0;  ///< Robust loss scale, in sigmas.
};

/// Parameter vector order and units of IdentifiedCoil::covariance and sigma.
enum CoilParameter { kGain = 0, kCentreX_mm, kCentreY_mm, kCentreZ_mm, kTilt1_mrad, kTilt2_mrad };

struct IdentifiedCoil {
  CoilSpec coil;                       ///< The nominal coil with the identified parameters.
  Eigen::Matrix<double, 6, 1> delta;   ///< (g, dc [mm], t [mrad]) as fitted.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> sigma = Eigen::Matrix<double, 6, 1>::Zero();  ///< sqrt(diag).
  int used_axes = 0;
  double rms_residual_sigma = 0.0;  ///< Rms of the residuals, in sigma_G.
  bool ok = false;                  ///< Converged with a usable covariance and enough data.
  std::string message;              ///< Why not ok ("" when ok).
};

struct CoilIdentification {
  std::vector<IdentifiedCoil> coils;
  int failed = 0;
  /// The identified coils (a coil that failed keeps its nominal parameters).
  std::vector<CoilSpec> Specs() const;
};

/// Identifies every coil of `nominal` from a coil-test analysis of the same rig.
/// @throws std::invalid_argument when the analysis does not match the rig or lacks data.
CoilIdentification IdentifyCoils(const Rig& nominal, const CoilTestAnalysis& analysis,
                                 const CoilIdentificationOptions& options = {});

/// Identified-vs-true parameter error over coils (rms and max): relative gain, centre (m),
/// axis angle (rad); and how many coils fall within 3 sigma on every parameter.
struct CoilParameterError {
  double gain_rms = 0.0, gain_max = 0.0;
  double centre_rms_m = 0.0, centre_max_m = 0.0;
  double tilt_rms_rad = 0.0, tilt_max_rad = 0.0;
  int within_3_sigma = 0;
  int coils = 0;
};
CoilParameterError CompareCoils(const CoilIdentification& identified,
                                const std::vector<CoilSpec>& truth);
/// The same measures between two coil lists (e.g. the nominal model against the truth).
CoilParameterError CompareCoils(const std::vector<CoilSpec>& model,
                                const std::vector<CoilSpec>& truth);

/// Saves identified coils as YAML (format magloc-coils-1: per coil centre_mm, axis, gain and
/// the 1-sigma of each parameter). @throws std::runtime_error when the file cannot be written.
void SaveIdentifiedCoils(const CoilIdentification& id, const std::string& description,
                         const std::string& path);
/// True when `path` is a magloc-coils-1 file.
bool IsIdentifiedCoilsFile(const std::string& path);
/// Loads identified coils onto `nominal`'s coils (winding geometry from the rig).
/// @throws std::runtime_error "path: key: what is wrong".
std::vector<CoilSpec> LoadIdentifiedCoils(const std::string& path, const Rig& nominal);

}  // namespace magloc::calib
