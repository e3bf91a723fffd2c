#include "autodiff_pose_fit.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <ceres/ceres.h>

#include "magloc/physics/dipole.h"

namespace magloc::testing {
namespace {

constexpr double kResidualScale_T = 1e-7;

// Residuals of the three axes of one sensor for pose (p, u), in units of kResidualScale_T.
struct SensorResidual {
  SensorResidual(const Eigen::Matrix3d& axes, const Eigen::Vector3d& site,
                 const Eigen::Vector3d& meas, const Eigen::Vector3d& coil,
                 const std::array<bool, 3>& valid, double moment)
      : axes_(axes), site_(site), meas_(meas), coil_(coil), valid_(valid), moment_(moment) {}
  template <typename T>
  bool operator()(const T* p, const T* u, T* r) const {
    const Eigen::Matrix<T, 3, 1> pos(p[0], p[1], p[2]);
    const Eigen::Matrix<T, 3, 1> dir(u[0], u[1], u[2]);
    const Eigen::Matrix<T, 3, 1> b =
        physics::DipoleFieldT<T>(T(moment_) * dir, pos, site_.cast<T>());
    const Eigen::Matrix<T, 3, 1> f = axes_.cast<T>() * b + coil_.cast<T>();
    for (int a = 0; a < 3; ++a) {
      r[a] =
          valid_[static_cast<std::size_t>(a)] ? (f(a) - T(meas_(a))) / T(kResidualScale_T) : T(0);
    }
    return true;
  }
  Eigen::Matrix3d axes_;
  Eigen::Vector3d site_, meas_, coil_;
  std::array<bool, 3> valid_;
  double moment_;
};

SensorResidual MakeResidual(const Rig& rig, const sensors::SensorFrame& frame,
                            const Eigen::VectorXd* coil_T, int s, int* num_valid) {
  std::array<bool, 3> valid{};
  int nv = 0;
  for (int a = 0; a < 3; ++a) {
    valid[static_cast<std::size_t>(a)] = frame.valid[static_cast<std::size_t>(3 * s + a)];
    nv += valid[static_cast<std::size_t>(a)] ? 1 : 0;
  }
  *num_valid = nv;
  const SensorSite& site = rig.sensors[static_cast<std::size_t>(s)];
  const Eigen::Vector3d coil =
      coil_T != nullptr ? Eigen::Vector3d(coil_T->segment<3>(3 * s)) : Eigen::Vector3d::Zero();
  return SensorResidual(site.axes, site.position_m, frame.field_T.segment<3>(3 * s), coil, valid,
                        rig.magnet.Moment_Am2());
}

}  // namespace

AutodiffFitResult AutodiffFitPose(const Rig& rig, const sensors::SensorFrame& frame,
                                  const Eigen::VectorXd* coil_T, const MagnetPose& initial,
                                  bool fixed_direction, int max_iterations) {
  AutodiffFitResult out;
  double p[3] = {initial.position_m(0), initial.position_m(1), initial.position_m(2)};
  const Eigen::Vector3d u0 = initial.direction.normalized();
  double u[3] = {u0(0), u0(1), u0(2)};
  ceres::Problem problem;
  const int ns = std::min(frame.num_sensors, rig.num_sensors());
  double ss = 0.0;
  for (int s = 0; s < ns; ++s) {
    int nv = 0;
    SensorResidual r = MakeResidual(rig, frame, coil_T, s, &nv);
    if (nv == 0) continue;
    out.num_valid += nv;
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<SensorResidual, 3, 3, 3>(new SensorResidual(r)), nullptr, p,
        u);
  }
  out.pose = initial;
  if (out.num_valid < 6) return out;
  if (fixed_direction) {
    problem.SetParameterBlockConstant(u);
  } else {
    problem.SetManifold(u, new ceres::SphereManifold<3>());
  }
  ceres::Solver::Options opt;
  opt.linear_solver_type = ceres::DENSE_QR;
  opt.max_num_iterations = max_iterations;
  opt.function_tolerance = 1e-14;
  opt.gradient_tolerance = 1e-16;
  opt.parameter_tolerance = 1e-14;
  opt.num_threads = 1;
  opt.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(opt, &problem, &summary);
  out.pose.position_m = Eigen::Vector3d(p[0], p[1], p[2]);
  out.pose.direction = Eigen::Vector3d(u[0], u[1], u[2]).normalized();
  out.iterations = static_cast<int>(summary.iterations.size());
  out.converged =
      summary.termination_type == ceres::CONVERGENCE && std::isfinite(summary.final_cost);
  ss = 2.0 * summary.final_cost * kResidualScale_T * kResidualScale_T;
  out.rms_residual_T = std::sqrt(ss / out.num_valid);
  return out;
}

void AutodiffResidualAndJacobian(const Rig& rig, const sensors::SensorFrame& frame,
                                 const Eigen::VectorXd* coil_T, const MagnetPose& pose,
                                 Eigen::VectorXd* residual_T, Eigen::MatrixXd* J_r_pu) {
  const int ns = std::min(frame.num_sensors, rig.num_sensors());
  residual_T->setZero(3 * ns);
  J_r_pu->setZero(3 * ns, 6);
  const double p[3] = {pose.position_m(0), pose.position_m(1), pose.position_m(2)};
  const double u[3] = {pose.direction(0), pose.direction(1), pose.direction(2)};
  const double* params[2] = {p, u};
  for (int s = 0; s < ns; ++s) {
    int nv = 0;
    ceres::AutoDiffCostFunction<SensorResidual, 3, 3, 3> cost(
        new SensorResidual(MakeResidual(rig, frame, coil_T, s, &nv)));
    double r[3] = {0, 0, 0};
    double jp[9] = {}, ju[9] = {};  // row-major 3 x 3 each
    double* jac[2] = {jp, ju};
    if (!cost.Evaluate(params, r, jac)) {
      residual_T->setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    for (int a = 0; a < 3; ++a) {
      (*residual_T)(3 * s + a) = kResidualScale_T * r[a];
      for (int c = 0; c < 3; ++c) {
        (*J_r_pu)(3 * s + a, c) = kResidualScale_T * jp[3 * a + c];
        (*J_r_pu)(3 * s + a, 3 + c) = kResidualScale_T * ju[3 * a + c];
      }
    }
  }
}

}  // namespace magloc::testing
