// How the plant's (real) coils differ from the model's: a seeded set of per-coil errors — the one
// coil-perturbation model of magloc (levitation plant, coil test, calibration studies).
//
//   --coil-model-error none       the plant's coils are the model's.
//   --coil-model-error realistic  gain ~ N(1, 2%), centre offset ~ N(0, 0.5 mm) per axis, axis
//                                 tilt ~ N(0, 1 deg) per tangent component. Why: these coils are
//                                 wound by hand (thesis 3.4, 4.2.2); a winding count or wire
//                                 packing off by a few percent, placement within a millimetre
//                                 and a degree of tilt are what one gets from a careful build
//                                 whose model has been checked with a gaussmeter, i.e. a
//                                 *calibrated-by-hand* model. (The thesis's raw Radia model
//                                 was off by 20-68%, Table 4-11; a model fitted in place can do
//                                 better than 2%, which the FRACTION form explores.)
//   --coil-model-error FRACTION   gain ~ N(1, FRACTION) only, e.g. 0.001 = 0.1% (or "0.1%").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/core/rig.h"

namespace magloc {

struct CoilModelError {
  std::string label = "none";      ///< As given: "none", "realistic", "0.1%".
  double gain_sigma = 0.0;         ///< Relative (1-sigma) per-coil gain error.
  double centre_sigma_m = 0.0;     ///< Per-axis centre offset (1-sigma).
  double tilt_sigma_rad = 0.0;     ///< Per tangent component (1-sigma).
};

/// Parses "none", "realistic", "0.001" or "0.1%". @throws std::invalid_argument.
CoilModelError ParseCoilModelError(const std::string& text);

/// The plant's coils: `nominal` with seeded errors applied (std::mt19937_64(seed ^ 0xC011)):
/// gain *= 1 + gain_sigma n, centre += centre_sigma (n, n, n), axis rotated by tilt_sigma
/// (n e1 + n e2) about the tangent basis of CoilTangentBasis. Six normals are drawn per coil
/// whatever is used, so the sequence does not depend on which errors are on.
std::vector<CoilSpec> PerturbCoils(const std::vector<CoilSpec>& nominal,
                                   const CoilModelError& error, std::uint64_t seed);

/// The tangent basis (e1, e2) of a coil axis used for tilts: e1 = normalize(a x axis) with
/// a = x (or y when the axis is near x), e2 = axis x e1.
void CoilTangentBasis(const Eigen::Vector3d& axis, Eigen::Vector3d* e1, Eigen::Vector3d* e2);
/// `axis` tilted by tangent angles (t1, t2) in that basis: rotation about t1 e1 + t2 e2.
Eigen::Vector3d TiltAxis(const Eigen::Vector3d& axis, double t1, double t2);

}  // namespace magloc
