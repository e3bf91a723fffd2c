// The numerical core of the LM localizers: the dipole residual with its analytic Jacobian, a
// Levenberg-Marquardt fit on ceres::TinySolver, and the cold-start grid scan. Header-only
// templates so that a test translation unit can compile them with EIGEN_RUNTIME_NO_MALLOC and
// prove that a solve allocates nothing (tests/localize/no_malloc_test.cpp).
//
// The problem (eq. 3-4/3-5, 3-6). For sensor s with position x_s and axes A_s, and axis a:
//
//   r_{3s+a} = w_{3s+a} ( [A_s (B_dip(x_s; p, M_T u) + b_bg)]_a - t_{3s+a} )
//
// t is the target: the reading minus the known coil field G I (maglev localizer) or the reading
// itself (dipole localizer). w is the per-axis weight, 1/sigma (noise weighting) or a constant
// (unweighted, the thesis), and 0 for a saturated or missing axis, which leaves it out.
//
// Parameters (scaled for conditioning; SI everywhere else):
//   x[0..2]  position p in millimetres (p_m = 1e-3 x);
//   x[3..4]  direction, only when fitted: u = normalize(u0 + x3 e1 + x4 e2), with (e1, e2) an
//            orthonormal basis of the tangent plane at the reference direction u0. The fit is
//            re-centred (u0 <- u, x3 = x4 = 0) at the start of every solve and again whenever a
//            solve has turned u by more than ~17 deg, so there is no gimbal lock anywhere on the
//            sphere and the chart stays well conditioned;
//   x[..+3]  uniform background field b_bg in gauss, only when fitted (b_T = 1e-4 x).
// NUM_PARAMETERS is 3 (given orientation), 5 (full), 6 or 8 (the same plus background).
//
// J_r_x is analytic: dB/dp and dB/du (DipoleAndJacobians below), chained through
// du/dx = (I - u u^T) / |u0 + x3 e1 + x4 e2| [e1 e2].
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <ceres/tiny_solver.h>

#include "magloc/core/pose.h"
#include "magloc/physics/dipole.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::localize {

constexpr double kPositionScale_m = 1e-3;   ///< One position parameter unit (1 mm).
constexpr double kBackgroundScale_T = 1e-4;  ///< One background parameter unit (1 G).

/// Sensor geometry of the fit, fixed per rig.
struct FitGeometry {
  int num_sensors = 0;
  double moment_Am2 = 0.0;
  bool identity_axes = true;
  std::array<Eigen::Vector3d, sensors::kMaxSensors> position_m{};
  std::array<Eigen::Matrix3d, sensors::kMaxSensors> axes{};
};

/// The per-frame data of one fit.
struct FitData {
  /// Target readings t (T): magnet field (+ background) expected at each axis.
  Eigen::Matrix<double, sensors::kMaxAxes, 1> target_T =
      Eigen::Matrix<double, sensors::kMaxAxes, 1>::Zero();
  /// Fit weights w (1/T); 0 leaves the axis out.
  Eigen::Matrix<double, sensors::kMaxAxes, 1> weight =
      Eigen::Matrix<double, sensors::kMaxAxes, 1>::Zero();
  /// 1/sigma (1/T) of the noise model, for the residual gate; 0 for left-out axes.
  Eigen::Matrix<double, sensors::kMaxAxes, 1> inv_sigma =
      Eigen::Matrix<double, sensors::kMaxAxes, 1>::Zero();
  int num_valid = 0;
  /// True when weight == inv_sigma (residuals already in sigmas: covariance needs no scale).
  bool noise_weighted = true;
};

/// Orthonormal basis (e1, e2) of the plane perpendicular to unit `u`.
inline void TangentBasis(const Eigen::Vector3d& u, Eigen::Vector3d* e1, Eigen::Vector3d* e2) {
  const Eigen::Vector3d helper =
      std::abs(u.x()) < 0.6 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  *e1 = u.cross(helper).normalized();
  *e2 = u.cross(*e1);
}

/// The dipole field (eq. 3-5) of moment magnitude `moment_Am2` along unit `u` at `p`, seen at
/// `x`, with J_B_p = dB/dp and J_B_u = dB/du (u as a free 3-vector) when `jacobians` is true.
/// The same maths as physics::DipoleFieldWithJacobians (checked against it in
/// tests/localize/localize_test.cpp), inlined here because it is the inner loop of every fit.
inline Eigen::Vector3d DipoleAndJacobians(double moment_Am2, const Eigen::Vector3d& p,
                                          const Eigen::Vector3d& u, const Eigen::Vector3d& x,
                                          bool jacobians, Eigen::Matrix3d* J_B_p,
                                          Eigen::Matrix3d* J_B_u) {
  const Eigen::Vector3d P = x - p;
  const double r2 = P.squaredNorm();
  const double inv_r2 = 1.0 / r2;
  const double inv_r3 = inv_r2 / std::sqrt(r2);
  const double inv_r5 = inv_r3 * inv_r2;
  const double k = kMu0Over4Pi * moment_Am2;
  const double uP = u.dot(P);
  if (jacobians) {
    const Eigen::Matrix3d PPt = P * P.transpose();
    // dB/dP = k (3/R^5 [(u.P) I + P u^T + u P^T] - 15 (u.P) P P^T / R^7); dB/dp = -dB/dP.
    Eigen::Matrix3d grad = (3.0 * k * inv_r5) * (P * u.transpose() + u * P.transpose()) -
                           (15.0 * k * uP * inv_r5 * inv_r2) * PPt;
    grad.diagonal().array() += 3.0 * k * inv_r5 * uP;
    *J_B_p = -grad;
    *J_B_u = (3.0 * k * inv_r5) * PPt;
    J_B_u->diagonal().array() -= k * inv_r3;
  }
  return k * (3.0 * uP * inv_r5 * P - inv_r3 * u);
}

template <int NR, int NP>
struct DipoleResidual {
  using Scalar = double;
  enum { NUM_RESIDUALS = NR, NUM_PARAMETERS = NP };
  static constexpr bool kFitDirection = (NP == 5 || NP == 8);
  static constexpr bool kFitBackground = (NP == 6 || NP == 8);
  static constexpr int kBackgroundOffset = kFitDirection ? 5 : 3;
  static_assert(NP == 3 || NP == 5 || NP == 6 || NP == 8, "3, 5, 6 or 8 parameters");

  const FitGeometry* geometry = nullptr;
  const FitData* data = nullptr;
  /// Reference direction (fitted: chart centre; given orientation: the direction itself).
  Eigen::Vector3d u0 = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX();
  Eigen::Vector3d e2 = Eigen::Vector3d::UnitY();
  int num_residuals = 0;

  int NumResiduals() const { return num_residuals; }

  Eigen::Vector3d Direction(const double* x) const {
    if constexpr (kFitDirection) {
      return (u0 + x[3] * e1 + x[4] * e2).normalized();
    } else {
      (void)x;
      return u0;
    }
  }

  bool operator()(const double* x, double* residuals, double* jacobian) const {
    const Eigen::Vector3d p = kPositionScale_m * Eigen::Vector3d(x[0], x[1], x[2]);
    Eigen::Vector3d u = u0;
    Eigen::Matrix<double, 3, 2> du_dx = Eigen::Matrix<double, 3, 2>::Zero();
    if constexpr (kFitDirection) {
      const Eigen::Vector3d v = u0 + x[3] * e1 + x[4] * e2;
      const double nv = v.norm();
      u = v / nv;
      if (jacobian != nullptr) {
        const Eigen::Matrix3d proj = (Eigen::Matrix3d::Identity() - u * u.transpose()) / nv;
        du_dx.col(0) = proj * e1;
        du_dx.col(1) = proj * e2;
      }
    }
    Eigen::Vector3d bg = Eigen::Vector3d::Zero();
    if constexpr (kFitBackground) {
      bg = kBackgroundScale_T * Eigen::Vector3d(x[kBackgroundOffset], x[kBackgroundOffset + 1],
                                                x[kBackgroundOffset + 2]);
    }
    const FitGeometry& g = *geometry;
    const int nr = num_residuals;
    Eigen::Matrix3d J_B_p, J_B_u;
    for (int s = 0; s < g.num_sensors; ++s) {
      const std::size_t ss = static_cast<std::size_t>(s);
      const Eigen::Vector3d b = DipoleAndJacobians(g.moment_Am2, p, u, g.position_m[ss],
                                                   jacobian != nullptr, &J_B_p, &J_B_u) +
                                bg;
      const Eigen::Vector3d pred = g.identity_axes ? b : Eigen::Vector3d(g.axes[ss] * b);
      for (int a = 0; a < 3; ++a) {
        const int i = 3 * s + a;
        residuals[i] = data->weight[i] * (pred[a] - data->target_T[i]);
      }
      if (jacobian == nullptr) continue;
      Eigen::Matrix<double, 3, NP> Js;
      if (g.identity_axes) {
        Js.template leftCols<3>() = kPositionScale_m * J_B_p;
        if constexpr (kFitDirection) Js.template middleCols<2>(3) = J_B_u * du_dx;
        if constexpr (kFitBackground) {
          Js.template middleCols<3>(kBackgroundOffset) =
              kBackgroundScale_T * Eigen::Matrix3d::Identity();
        }
      } else {
        const Eigen::Matrix3d& A = g.axes[ss];
        Js.template leftCols<3>() = kPositionScale_m * (A * J_B_p);
        if constexpr (kFitDirection) Js.template middleCols<2>(3) = A * (J_B_u * du_dx);
        if constexpr (kFitBackground) {
          Js.template middleCols<3>(kBackgroundOffset) = kBackgroundScale_T * A;
        }
      }
      for (int a = 0; a < 3; ++a) {
        const int i = 3 * s + a;
        const double w = data->weight[i];
        for (int c = 0; c < NP; ++c) jacobian[i + c * nr] = w * Js(a, c);
      }
    }
    return true;
  }
};

/// The result of one LM fit, SI.
struct FitResult {
  MagnetPose pose;
  Eigen::Vector3d background_T = Eigen::Vector3d::Zero();
  double cost = 0.0;  ///< 0.5 |r|^2 of the fit residual (weighted units).
  double chi2 = 0.0;  ///< sum over valid axes of (residual / sigma)^2 under the noise model.
  int iterations = 0;
  bool converged = false;
  /// Covariance of (p [m], two tangent angles of u at the solution [rad]); for a given
  /// orientation only the 3x3 position block is filled.
  Eigen::Matrix<double, 5, 5> covariance = Eigen::Matrix<double, 5, 5>::Zero();
};

struct FitOptions {
  int max_iterations = 50;
  /// TinySolver tolerances. The cost is in sigma^2 (weighted, ~n/2 at the optimum) or G^2
  /// (unweighted); function_tolerance is TinySolver's absolute cost-change test.
  double gradient_tolerance = 1e-14;
  double parameter_tolerance = 1e-9;
  double function_tolerance = 1e-8;
  /// Solve again from the new direction when a solve turned it by more than this (rad).
  double recentre_angle_rad = 0.3;
  int max_recentres = 3;
};

/// Type-erased fit so one localizer can pick sizes at run time.
class FitCoreBase {
 public:
  virtual ~FitCoreBase() = default;
  /// Fits from `start` (position, and direction: the start when fitted, the given direction
  /// otherwise) and `background_start_T`. Allocates nothing.
  virtual void Fit(const FitData& data, const MagnetPose& start,
                   const Eigen::Vector3d& background_start_T, bool want_covariance,
                   FitResult* result) = 0;
};

template <int NR, int NP>
class FitCore final : public FitCoreBase {
 public:
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
  using Residual = DipoleResidual<NR, NP>;
  using Solver = ceres::TinySolver<Residual>;

  FitCore(const FitGeometry* geometry, const FitOptions& options) : options_(options) {
    fn_.geometry = geometry;
    fn_.num_residuals = 3 * geometry->num_sensors;
    residuals_.resize(fn_.num_residuals);
    jacobian_.resize(fn_.num_residuals, NP);
    solver_.options.max_num_iterations = options.max_iterations;
    solver_.options.gradient_tolerance = options.gradient_tolerance;
    solver_.options.parameter_tolerance = options.parameter_tolerance;
    solver_.options.function_tolerance = options.function_tolerance;
    solver_.options.cost_threshold = 0.0;
  }

  void Fit(const FitData& data, const MagnetPose& start, const Eigen::Vector3d& background_start_T,
           bool want_covariance, FitResult* result) override {
    fn_.data = &data;
    fn_.u0 = start.direction.normalized();
    TangentBasis(fn_.u0, &fn_.e1, &fn_.e2);
    typename Solver::Parameters x = Solver::Parameters::Zero();
    x.template head<3>() = start.position_m / kPositionScale_m;
    if constexpr (Residual::kFitBackground) {
      x.template segment<3>(Residual::kBackgroundOffset) = background_start_T / kBackgroundScale_T;
    }
    result->iterations = 0;
    result->converged = false;
    for (int pass = 0; pass <= options_.max_recentres; ++pass) {
      const auto& summary = solver_.Solve(fn_, &x);
      result->iterations += std::max(summary.iterations, 1);
      // Converged means a tolerance was met: hitting the iteration limit is not convergence,
      // and neither is a non-finite cost or solution (TinySolver does not check for those).
      result->converged = summary.status != Solver::HIT_MAX_ITERATIONS &&
                          std::isfinite(summary.final_cost) && x.allFinite();
      result->cost = summary.final_cost;
      if constexpr (Residual::kFitDirection) {
        const double turned = std::hypot(x[3], x[4]);
        fn_.u0 = fn_.Direction(x.data());
        TangentBasis(fn_.u0, &fn_.e1, &fn_.e2);
        x[3] = 0.0;
        x[4] = 0.0;
        if (turned < options_.recentre_angle_rad) break;
      } else {
        break;
      }
    }
    result->pose.position_m = kPositionScale_m * x.template head<3>();
    result->pose.direction = fn_.u0;
    if constexpr (Residual::kFitBackground) {
      result->background_T = kBackgroundScale_T * x.template segment<3>(Residual::kBackgroundOffset);
    } else {
      result->background_T.setZero();
    }
    // Residual (and Jacobian) at the solution, in the re-centred chart.
    fn_(x.data(), residuals_.data(), want_covariance ? jacobian_.data() : nullptr);
    const int nr = fn_.num_residuals;
    // chi2 under the noise model. Noise-weighted: sum (r_i / sigma_i)^2. Unweighted, the fit
    // minimises sum r_i^2, which need not keep every small axis within its own sigma, so the
    // test is on the aggregate: n sum r_i^2 / sum sigma_i^2 (same expectation, n).
    double chi2 = 0.0, cost = 0.0, r2 = 0.0, s2sum = 0.0;
    for (int i = 0; i < nr; ++i) {
      const double w = data.weight[i];
      cost += residuals_[i] * residuals_[i];
      if (w != 0.0) {
        const double r_T = residuals_[i] / w;
        const double z = r_T * data.inv_sigma[i];
        chi2 += z * z;
        r2 += r_T * r_T;
        s2sum += 1.0 / (data.inv_sigma[i] * data.inv_sigma[i]);
      }
    }
    result->cost = 0.5 * cost;
    result->chi2 = data.noise_weighted ? chi2 : data.num_valid * r2 / s2sum;
    result->covariance.setZero();
    if (!want_covariance) return;
    const Eigen::Matrix<double, NP, NP> jtj = jacobian_.transpose() * jacobian_;
    Eigen::LDLT<Eigen::Matrix<double, NP, NP>> ldlt(jtj);
    Eigen::Matrix<double, NP, NP> inv =
        ldlt.solve(Eigen::Matrix<double, NP, NP>::Identity());
    double s2 = 1.0;
    if (!data.noise_weighted) {
      const int dof = std::max(1, data.num_valid - NP);
      s2 = 2.0 * result->cost / dof;
    }
    constexpr int kPose = Residual::kFitDirection ? 5 : 3;
    Eigen::Matrix<double, 5, 1> scale;
    scale << kPositionScale_m, kPositionScale_m, kPositionScale_m, 1.0, 1.0;
    for (int r = 0; r < kPose; ++r) {
      for (int c = 0; c < kPose; ++c) result->covariance(r, c) = s2 * inv(r, c) * scale[r] * scale[c];
    }
  }

 private:
  FitOptions options_;
  Residual fn_;
  Solver solver_;
  Eigen::Matrix<double, NR, 1> residuals_;
  Eigen::Matrix<double, NR, NP> jacobian_;
};

/// One ranked cold-start candidate.
struct ColdCandidate {
  double cost = std::numeric_limits<double>::infinity();
  MagnetPose pose;
  Eigen::Vector3d background_T = Eigen::Vector3d::Zero();
};

/// Cold-start scan: at each grid point p the field is linear in the moment vector m (and the
/// background), so min over m of |W (t - A D(p) m - A b)|^2 is a small linear least-squares
/// problem (3 or 6 unknowns; with a given direction m = M_T u is fixed and only b is free).
/// Ranks all `num_points` grid points by that cost and keeps the `k` best (k <= kMaxK) in
/// `best[0..k)`, cheapest first; the direction of a candidate is m / |m|. Allocates nothing.
constexpr int kMaxColdCandidates = 8;
inline int ScanColdStart(const FitGeometry& g, const FitData& data, const Eigen::Vector3d* points_m,
                         int num_points, bool fit_background, const Eigen::Vector3d* given_direction,
                         int k, ColdCandidate* best) {
  k = std::clamp(k, 1, kMaxColdCandidates);
  int kept = 0;
  const double kd = kMu0Over4Pi;
  for (int n = 0; n < num_points; ++n) {
    const Eigen::Vector3d& p = points_m[n];
    // Normal equations of the unknowns z = (m [A m^2], b [T]): H z = h, and c = |W t|^2.
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> h = Eigen::Matrix<double, 6, 1>::Zero();
    double c = 0.0;
    for (int s = 0; s < g.num_sensors; ++s) {
      const std::size_t ss = static_cast<std::size_t>(s);
      const Eigen::Vector3d P = g.position_m[ss] - p;
      const double r2 = P.squaredNorm();
      const double inv_r3 = 1.0 / (r2 * std::sqrt(r2));
      const double inv_r5 = inv_r3 / r2;
      Eigen::Matrix3d D = (3.0 * kd * inv_r5) * (P * P.transpose());
      D.diagonal().array() -= kd * inv_r3;
      const Eigen::Vector3d w = data.weight.segment<3>(3 * s);
      const Eigen::Vector3d t = data.target_T.segment<3>(3 * s);
      if (g.identity_axes && given_direction == nullptr && !fit_background) {
        // The common case, 3 unknowns: H += D W^2 D, h += D W^2 t (D symmetric).
        const Eigen::Matrix3d WD = w.asDiagonal() * D;
        const Eigen::Vector3d wt = w.cwiseProduct(t);
        c += wt.squaredNorm();
        H.topLeftCorner<3, 3>().noalias() += WD.transpose() * WD;
        h.head<3>().noalias() += WD.transpose() * wt;
        continue;
      }
      Eigen::Matrix<double, 3, 6> M;
      if (g.identity_axes) {
        M.leftCols<3>() = D;
        M.rightCols<3>().setIdentity();
      } else {
        M.leftCols<3>() = g.axes[ss] * D;
        M.rightCols<3>() = g.axes[ss];
      }
      if (given_direction != nullptr) {
        // Fixed moment: the residual left after the known magnet field.
        const Eigen::Vector3d rr = w.cwiseProduct(t - g.moment_Am2 * (M.leftCols<3>() * *given_direction));
        const Eigen::Matrix3d WB = w.asDiagonal() * M.rightCols<3>();
        c += rr.squaredNorm();
        H.bottomRightCorner<3, 3>().noalias() += WB.transpose() * WB;
        h.tail<3>().noalias() += WB.transpose() * rr;
      } else {
        const Eigen::Matrix<double, 3, 6> WM = w.asDiagonal() * M;
        const Eigen::Vector3d wt = w.cwiseProduct(t);
        c += wt.squaredNorm();
        H.noalias() += WM.transpose() * WM;
        h.noalias() += WM.transpose() * wt;
      }
    }
    ColdCandidate cand;
    cand.pose.position_m = p;
    double cost = c;
    if (given_direction != nullptr) {
      cand.pose.direction = *given_direction;
      if (fit_background) {
        const Eigen::Vector3d b = H.bottomRightCorner<3, 3>().ldlt().solve(h.tail<3>());
        cost = c - h.tail<3>().dot(b);
        cand.background_T = b;
      }
    } else if (fit_background) {
      const Eigen::Matrix<double, 6, 1> z = H.ldlt().solve(h);
      cost = c - h.dot(z);
      const double mn = z.head<3>().norm();
      cand.pose.direction = mn > 0 ? Eigen::Vector3d(z.head<3>() / mn) : Eigen::Vector3d::UnitZ();
      cand.background_T = z.tail<3>();
    } else {
      const Eigen::Vector3d m = H.topLeftCorner<3, 3>().ldlt().solve(h.head<3>());
      cost = c - h.head<3>().dot(m);
      const double mn = m.norm();
      cand.pose.direction = mn > 0 ? Eigen::Vector3d(m / mn) : Eigen::Vector3d::UnitZ();
    }
    cand.cost = cost;
    // Insertion into the sorted list of the k best.
    if (kept < k || cost < best[kept - 1].cost) {
      int i = kept < k ? kept++ : kept - 1;
      while (i > 0 && best[i - 1].cost > cost) {
        best[i] = best[i - 1];
        --i;
      }
      best[i] = cand;
    }
  }
  return kept;
}

}  // namespace magloc::localize
