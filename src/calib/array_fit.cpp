#include "magloc/calib/array_fit.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <ceres/ceres.h>
#include <fmt/format.h>

#include "magloc/calib/calibrated_sensor_array.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"

namespace magloc::calib {

DataKind DataKindByName(const std::string& name) {
  if (name == "velmex" || name == "v") return DataKind::kVelmex;
  if (name == "optotrak" || name == "o") return DataKind::kOptotrak;
  if (name == "maglev" || name == "m") return DataKind::kMaglev;
  throw std::invalid_argument("unknown --data '" + name + "' (velmex, optotrak or maglev)");
}

namespace {

// Fits of the coil term's linearization point (see FitArrayCalibration) at most.
constexpr int kCoilRelinearizations = 5;

// One frame's residual for one sensor. Parameters: w (3), dp (3), offset (3), g1 (3),
// g2 (3), g3 (3).
struct FrameResidual {
  // `coil`, `coil_grad`: the coil field and its gradient at site + dp0 (the linearization
  // point of the coil term: b_coil(site + dp) ~ coil + coil_grad (dp - dp0)).
  FrameResidual(const Eigen::Matrix3d& axes, const Eigen::Vector3d& site, const MagnetPose& truth,
                double moment, const Eigen::Vector3d& coil, const Eigen::Matrix3d& coil_grad,
                const Eigen::Vector3d& dp0, const Eigen::Vector3d& meas,
                const std::array<bool, 3>& valid, double sigma)
      : axes_(axes),
        site_(site),
        truth_(truth),
        moment_(moment),
        coil_(coil),
        coil_grad_(coil_grad),
        dp0_(dp0),
        meas_(meas),
        valid_(valid),
        sigma_(sigma) {}

  template <typename T>
  bool operator()(const T* w, const T* dp, const T* off, const T* g1, const T* g2, const T* g3,
                  T* r) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const V3 dpv(dp[0], dp[1], dp[2]);
    const V3 at = site_.cast<T>() + dpv;
    V3 b = physics::DipoleFieldT<T>((moment_ * truth_.direction).cast<T>(),
                                    truth_.position_m.cast<T>(), at);
    b += coil_.cast<T>() + coil_grad_.cast<T>() * (dpv - dp0_.cast<T>());
    const V3 x = AngleAxisMatrix<T>(V3(w[0], w[1], w[2])) * (axes_.cast<T>() * b);
    for (int a = 0; a < 3; ++a) {
      if (!valid_[static_cast<std::size_t>(a)]) {
        r[a] = T(0);
        continue;
      }
      const T pred = AxisForward<T>(x(a), off[a], g1[a], g2[a], g3[a]);
      r[a] = (pred - T(meas_(a))) / T(sigma_);
    }
    return true;
  }

  Eigen::Matrix3d axes_;
  Eigen::Vector3d site_;
  MagnetPose truth_;
  double moment_;
  Eigen::Vector3d coil_;
  Eigen::Matrix3d coil_grad_;
  Eigen::Vector3d dp0_;
  Eigen::Vector3d meas_;
  std::array<bool, 3> valid_;
  double sigma_;
};

// r = (x - mean) / sigma for a 3-vector block.
struct Prior3 {
  Prior3(const Eigen::Vector3d& mean, double sigma) : mean_(mean), sigma_(sigma) {}
  template <typename T>
  bool operator()(const T* x, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = (x[k] - T(mean_(k))) / T(sigma_);
    return true;
  }
  Eigen::Vector3d mean_;
  double sigma_;
};

void CoilAtSite(const physics::CoilArrayField& coils, const Eigen::VectorXd& currents,
                const Eigen::Vector3d& at, Eigen::Vector3d* b, Eigen::Matrix3d* grad) {
  b->setZero();
  grad->setZero();
  const int n = std::min<int>(coils.num_coils(), static_cast<int>(currents.size()));
  for (int i = 0; i < n; ++i) {
    if (currents(i) == 0.0) continue;
    Eigen::Matrix3d g;
    *b += currents(i) * coils.FieldPerAmpWithGradient(i, at, &g);
    *grad += currents(i) * g;
  }
}

// A reference pose the fit can use: a finite position within kMaxReferenceDistance_m of the
// array and a finite non-zero direction. Others (a tracker's NaN for a lost marker, garbage)
// would drive the fit anywhere or stop Ceres on non-finite residuals: they are left out.
bool UsableTruth(const sensors::RecordedSample& s) {
  return s.has_truth && s.truth.position_m.allFinite() &&
         s.truth.position_m.norm() <= kMaxReferenceDistance_m && s.truth.direction.allFinite() &&
         s.truth.direction.norm() > 1e-6;
}

}  // namespace

ArrayCalibration FitArrayCalibration(const Rig& rig,
                                     const std::vector<sensors::RecordedSample>& train,
                                     const FitOptions& options,
                                     std::vector<SensorFitReport>* reports,
                                     const std::function<void(int, int)>& progress) {
  int with_truth = 0;
  for (const auto& s : train) with_truth += UsableTruth(s) ? 1 : 0;
  if (with_truth < 20) {
    throw std::invalid_argument(fmt::format(
        "calibration needs at least 20 frames with ground truth, got {} (of {} training frames; "
        "a reference pose must be finite, within {:g} m of the array, with a non-zero "
        "direction)",
        with_truth, train.size(), kMaxReferenceDistance_m));
  }
  const int ns = rig.num_sensors();
  ArrayCalibration cal = ArrayCalibration::Identity(ns);
  if (reports != nullptr) reports->assign(static_cast<std::size_t>(ns), SensorFitReport{});
  const double moment = rig.magnet.Moment_Am2();

  for (int s = 0; s < ns; ++s) {
    const SensorSite& site = rig.sensors[static_cast<std::size_t>(s)];
    double w[3] = {0, 0, 0}, dp[3] = {0, 0, 0}, off[3] = {0, 0, 0};
    double g1[3] = {1, 1, 1}, g2[3] = {0, 0, 0}, g3[3] = {0, 0, 0};
    // The coil field at the sensor is ~100x the magnet's and curves over a millimetre of dp:
    // linearized about the nominal site its second-order term (~1e-3 of the coil field per mm)
    // biases dp and, through the moved site's G, every held-out frame. So the coil term is
    // re-linearized at the fitted dp and the fit repeated until dp moves less than 1 um.
    const bool with_coils = options.coils != nullptr;
    const int passes = with_coils && options.fit_position ? kCoilRelinearizations : 1;
    int frames = 0;
    ceres::Solver::Summary summary;
    double initial_cost = -1.0;
    for (int pass = 0; pass < passes; ++pass) {
      const Eigen::Vector3d dp0(dp[0], dp[1], dp[2]);
      const Eigen::Vector3d at = site.position_m + dp0;
      ceres::Problem problem;
      frames = 0;
      for (const sensors::RecordedSample& smp : train) {
        if (!UsableTruth(smp) || s >= smp.frame.num_sensors) continue;
        std::array<bool, 3> valid{};
        int nv = 0;
        for (int a = 0; a < 3; ++a) {
          const int axis = 3 * s + a;
          valid[static_cast<std::size_t>(a)] = smp.frame.valid[static_cast<std::size_t>(axis)];
          nv += valid[static_cast<std::size_t>(a)] ? 1 : 0;
        }
        if (nv == 0) continue;
        Eigen::Vector3d coil = Eigen::Vector3d::Zero();
        Eigen::Matrix3d coil_grad = Eigen::Matrix3d::Zero();
        if (with_coils && smp.currents_A.size() > 0) {
          CoilAtSite(*options.coils, smp.currents_A, at, &coil, &coil_grad);
        }
        problem.AddResidualBlock(
            new ceres::AutoDiffCostFunction<FrameResidual, 3, 3, 3, 3, 3, 3, 3>(new FrameResidual(
                site.axes, site.position_m, smp.truth, moment, coil, coil_grad, dp0,
                smp.frame.field_T.segment<3>(3 * s), valid, options.noise_T)),
            nullptr, w, dp, off, g1, g2, g3);
        ++frames;
      }
      if (frames == 0) break;
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<Prior3, 3, 3>(new Prior3(Eigen::Vector3d::Zero(), 0.05)),
          nullptr, g2);
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<Prior3, 3, 3>(new Prior3(Eigen::Vector3d::Zero(), 0.05)),
          nullptr, g3);
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<Prior3, 3, 3>(new Prior3(Eigen::Vector3d::Zero(), 0.2)),
          nullptr, w);
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<Prior3, 3, 3>(new Prior3(Eigen::Vector3d::Zero(), 5e-3)),
          nullptr, dp);
      if (!options.fit_rotation) problem.SetParameterBlockConstant(w);
      if (!options.fit_position) problem.SetParameterBlockConstant(dp);
      if (!options.fit_polynomial) {
        problem.SetParameterBlockConstant(g2);
        problem.SetParameterBlockConstant(g3);
      }
      ceres::Solver::Options opt;
      opt.linear_solver_type = ceres::DENSE_QR;
      opt.max_num_iterations = options.max_iterations;
      opt.function_tolerance = 1e-10;
      opt.parameter_tolerance = 1e-12;
      opt.num_threads = 1;
      opt.logging_type = ceres::SILENT;
      ceres::Solve(opt, &problem, &summary);
      if (initial_cost < 0.0) initial_cost = summary.initial_cost;
      if ((Eigen::Vector3d(dp[0], dp[1], dp[2]) - dp0).norm() < 1e-6) break;
    }
    if (frames == 0) {
      if (progress) progress(s + 1, ns);
      continue;
    }

    SensorCalibration& sc = cal.sensors[static_cast<std::size_t>(s)];
    sc.rotation = Eigen::Vector3d(w[0], w[1], w[2]);
    sc.position_offset_m = Eigen::Vector3d(dp[0], dp[1], dp[2]);
    for (int a = 0; a < 3; ++a) sc.axes[static_cast<std::size_t>(a)] = {off[a], g1[a], g2[a], g3[a]};
    if (reports != nullptr) {
      SensorFitReport& r = (*reports)[static_cast<std::size_t>(s)];
      r.frames = frames;
      r.iterations = static_cast<int>(summary.iterations.size());
      const double m = 3.0 * frames;
      r.rms_before_T = options.noise_T * std::sqrt(2.0 * initial_cost / m);
      r.rms_after_T = options.noise_T * std::sqrt(2.0 * summary.final_cost / m);
      r.converged = summary.termination_type == ceres::CONVERGENCE;
    }
    if (progress) progress(s + 1, ns);
  }
  cal.description = fmt::format("fit from {} frames with ground truth", with_truth);
  return cal;
}

void SplitHeldOut(const std::vector<sensors::RecordedSample>& all, int block, int every,
                  std::vector<sensors::RecordedSample>* train,
                  std::vector<sensors::RecordedSample>* held) {
  train->clear();
  held->clear();
  block = std::max(1, block);
  every = std::max(2, every);
  for (std::size_t k = 0; k < all.size(); ++k) {
    const bool out = (static_cast<int>(k) / block) % every == every - 1;
    (out ? held : train)->push_back(all[k]);
  }
}

std::vector<FrameError> LocalizeAndCompare(const Rig& rig_in,
                                           const std::vector<sensors::RecordedSample>& samples,
                                           const ArrayCalibration* calibration,
                                           const Eigen::MatrixXd* gain_matrix,
                                           const localize::LocalizerOptions& options,
                                           const std::function<void(int, int)>& progress) {
  Rig rig = rig_in;
  const FrameCalibration frame_calibration =
      calibration != nullptr ? FrameCalibration(*calibration) : FrameCalibration();
  if (calibration != nullptr) ApplyCalibration(*calibration, &rig);
  const bool uses_coils =
      options.kind != localize::LocalizerKind::kDipole && gain_matrix != nullptr;
  localize::LmLocalizer localizer(rig, options, uses_coils ? *gain_matrix : Eigen::MatrixXd());
  const bool given = options.kind == localize::LocalizerKind::kGivenOrientation;
  std::vector<FrameError> out;
  sensors::SensorFrame frame;
  const Eigen::VectorXd no_currents;
  const int total = static_cast<int>(samples.size());
  int done = 0;
  for (const sensors::RecordedSample& s : samples) {
    ++done;
    if (progress && done % 50 == 0) progress(done, total);
    if (!s.has_truth) continue;
    frame = s.frame;
    frame_calibration.Apply(&frame);
    localize::LocalizerInput in;
    in.frame = &frame;
    if (uses_coils && s.currents_A.size() == gain_matrix->cols()) in.currents_A = &s.currents_A;
    if (given) in.given_direction = &s.truth.direction;
    const localize::PoseEstimate e = localizer.Solve(in);
    FrameError fe;
    fe.utime_sample = s.frame.utime_sample;
    fe.truth = s.truth;
    fe.estimate = e.pose;
    fe.status = e.status;
    fe.reason = e.reason;
    // kImplausible is a converged fit outside the gates (lm_localizer.h): one that only fails
    // the residual gate (the raw frames of an uncalibrated array) is a localization with a
    // biased model, one that left the workspace is none (no magnet in the readings);
    // kNotConverged and kNoData carry no converged pose.
    fe.ok = e.status == localize::EstimateStatus::kOk ||
            e.status == localize::EstimateStatus::kColdStart ||
            (e.status == localize::EstimateStatus::kImplausible && e.reason == "residual high");
    fe.accepted = e.status == localize::EstimateStatus::kOk ||
                  e.status == localize::EstimateStatus::kColdStart;
    fe.num_valid = frame.num_valid();
    fe.position_scored =
        s.truth.position_m.allFinite() && s.truth.position_m.norm() <= kMaxReferenceDistance_m;
    fe.orientation_scored = s.truth.direction.allFinite() && s.truth.direction.norm() > 1e-6;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    fe.position_error_m =
        fe.position_scored ? (e.pose.position_m - s.truth.position_m).norm() : nan;
    fe.orientation_error_rad =
        fe.orientation_scored ? AngleBetween(e.pose.direction, s.truth.direction) : nan;
    out.push_back(fe);
  }
  if (progress) progress(total, total);
  return out;
}

ErrorSummary Summarize(const std::vector<FrameError>& errors) {
  ErrorSummary s;
  std::vector<double> pos;
  double sum_p = 0.0, sum_o = 0.0;
  for (const FrameError& e : errors) {
    ++s.frames;
    if (!e.ok) {
      ++s.failed;
      continue;
    }
    if (!e.accepted) ++s.rejected;
    if (e.position_scored) {
      ++s.position_scored;
      pos.push_back(e.position_error_m);
      sum_p += e.position_error_m;
    }
    if (e.orientation_scored) {
      ++s.orientation_scored;
      sum_o += e.orientation_error_rad;
    }
  }
  if (s.orientation_scored > 0) s.mean_orientation_error_rad = sum_o / s.orientation_scored;
  if (!pos.empty()) {
    const double n = static_cast<double>(pos.size());
    s.mean_position_error_m = sum_p / n;
    std::sort(pos.begin(), pos.end());
    s.median_position_error_m = pos[pos.size() / 2];
    s.p95_position_error_m = pos[std::min(pos.size() - 1, static_cast<std::size_t>(0.95 * n))];
    s.max_position_error_m = pos.back();
  }
  return s;
}

void WriteErrorCsv(const std::vector<FrameError>& errors, const std::string& path) {
  std::ostringstream out;
  out << "t_s,ok,num_valid,truth_x_mm,truth_y_mm,truth_z_mm,est_x_mm,est_y_mm,est_z_mm,"
         "position_error_mm,orientation_error_rad,accepted\n";
  const std::int64_t t0 = errors.empty() ? 0 : errors.front().utime_sample;
  for (const FrameError& e : errors) {
    out << fmt::format("{:.6f},{},{},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.5f},{:.6f},{}\n",
                       1e-6 * (static_cast<double>(e.utime_sample) - static_cast<double>(t0)),
                       e.ok ? 1 : 0, e.num_valid, kMmPerM * e.truth.position_m(0),
                       kMmPerM * e.truth.position_m(1), kMmPerM * e.truth.position_m(2),
                       kMmPerM * e.estimate.position_m(0), kMmPerM * e.estimate.position_m(1),
                       kMmPerM * e.estimate.position_m(2), kMmPerM * e.position_error_m,
                       e.orientation_error_rad, e.accepted ? 1 : 0);
  }
  io::WriteFileAtomic(path, out.str());
}

}  // namespace magloc::calib
