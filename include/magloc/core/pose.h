// A magnet pose: position p (m, board frame) and unit direction u (north pole).
// A cylinder is symmetric about u, so it has 5 DOF.
#pragma once

#include <Eigen/Core>

namespace magloc {

struct MagnetPose {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  /// Unit vector along the magnetization (north pole). Invariant: |direction| == 1.
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
};

/// Angle in radians between two directions (unit or not); 0 for parallel vectors.
double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

}  // namespace magloc
