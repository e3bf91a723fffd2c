#include "magloc/control/setpoint_path.h"

#include <cmath>
#include <stdexcept>

#include "magloc/core/units.h"

namespace magloc::control {

PathKind ParsePathKind(const std::string& name) {
  if (name == "hold") return PathKind::kHold;
  if (name == "circle") return PathKind::kCircle;
  throw std::invalid_argument("unknown path '" + name + "' (expected hold or circle)");
}

const char* ToString(PathKind kind) { return kind == PathKind::kHold ? "hold" : "circle"; }

SetpointPath::SetpointPath(const PathConfig& config) : config_(config) {
  if (!(config_.period_s > 0.0)) throw std::invalid_argument("path period must be positive");
  config_.direction.normalize();
}

Setpoint SetpointPath::At(double t_s) const {
  Setpoint s;
  s.direction = config_.direction;
  const Eigen::Vector3d& c = config_.centre_m;
  if (config_.kind == PathKind::kHold) {
    s.position_m = c;
    return s;
  }
  // p = c + (R cos wt, R sin wt, h sin 2wt).
  const double w = 2.0 * kPi / config_.period_s;
  const double R = config_.radius_m, h = config_.height_amplitude_m;
  const double ct = std::cos(w * t_s), st = std::sin(w * t_s);
  const double c2 = std::cos(2.0 * w * t_s), s2 = std::sin(2.0 * w * t_s);
  s.position_m = c + Eigen::Vector3d(R * ct, R * st, h * s2);
  s.velocity_mps = Eigen::Vector3d(-R * w * st, R * w * ct, 2.0 * h * w * c2);
  s.acceleration_mps2 = Eigen::Vector3d(-R * w * w * ct, -R * w * w * st, -4.0 * h * w * w * s2);
  return s;
}

}  // namespace magloc::control
