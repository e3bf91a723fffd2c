#include "magloc/control/setpoint_path.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

#include "magloc/core/units.h"

namespace magloc::control {

PathKind ParsePathKind(const std::string& name) {
  if (name == "hold") return PathKind::kHold;
  if (name == "circle") return PathKind::kCircle;
  if (name == "steps") return PathKind::kSteps;
  throw std::invalid_argument("unknown path '" + name + "' (expected hold, circle or steps)");
}

const char* ToString(PathKind kind) {
  switch (kind) {
    case PathKind::kHold: return "hold";
    case PathKind::kCircle: return "circle";
    case PathKind::kSteps: return "steps";
  }
  return "?";
}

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
  if (config_.kind == PathKind::kSteps) {
    // Held `step_hold_s` each: centre, +x, centre, +y, centre, +z, centre, tilt about y,
    // centre, tilt about x, then again.
    const long k = static_cast<long>(std::floor(t_s / config_.step_hold_s)) % 10;
    s.position_m = c;
    const double d = config_.step_m, a = config_.step_tilt_rad;
    const Eigen::Vector3d& u = config_.direction;
    switch (k) {
      case 1: s.position_m.x() += d; break;
      case 3: s.position_m.y() += d; break;
      case 5: s.position_m.z() += d; break;
      case 7: s.direction = (Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()) * u).normalized(); break;
      case 9: s.direction = (Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()) * u).normalized(); break;
      default: break;
    }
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
