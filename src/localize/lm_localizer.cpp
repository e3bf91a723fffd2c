#include "magloc/localize/lm_localizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace magloc::localize {

const char* ToString(EstimateStatus s) {
  switch (s) {
    case EstimateStatus::kOk: return "ok";
    case EstimateStatus::kNotConverged: return "not-converged";
    case EstimateStatus::kImplausible: return "implausible";
    case EstimateStatus::kNoData: return "no-data";
    case EstimateStatus::kColdStart: return "cold-start";
  }
  return "unknown";
}

LocalizerKind LocalizerKindByName(const std::string& name) {
  if (name == "dipole") return LocalizerKind::kDipole;
  if (name == "maglev") return LocalizerKind::kMaglev;
  if (name == "given-orientation") return LocalizerKind::kGivenOrientation;
  throw std::invalid_argument("unknown localizer '" + name +
                              "' (known: dipole, maglev, given-orientation)");
}

const char* ToString(LocalizerKind kind) {
  switch (kind) {
    case LocalizerKind::kDipole: return "dipole";
    case LocalizerKind::kMaglev: return "maglev";
    case LocalizerKind::kGivenOrientation: return "given-orientation";
  }
  return "unknown";
}

Weighting WeightingByName(const std::string& name) {
  if (name == "noise") return Weighting::kNoise;
  if (name == "none") return Weighting::kNone;
  throw std::invalid_argument("unknown weighting '" + name + "' (known: noise, none)");
}

namespace {

template <int NR>
std::unique_ptr<FitCoreBase> MakeCoreNr(const FitGeometry* g, const FitOptions& o, bool direction,
                                        bool background) {
  if (direction) {
    if (background) return std::make_unique<FitCore<NR, 8>>(g, o);
    return std::make_unique<FitCore<NR, 5>>(g, o);
  }
  if (background) return std::make_unique<FitCore<NR, 6>>(g, o);
  return std::make_unique<FitCore<NR, 3>>(g, o);
}

std::unique_ptr<FitCoreBase> MakeCore(const FitGeometry* g, const FitOptions& o, bool direction,
                                      bool background) {
  // The thesis board (16 sensors) gets fixed-size matrices; other layouts dynamic ones (sized
  // once here, never resized while solving).
  if (g->num_sensors == 16) return MakeCoreNr<48>(g, o, direction, background);
  return MakeCoreNr<Eigen::Dynamic>(g, o, direction, background);
}

std::vector<Eigen::Vector3d> MakeGrid(const Workspace& ws, double spacing) {
  std::vector<Eigen::Vector3d> grid;
  const double height = ws.z_max_m - ws.z_min_m;
  const int nz = std::max(2, static_cast<int>(std::ceil(height / spacing)) + 1);
  const int nxy = static_cast<int>(std::ceil(ws.xy_radius_m / spacing));
  for (int iz = 0; iz < nz; ++iz) {
    const double z = ws.z_min_m + height * iz / (nz - 1);
    for (int ix = -nxy; ix <= nxy; ++ix) {
      for (int iy = -nxy; iy <= nxy; ++iy) {
        const double x = ix * spacing, y = iy * spacing;
        if (std::hypot(x, y) <= ws.xy_radius_m + 0.5 * spacing) grid.emplace_back(x, y, z);
      }
    }
  }
  return grid;
}

}  // namespace

LmLocalizer::LmLocalizer(const Rig& rig, LocalizerOptions options, Eigen::MatrixXd gain_matrix)
    : options_(std::move(options)), workspace_(rig.workspace), gain_(std::move(gain_matrix)) {
  const int ns = rig.num_sensors();
  if (ns < 3 || ns > sensors::kMaxSensors) {
    throw std::invalid_argument(
        fmt::format("localizer: rig has {} sensors (need 3..{})", ns, sensors::kMaxSensors));
  }
  if (options_.kind == LocalizerKind::kMaglev && gain_.size() == 0) {
    throw std::invalid_argument("localizer maglev: needs the coil gain matrix G");
  }
  if (gain_.size() != 0 && gain_.rows() != 3 * ns) {
    throw std::invalid_argument(
        fmt::format("localizer: gain matrix has {} rows for {} sensor axes", gain_.rows(), 3 * ns));
  }
  if (options_.grid_spacing_m <= 0.0 || options_.cold_candidates < 1 ||
      options_.cold_candidates > kMaxColdCandidates) {
    throw std::invalid_argument("localizer: grid_spacing_m > 0 and 1 <= cold_candidates <= 8");
  }
  geometry_.num_sensors = ns;
  geometry_.moment_Am2 = rig.magnet.Moment_Am2();
  geometry_.identity_axes = true;
  for (int s = 0; s < ns; ++s) {
    const SensorSite& site = rig.sensors[static_cast<std::size_t>(s)];
    geometry_.position_m[static_cast<std::size_t>(s)] = site.position_m;
    geometry_.axes[static_cast<std::size_t>(s)] = site.axes;
    if (!site.axes.isIdentity(0.0)) geometry_.identity_axes = false;
  }
  core_ = MakeCore(&geometry_, options_.fit, options_.kind != LocalizerKind::kGivenOrientation,
                   options_.fit_background);
  grid_ = MakeGrid(workspace_, options_.grid_spacing_m);
  coil_field_T_ = Eigen::VectorXd::Zero(3 * ns);
}

LmLocalizer::~LmLocalizer() = default;

std::string LmLocalizer::name() const { return ToString(options_.kind); }

bool LmLocalizer::Plausible(const FitResult& fit, const char** reason) const {
  const Eigen::Vector3d& p = fit.pose.position_m;
  const double m = options_.workspace_margin_m;
  if (!(p.z() >= workspace_.z_min_m - m && p.z() <= workspace_.z_max_m + m &&
        std::hypot(p.x(), p.y()) <= workspace_.xy_radius_m + m)) {
    *reason = "outside space";
    return false;
  }
  const double n = data_.num_valid;
  if (!(fit.chi2 <= n + options_.gate_sigmas * std::sqrt(2.0 * n) + options_.gate_floor)) {
    *reason = "residual high";
    return false;
  }
  *reason = "";
  return true;
}

PoseEstimate LmLocalizer::Solve(const LocalizerInput& input) {
  const auto t0 = std::chrono::steady_clock::now();
  PoseEstimate est;
  const auto finish = [&](PoseEstimate& e) {
    e.solve_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const sensors::SensorFrame* frame = input.frame;
  if (frame == nullptr || frame->num_sensors != geometry_.num_sensors) {
    est.status = EstimateStatus::kNoData;
    est.reason = "sensor count";
    finish(est);
    return est;
  }
  est.utime_sample = frame->utime_sample;
  const bool use_coils =
      options_.kind != LocalizerKind::kDipole && gain_.size() != 0 && input.currents_A != nullptr;
  if (options_.kind == LocalizerKind::kMaglev &&
      (input.currents_A == nullptr || input.currents_A->size() != gain_.cols())) {
    est.status = EstimateStatus::kNoData;
    est.reason = "no currents";
    finish(est);
    return est;
  }
  if (use_coils && input.currents_A->size() != gain_.cols()) {
    est.status = EstimateStatus::kNoData;
    est.reason = "no currents";
    finish(est);
    return est;
  }
  const bool given = options_.kind == LocalizerKind::kGivenOrientation;
  if (given && (input.given_direction == nullptr || !(input.given_direction->norm() > 0.5))) {
    est.status = EstimateStatus::kNoData;
    est.reason = "no direction";
    finish(est);
    return est;
  }
  const Eigen::Vector3d given_u =
      given ? Eigen::Vector3d(input.given_direction->normalized()) : Eigen::Vector3d::UnitZ();

  // Targets, weights and gate sigmas.
  if (use_coils) {
    coil_field_T_.noalias() = gain_ * *input.currents_A;
  } else {
    coil_field_T_.setZero();
  }
  const int na = frame->num_axes();
  data_.num_valid = 0;
  data_.noise_weighted = options_.weighting == Weighting::kNoise;
  const double mef = options_.model_error_fraction;
  const double cmef = options_.coil_model_error_fraction;
  for (int i = 0; i < na; ++i) {
    const double b = frame->field_T[i];
    if (!frame->valid[static_cast<std::size_t>(i)] || !std::isfinite(b)) {
      data_.target_T[i] = 0.0;
      data_.weight[i] = 0.0;
      data_.inv_sigma[i] = 0.0;
      continue;
    }
    const double coil = coil_field_T_[i];
    const double t = b - coil;
    const double sigma = sensors::ReadingSigma_T(options_.sensor, options_.noise, b,
                                                 options_.min_sigma_T);
    const double gate_var = sigma * sigma + (mef * t) * (mef * t) + (cmef * coil) * (cmef * coil);
    data_.target_T[i] = t;
    data_.weight[i] = data_.noise_weighted ? 1.0 / sigma : 1.0 / options_.unweighted_scale_T;
    data_.inv_sigma[i] = 1.0 / std::sqrt(gate_var);
    ++data_.num_valid;
  }
  if (data_.num_valid < options_.min_valid_axes) {
    est.status = EstimateStatus::kNoData;
    est.reason = "few axes";
    finish(est);
    return est;
  }

  const char* reason = "";
  bool ok = false;
  FitResult* best = nullptr;
  if (have_last_) {
    MagnetPose start = last_;
    if (given) start.direction = given_u;
    core_->Fit(data_, start, last_background_T_, true, &warm_);
    best = &warm_;
    ok = warm_.converged && Plausible(warm_, &reason);
    if (ok) est.status = EstimateStatus::kOk;
  }
  int iterations = best != nullptr ? best->iterations : 0;
  if (!ok) {
    std::array<ColdCandidate, kMaxColdCandidates> cands;
    const int n = ScanColdStart(geometry_, data_, grid_.data(), static_cast<int>(grid_.size()),
                                options_.fit_background, given ? &given_u : nullptr,
                                options_.cold_candidates, cands.data());
    double best_cost = best != nullptr ? best->cost : std::numeric_limits<double>::infinity();
    FitResult trial;
    // LM from the grid's best candidates in turn; stop at the first that passes the gates.
    for (int c = 0; c < n; ++c) {
      core_->Fit(data_, cands[static_cast<std::size_t>(c)].pose,
                 cands[static_cast<std::size_t>(c)].background_T, false, &trial);
      iterations += trial.iterations;
      if (trial.cost < best_cost) {
        best_cost = trial.cost;
        cold_ = trial;
        best = &cold_;
      }
      const char* why = "";
      if (trial.converged && Plausible(trial, &why)) break;
    }
    if (best == &cold_) {
      // Covariance at the chosen solution (converges in one or two steps from there).
      const MagnetPose pose = cold_.pose;
      const Eigen::Vector3d bg = cold_.background_T;
      core_->Fit(data_, pose, bg, true, &cold_);
      iterations += cold_.iterations;
    }
    if (best == nullptr) {
      est.status = EstimateStatus::kNotConverged;
      est.reason = "no candidate";
      finish(est);
      return est;
    }
    if (!best->converged) {
      est.status = EstimateStatus::kNotConverged;
      reason = "not converged";
    } else if (Plausible(*best, &reason)) {
      ok = true;
      est.status = best == &warm_ ? EstimateStatus::kOk : EstimateStatus::kColdStart;
    } else {
      est.status = EstimateStatus::kImplausible;
    }
  }
  est.pose = best->pose;
  est.cost = best->cost;
  est.covariance = best->covariance;
  est.iterations = iterations;
  est.reason = reason;
  if (ok) {
    have_last_ = true;
    last_ = best->pose;
    last_background_T_ = best->background_T;
  } else {
    have_last_ = false;
  }
  finish(est);
  return est;
}

LocalizerOptions RuntimeLocalizerOptions(LocalizerKind kind, const sensors::SensorSpec& sensor,
                                         double coil_model_error_fraction) {
  LocalizerOptions o;
  o.kind = kind;
  o.sensor = sensor;
  o.coil_model_error_fraction = std::max(1e-4, coil_model_error_fraction);
  return o;
}

std::unique_ptr<Localizer> MakeLocalizer(const Rig& rig, const LocalizerOptions& options,
                                         const Eigen::MatrixXd& gain_matrix) {
  return std::make_unique<LmLocalizer>(rig, options, gain_matrix);
}

}  // namespace magloc::localize
