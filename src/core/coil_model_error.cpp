#include "magloc/core/coil_model_error.h"
#include "magloc/core/quote.h"

#include <cmath>
#include <random>
#include <stdexcept>

#include <Eigen/Geometry>

#include "magloc/core/units.h"

namespace magloc {

CoilModelError ParseCoilModelError(const std::string& text) {
  CoilModelError e;
  e.label = text;
  if (text == "none") return e;
  if (text == "realistic") {
    e.gain_sigma = 0.02;
    e.centre_sigma_m = 0.5e-3;
    e.tilt_sigma_rad = 1.0 * kPi / 180.0;
    return e;
  }
  std::string num = text;
  double scale = 1.0;
  if (!num.empty() && num.back() == '%') {
    num.pop_back();
    scale = 0.01;
  }
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(num, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != num.size() || !std::isfinite(v) || v < 0.0 || v * scale > 1.0) {
    throw std::invalid_argument(
        "--coil-model-error: expected none, realistic, a fraction in "
        "[0, 1] or a percentage, got " +
        Quoted(text));
  }
  e.gain_sigma = v * scale;
  return e;
}

std::vector<CoilSpec> PerturbCoils(const std::vector<CoilSpec>& nominal,
                                   const CoilModelError& error, std::uint64_t seed) {
  std::vector<CoilSpec> out = nominal;
  std::mt19937_64 rng(seed ^ 0xC011ULL);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (CoilSpec& c : out) {
    // Draw all six numbers for every coil so the sequence does not depend on which are used.
    const double g = normal(rng), dx = normal(rng), dy = normal(rng), dz = normal(rng);
    const double t1 = normal(rng), t2 = normal(rng);
    c.gain *= 1.0 + error.gain_sigma * g;
    c.centre_m += error.centre_sigma_m * Eigen::Vector3d(dx, dy, dz);
    if (error.tilt_sigma_rad > 0.0) {
      c.axis = TiltAxis(c.axis, error.tilt_sigma_rad * t1, error.tilt_sigma_rad * t2);
    }
  }
  return out;
}

void CoilTangentBasis(const Eigen::Vector3d& axis, Eigen::Vector3d* e1, Eigen::Vector3d* e2) {
  const Eigen::Vector3d a =
      std::abs(axis.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  *e1 = a.cross(axis).normalized();
  *e2 = axis.cross(*e1);
}

Eigen::Vector3d TiltAxis(const Eigen::Vector3d& axis, double t1, double t2) {
  Eigen::Vector3d e1, e2;
  CoilTangentBasis(axis, &e1, &e2);
  const Eigen::Vector3d theta = t1 * e1 + t2 * e2;
  const double angle = theta.norm();
  if (angle == 0.0) return axis;
  return (Eigen::AngleAxisd(angle, theta / angle) * axis).normalized();
}

}  // namespace magloc
