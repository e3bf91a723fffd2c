#include "magloc/calib/sim_session.h"

#include <cmath>
#include <random>
#include <stdexcept>

#include "magloc/core/units.h"
#include "magloc/physics/dipole.h"

namespace magloc::calib {

SessionPath SessionPathByName(const std::string& name) {
  if (name == "optotrak" || name == "hand") return SessionPath::kOptotrak;
  if (name == "velmex" || name == "grid") return SessionPath::kVelmex;
  if (name == "circle" || name == "maglev") return SessionPath::kCircle;
  throw std::invalid_argument("unknown path '" + name + "' (optotrak|hand, velmex|grid, circle)");
}

const char* ToString(SessionPath path) {
  switch (path) {
    case SessionPath::kOptotrak: return "optotrak";
    case SessionPath::kVelmex: return "velmex";
    case SessionPath::kCircle: return "circle";
  }
  return "?";
}

MagnetPose PathPose(SessionPath path, const Workspace& ws, double t, double duration_s,
                    std::uint64_t seed) {
  MagnetPose pose;
  const double z_mid = 0.5 * (ws.z_min_m + ws.z_max_m);
  const double z_half = 0.5 * (ws.z_max_m - ws.z_min_m);
  const double r_xy = std::min(0.045, 0.6 * ws.xy_radius_m);
  switch (path) {
    case SessionPath::kOptotrak: {
      std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ULL + 7);
      std::uniform_real_distribution<double> phase(0.0, 2.0 * kPi);
      std::uniform_real_distribution<double> freq(0.05, 0.3);
      double ph[8], f[8];
      for (int k = 0; k < 8; ++k) {
        ph[k] = phase(rng);
        f[k] = freq(rng);
      }
      const double w = 2.0 * kPi;
      const double x = r_xy * (0.65 * std::sin(w * f[0] * t + ph[0]) + 0.35 * std::sin(w * f[1] * t + ph[1]));
      const double y = r_xy * (0.65 * std::sin(w * f[2] * t + ph[2]) + 0.35 * std::sin(w * f[3] * t + ph[3]));
      const double z = z_mid + 0.85 * z_half * (0.6 * std::sin(w * f[4] * t + ph[4]) +
                                                0.4 * std::sin(w * f[5] * t + ph[5]));
      const double tilt = 0.6 * (0.5 + 0.5 * std::sin(w * f[6] * t + ph[6]));
      const double azimuth = ph[7] + w * 0.5 * f[7] * t;
      pose.position_m = Eigen::Vector3d(x, y, z);
      pose.direction = Eigen::Vector3d(std::sin(tilt) * std::cos(azimuth),
                                       std::sin(tilt) * std::sin(azimuth), std::cos(tilt));
      break;
    }
    case SessionPath::kVelmex: {
      constexpr int kNx = 7, kNz = 3;
      constexpr int kPoints = kNx * kNx * kNz;
      const double pitch = 2.0 * r_xy / (kNx - 1);
      int k = static_cast<int>(std::floor(t / std::max(duration_s, 1e-9) * kPoints));
      k = std::clamp(k, 0, kPoints - 1);
      const int iz = k / (kNx * kNx);
      const int iy = (k / kNx) % kNx;
      int ix = k % kNx;
      if (iy % 2 == 1) ix = kNx - 1 - ix;  // serpentine raster, as a stage would move
      pose.position_m = Eigen::Vector3d(-r_xy + pitch * ix, -r_xy + pitch * iy,
                                        z_mid + 0.7 * z_half * (iz - 1));
      pose.direction = Eigen::Vector3d::UnitZ();
      break;
    }
    case SessionPath::kCircle: {
      const double a = 2.0 * kPi * 0.25 * t;
      pose.position_m = Eigen::Vector3d(0.03 * std::cos(a), 0.03 * std::sin(a), z_mid);
      pose.direction = Eigen::Vector3d::UnitZ();
      break;
    }
  }
  return pose;
}

void SimulateFrame(const Rig& rig, const ArrayCalibration& errors, const MagnetPose* magnet,
                   const Eigen::VectorXd& currents_A, const CoilFieldFn& coil_field,
                   double noise_T, double lsb_T, int max_count, std::mt19937_64* rng,
                   sensors::SensorFrame* frame) {
  const int ns = rig.num_sensors();
  frame->Reset(ns, frame->utime_sample);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double moment = rig.magnet.Moment_Am2();
  const bool coils_on = coil_field && currents_A.size() > 0;
  for (int s = 0; s < ns; ++s) {
    const SensorSite& site = rig.sensors[static_cast<std::size_t>(s)];
    const SensorCalibration& err = s < errors.num_sensors()
                                       ? errors.sensors[static_cast<std::size_t>(s)]
                                       : SensorCalibration{};
    const Eigen::Vector3d at = site.position_m + err.position_offset_m;
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    if (magnet != nullptr) {
      b += physics::DipoleField(moment * magnet->direction, magnet->position_m, at);
    }
    if (coils_on) b += coil_field(currents_A, at);
    const Eigen::Vector3d r = SensorForward(err, site.axes, b);
    for (int a = 0; a < 3; ++a) {
      const int i = 3 * s + a;
      double v = r(a) + noise_T * n01(*rng);
      bool ok = true;
      if (lsb_T > 0.0) {
        const double counts = std::round(v / lsb_T);
        ok = counts >= -(max_count + 1) && counts <= max_count;
        v = counts * lsb_T;
      }
      frame->valid[static_cast<std::size_t>(i)] = ok;
      frame->field_T(i) = ok ? v : 0.0;
    }
  }
}

std::vector<sensors::RecordedSample> SimulateSession(
    const Rig& rig, const SessionOptions& o, const ArrayCalibration& errors,
    const CoilFieldFn& coil_field, const std::function<Eigen::VectorXd(double)>& currents_at) {
  if (!(o.rate_hz > 0.0) || !(o.duration_s > 0.0)) {
    throw std::invalid_argument("session: duration and rate must be positive");
  }
  const int n = static_cast<int>(std::floor(o.duration_s * o.rate_hz + 0.5));
  std::vector<sensors::RecordedSample> out(static_cast<std::size_t>(n));
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  for (int k = 0; k < n; ++k) {
    const double t = k / o.rate_hz;
    sensors::RecordedSample& s = out[static_cast<std::size_t>(k)];
    const MagnetPose truth = PathPose(o.path, rig.workspace, t, o.duration_s, o.seed);
    if (currents_at) s.currents_A = currents_at(t);
    s.frame.utime_sample = static_cast<std::int64_t>(std::llround(t * 1e6));
    SimulateFrame(rig, errors, &truth, s.currents_A, coil_field, o.noise_T, o.lsb_T, o.max_count,
                  &rng, &s.frame);
    s.frame.sequence = static_cast<std::uint32_t>(k);
    s.utime = s.frame.utime_sample;
    s.has_truth = true;
    s.truth = truth;
    for (int a = 0; a < 3; ++a) s.truth.position_m(a) += o.tracker_noise_m * n01(rng);
  }
  return out;
}

}  // namespace magloc::calib
