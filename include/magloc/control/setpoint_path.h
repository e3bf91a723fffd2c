// Setpoint paths for the levitated magnet: `hold` (a fixed pose), `circle` (a horizontal
// circle whose height varies, like the thesis's pre-programmed path) and `steps` (5 mm steps in
// x, y, z and 0.2 rad tilt steps, each held 2 s, back to the centre in between). Analytic
// position, velocity and acceleration, so the controller can feed the acceleration forward.
#pragma once

#include <string>

#include <Eigen/Core>

namespace magloc::control {

struct Setpoint {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  ///< Unit.
};

enum class PathKind { kHold, kCircle, kSteps };
/// "hold" / "circle" / "steps"; @throws std::invalid_argument for anything else.
PathKind ParsePathKind(const std::string& name);
const char* ToString(PathKind kind);

struct PathConfig {
  PathKind kind = PathKind::kCircle;
  Eigen::Vector3d centre_m{0.0, 0.0, 0.082};  ///< Board frame; 40 mm above the coil tops.
  double radius_m = 0.015;                    ///< Circle radius.
  double height_amplitude_m = 0.005;          ///< z = zc + h sin(2 w t): two bumps per lap.
  double period_s = 10.0;                     ///< One lap.
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  double step_m = 0.005;          ///< `steps`: position step.
  double step_tilt_rad = 0.2;     ///< `steps`: tilt step.
  double step_hold_s = 2.0;       ///< `steps`: each level held this long.
};

class SetpointPath {
 public:
  explicit SetpointPath(const PathConfig& config);
  /// The setpoint at time t (s) since the path started.
  Setpoint At(double t_s) const;
  const PathConfig& config() const { return config_; }

 private:
  PathConfig config_;
};

}  // namespace magloc::control
