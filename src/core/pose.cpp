#include "magloc/core/pose.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

namespace magloc {

double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  // atan2(|a x b|, a.b) is accurate at small and large angles alike (acos is not near 0).
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace magloc
