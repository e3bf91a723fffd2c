#include "magloc/calib/pose_fit.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include <ceres/ceres.h>

#include "magloc/physics/dipole.h"

namespace magloc::calib {
namespace {

constexpr double kResidualScale_T = 1e-7;

// Residuals of the three axes of one sensor for pose (p, u).
struct SensorResidual {
  SensorResidual(const Eigen::Matrix3d& axes, const Eigen::Vector3d& site, const Eigen::Vector3d& meas,
                 const Eigen::Vector3d& coil, const std::array<bool, 3>& valid, double moment)
      : axes_(axes), site_(site), meas_(meas), coil_(coil), valid_(valid), moment_(moment) {}
  template <typename T>
  bool operator()(const T* p, const T* u, T* r) const {
    const Eigen::Matrix<T, 3, 1> pos(p[0], p[1], p[2]);
    const Eigen::Matrix<T, 3, 1> dir(u[0], u[1], u[2]);
    const Eigen::Matrix<T, 3, 1> b =
        physics::DipoleFieldT<T>(T(moment_) * dir, pos, site_.cast<T>());
    const Eigen::Matrix<T, 3, 1> f = axes_.cast<T>() * b + coil_.cast<T>();
    for (int a = 0; a < 3; ++a) {
      r[a] = valid_[static_cast<std::size_t>(a)] ? (f(a) - T(meas_(a))) / T(kResidualScale_T) : T(0);
    }
    return true;
  }
  Eigen::Matrix3d axes_;
  Eigen::Vector3d site_, meas_, coil_;
  std::array<bool, 3> valid_;
  double moment_;
};

double RmsResidual(const Rig& rig, const sensors::SensorFrame& frame, const Eigen::VectorXd* coil_T,
                   const MagnetPose& pose, int* num_valid) {
  const double moment = rig.magnet.Moment_Am2();
  double ss = 0.0;
  int n = 0;
  const int ns = std::min(frame.num_sensors, rig.num_sensors());
  for (int s = 0; s < ns; ++s) {
    const SensorSite& site = rig.sensors[static_cast<std::size_t>(s)];
    const Eigen::Vector3d f =
        site.axes * physics::DipoleField(moment * pose.direction, pose.position_m, site.position_m);
    for (int a = 0; a < 3; ++a) {
      const int i = 3 * s + a;
      if (!frame.valid[static_cast<std::size_t>(i)]) continue;
      const double c = coil_T != nullptr ? (*coil_T)(i) : 0.0;
      const double d = f(a) + c - frame.field_T(i);
      ss += d * d;
      ++n;
    }
  }
  if (num_valid != nullptr) *num_valid = n;
  return n > 0 ? std::sqrt(ss / n) : 0.0;
}

}  // namespace

PoseFitResult FitPose(const Rig& rig, const sensors::SensorFrame& frame, const Eigen::VectorXd* coil_T,
                      const MagnetPose& initial, bool fixed_direction, int max_iterations) {
  PoseFitResult out;
  double p[3] = {initial.position_m(0), initial.position_m(1), initial.position_m(2)};
  const Eigen::Vector3d u0 = initial.direction.normalized();
  double u[3] = {u0(0), u0(1), u0(2)};
  ceres::Problem::Options popt;
  ceres::Problem problem(popt);
  const double moment = rig.magnet.Moment_Am2();
  const int ns = std::min(frame.num_sensors, rig.num_sensors());
  int valid_total = 0;
  for (int s = 0; s < ns; ++s) {
    std::array<bool, 3> valid{};
    int nv = 0;
    for (int a = 0; a < 3; ++a) {
      valid[static_cast<std::size_t>(a)] = frame.valid[static_cast<std::size_t>(3 * s + a)];
      nv += valid[static_cast<std::size_t>(a)] ? 1 : 0;
    }
    if (nv == 0) continue;
    valid_total += nv;
    const SensorSite& site = rig.sensors[static_cast<std::size_t>(s)];
    const Eigen::Vector3d coil =
        coil_T != nullptr ? Eigen::Vector3d(coil_T->segment<3>(3 * s)) : Eigen::Vector3d::Zero();
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<SensorResidual, 3, 3, 3>(new SensorResidual(
            site.axes, site.position_m, frame.field_T.segment<3>(3 * s), coil, valid, moment)),
        nullptr, p, u);
  }
  out.num_valid = valid_total;
  if (valid_total < 6) {
    out.pose = initial;
    return out;
  }
  if (fixed_direction) {
    problem.SetParameterBlockConstant(u);
  } else {
    problem.SetManifold(u, new ceres::SphereManifold<3>());
  }
  ceres::Solver::Options opt;
  opt.linear_solver_type = ceres::DENSE_QR;
  opt.max_num_iterations = max_iterations;
  opt.function_tolerance = 1e-12;
  opt.gradient_tolerance = 1e-14;
  opt.parameter_tolerance = 1e-12;
  opt.num_threads = 1;
  opt.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(opt, &problem, &summary);
  out.pose.position_m = Eigen::Vector3d(p[0], p[1], p[2]);
  out.pose.direction = Eigen::Vector3d(u[0], u[1], u[2]).normalized();
  out.iterations = static_cast<int>(summary.iterations.size());
  out.converged = summary.termination_type == ceres::CONVERGENCE ||
                  summary.termination_type == ceres::NO_CONVERGENCE;
  // A fit that runs away (no magnet in the readings: zeros, a constant background) ends far
  // from the array; beyond 1 m the magnet's field is below any sensor's noise, so such a
  // "solution" is not a localization.
  constexpr double kMaxDistance_m = 1.0;
  out.converged = out.converged && std::isfinite(summary.final_cost) &&
                  out.pose.position_m.allFinite() && out.pose.position_m.z() > 0.0 &&
                  out.pose.position_m.norm() < kMaxDistance_m;
  out.rms_residual_T = RmsResidual(rig, frame, coil_T, out.pose, nullptr);
  return out;
}

PoseFitResult ChainedPoseFit::ColdStart(const sensors::SensorFrame& frame,
                                        const Eigen::VectorXd* coil_T,
                                        const Eigen::Vector3d* given_direction) {
  ++cold_starts_;
  const Workspace& ws = rig_.workspace;
  std::vector<Eigen::Vector3d> dirs;
  if (given_direction != nullptr) {
    dirs.push_back(given_direction->normalized());
  } else {
    dirs = {Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(),
            -Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitY()};
  }
  std::vector<std::pair<double, MagnetPose>> seeds;
  const double r = 0.6 * ws.xy_radius_m;
  for (double x : {-r, 0.0, r}) {
    for (double y : {-r, 0.0, r}) {
      for (double z : {ws.z_min_m + 0.25 * (ws.z_max_m - ws.z_min_m),
                       ws.z_min_m + 0.75 * (ws.z_max_m - ws.z_min_m)}) {
        for (const Eigen::Vector3d& d : dirs) {
          MagnetPose pose;
          pose.position_m = Eigen::Vector3d(x, y, z);
          pose.direction = d;
          seeds.emplace_back(RmsResidual(rig_, frame, coil_T, pose, nullptr), pose);
        }
      }
    }
  }
  std::sort(seeds.begin(), seeds.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  PoseFitResult best;
  best.rms_residual_T = 1e300;
  for (std::size_t k = 0; k < std::min<std::size_t>(4, seeds.size()); ++k) {
    PoseFitResult res = FitPose(rig_, frame, coil_T, seeds[k].second, given_direction != nullptr);
    if (res.converged && res.rms_residual_T < best.rms_residual_T) best = res;
  }
  return best;
}

PoseFitResult ChainedPoseFit::Solve(const sensors::SensorFrame& frame, const Eigen::VectorXd* coil_T,
                                    const Eigen::Vector3d* given_direction) {
  PoseFitResult res;
  bool need_cold = !have_previous_;
  if (have_previous_) {
    MagnetPose init = previous_;
    if (given_direction != nullptr) init.direction = given_direction->normalized();
    res = FitPose(rig_, frame, coil_T, init, given_direction != nullptr);
    const double limit = std::max(3.0 * previous_rms_T_, 3e-6);
    need_cold = !res.converged || res.rms_residual_T > limit ||
                !rig_.workspace.Contains(res.pose.position_m);
  }
  if (need_cold) {
    PoseFitResult cold = ColdStart(frame, coil_T, given_direction);
    if (cold.converged && (!res.converged || cold.rms_residual_T < res.rms_residual_T)) res = cold;
  }
  if (res.converged) {
    have_previous_ = true;
    previous_ = res.pose;
    previous_rms_T_ = res.rms_residual_T;
  }
  return res;
}

}  // namespace magloc::calib
