#include "magloc/sensors/sim_paths.h"

#include <algorithm>
#include <cmath>

#include "magloc/core/units.h"

namespace magloc::sensors {

MagnetPose RandomWorkspacePose(const Workspace& workspace, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  MagnetPose pose;
  const double r = workspace.xy_radius_m * std::sqrt(u01(*rng));
  const double phi = 2.0 * kPi * u01(*rng);
  const double z = workspace.z_min_m + (workspace.z_max_m - workspace.z_min_m) * u01(*rng);
  pose.position_m = Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
  const double cz = 2.0 * u01(*rng) - 1.0;
  const double az = 2.0 * kPi * u01(*rng);
  const double sz = std::sqrt(std::max(0.0, 1.0 - cz * cz));
  pose.direction = Eigen::Vector3d(sz * std::cos(az), sz * std::sin(az), cz);
  return pose;
}

namespace {

// A sum of three sinusoids with unit peak amplitude bound: sum a_k sin(2 pi f_k t + phi_k),
// sum a_k = 1.
struct Wobble {
  double f[3], a[3], phase[3];
  Wobble(std::mt19937_64* rng) {
    std::uniform_real_distribution<double> freq(0.1, 0.7), amp(0.3, 1.0), ph(0.0, 2.0 * kPi);
    double total = 0;
    for (int k = 0; k < 3; ++k) {
      f[k] = freq(*rng);
      a[k] = amp(*rng);
      phase[k] = ph(*rng);
      total += a[k];
    }
    for (double& ak : a) ak /= total;
  }
  double operator()(double t) const {
    double v = 0;
    for (int k = 0; k < 3; ++k) v += a[k] * std::sin(2.0 * kPi * f[k] * t + phase[k]);
    return v;
  }
};

}  // namespace

std::vector<MagnetPose> HandTrajectory(const Workspace& workspace, int num_points, double dt_s,
                                       std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Wobble wx(&rng), wy(&rng), wz(&rng), tx(&rng), ty(&rng);
  const bool down = std::uniform_int_distribution<int>(0, 3)(rng) == 0;
  const double xy_amp = std::min(0.045, 0.6 * workspace.xy_radius_m);
  const double z_mid = 0.5 * (workspace.z_min_m + workspace.z_max_m);
  const double z_amp = 0.45 * (workspace.z_max_m - workspace.z_min_m);
  const double tilt_amp = 0.84;  // tan(40 deg)
  std::vector<MagnetPose> path(static_cast<std::size_t>(std::max(0, num_points)));
  for (int i = 0; i < num_points; ++i) {
    const double t = i * dt_s;
    MagnetPose& pose = path[static_cast<std::size_t>(i)];
    pose.position_m = Eigen::Vector3d(xy_amp * wx(t), xy_amp * wy(t), z_mid + z_amp * wz(t));
    pose.direction = Eigen::Vector3d(tilt_amp * tx(t), tilt_amp * ty(t), down ? -1.0 : 1.0);
    pose.direction.normalize();
  }
  return path;
}

}  // namespace magloc::sensors
