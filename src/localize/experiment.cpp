#include "magloc/localize/experiment.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include <Eigen/QR>

#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sim_paths.h"

namespace magloc::localize {

PathKind PathKindByName(const std::string& name) {
  if (name == "random") return PathKind::kRandom;
  if (name == "trajectory") return PathKind::kTrajectory;
  throw std::invalid_argument("unknown path '" + name + "' (known: random, trajectory)");
}

CoilPattern CoilPatternByName(const std::string& name) {
  if (name == "off") return CoilPattern::kOff;
  if (name == "random") return CoilPattern::kRandom;
  if (name == "levitation") return CoilPattern::kLevitation;
  throw std::invalid_argument("unknown coil pattern '" + name + "' (known: off, random, levitation)");
}

ErrorStats ComputeStats(std::vector<double> v) {
  ErrorStats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(n);
  s.median = n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  const std::size_t rank = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(n)));
  s.p95 = v[std::min(n - 1, rank == 0 ? 0 : rank - 1)];
  s.max = v.back();
  return s;
}

Eigen::VectorXd LevitationCurrents(const Rig& rig, const physics::CoilArrayField& coils,
                                   const MagnetPose& pose) {
  const double moment = rig.magnet.Moment_Am2();
  const Eigen::Matrix<double, 6, Eigen::Dynamic> A = physics::WrenchMatrix(coils, pose, moment);
  Eigen::Matrix<double, 6, 1> w = Eigen::Matrix<double, 6, 1>::Zero();
  w[2] = rig.magnet.Mass_kg() * kGravity_mps2;
  // Minimum-norm solution (A has rank 5 for a cylinder: no torque about u).
  Eigen::VectorXd I = A.completeOrthogonalDecomposition().solve(w);
  for (int i = 0; i < I.size(); ++i) {
    const double lim = rig.coils[static_cast<std::size_t>(i)].current_limit_A;
    I[i] = std::clamp(I[i], -lim, lim);
  }
  return I;
}

ExperimentResult RunLocalizeExperiment(const Rig& rig, const ExperimentConfig& config,
                                       const Eigen::MatrixXd& gain_matrix,
                                       const physics::CoilArrayField* coil_array,
                                       const std::function<void(long)>& progress) {
  if (config.frames < 1) throw std::invalid_argument("experiment: frames must be >= 1");
  if (config.coils != CoilPattern::kOff && gain_matrix.size() == 0) {
    throw std::invalid_argument("experiment: coils on needs the gain matrix");
  }
  if (config.coils == CoilPattern::kLevitation && coil_array == nullptr) {
    throw std::invalid_argument("experiment: levitation currents need the coil array");
  }
  sensors::SimulatedArrayConfig array_config = config.array;
  array_config.seed = config.seed;
  sensors::SimulatedSensorArray array(rig, array_config, gain_matrix);
  LmLocalizer localizer(rig, config.localizer,
                        config.localizer.kind == LocalizerKind::kDipole ? Eigen::MatrixXd()
                                                                        : gain_matrix);
  std::mt19937_64 rng(config.seed ^ 0x9e3779b97f4a7c15ULL);
  std::vector<MagnetPose> path;
  if (config.path == PathKind::kTrajectory) {
    path = sensors::HandTrajectory(rig.workspace, config.frames, config.dt_s, config.seed);
  }
  const int nc = gain_matrix.cols();
  Eigen::VectorXd currents = Eigen::VectorXd::Zero(nc);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  sensors::SensorFrame frame;
  ExperimentResult result;
  result.frames = config.frames;
  std::vector<double> pos_err, ang_err;
  pos_err.reserve(static_cast<std::size_t>(config.frames));
  ang_err.reserve(static_cast<std::size_t>(config.frames));
  double total_time = 0, total_iter = 0;
  int failures = 0;
  for (int f = 0; f < config.frames; ++f) {
    const MagnetPose truth = config.path == PathKind::kTrajectory
                                 ? path[static_cast<std::size_t>(f)]
                                 : sensors::RandomWorkspacePose(rig.workspace, &rng);
    switch (config.coils) {
      case CoilPattern::kOff: break;
      case CoilPattern::kRandom:
        for (int i = 0; i < nc; ++i) {
          currents[i] = rig.coils[static_cast<std::size_t>(i)].current_limit_A * unit(rng);
        }
        break;
      case CoilPattern::kLevitation: currents = LevitationCurrents(rig, *coil_array, truth); break;
    }
    array.SetTruth(truth, config.coils == CoilPattern::kOff ? Eigen::VectorXd() : currents);
    array.Read(&frame, 0.0);
    if (config.path == PathKind::kRandom) localizer.Reset();
    LocalizerInput input;
    input.frame = &frame;
    input.currents_A = nc > 0 ? &currents : nullptr;
    input.given_direction = &truth.direction;
    const PoseEstimate est = localizer.Solve(input);
    result.status_counts[static_cast<std::size_t>(est.status)]++;
    total_time += est.solve_time_s;
    result.max_frame_time_s = std::max(result.max_frame_time_s, est.solve_time_s);
    total_iter += est.iterations;
    if (est.status == EstimateStatus::kNoData) {
      ++failures;
    } else {
      const double pe = (est.pose.position_m - truth.position_m).norm();
      pos_err.push_back(pe * kMmPerM);
      ang_err.push_back(AngleBetween(est.pose.direction, truth.direction));
      if (!(pe <= config.failure_threshold_m)) ++failures;
    }
    if (progress && (f % 256 == 0 || f + 1 == config.frames)) progress(f + 1);
  }
  result.position_error_mm = ComputeStats(std::move(pos_err));
  result.orientation_error_rad = ComputeStats(std::move(ang_err));
  result.failure_rate = static_cast<double>(failures) / config.frames;
  result.solves_per_second = total_time > 0 ? config.frames / total_time : 0.0;
  result.mean_iterations = total_iter / config.frames;
  return result;
}

}  // namespace magloc::localize
