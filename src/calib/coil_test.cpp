#include "magloc/calib/coil_test.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <stdexcept>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/core/validate.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/dipole.h"
#include "magloc/sensors/sensor_model.h"

namespace magloc::calib {

std::vector<CoilTestStep> CoilTestSequence(int num_coils, double max_A, double step_A) {
  std::vector<CoilTestStep> steps;
  const int n_levels = static_cast<int>(std::lround(2.0 * max_A / step_A)) + 1;
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 0; i < num_coils; ++i) {
      const int j = (i + 1) % num_coils;
      for (int k = 0; k < n_levels; ++k) {
        const double I = -max_A + step_A * k;
        CoilTestStep s;
        s.currents_A = Eigen::VectorXd::Zero(num_coils);
        s.currents_A(i) = I;
        s.coil_a = i;
        if (pass == 1 && j != i) {
          s.currents_A(j) = I;
          s.coil_b = j;
        }
        steps.push_back(s);
      }
    }
  }
  return steps;
}

std::vector<sensors::RecordedSample> SimulateCoilTest(
    const Rig& rig, const Eigen::MatrixXd& true_G, const CoilTestSimOptions& o,
    const std::function<void(int, int)>& progress) {
  const int ns = rig.num_sensors();
  if (true_G.rows() != 3 * ns || true_G.cols() != rig.num_coils()) {
    throw std::invalid_argument("coil test: gain matrix size does not match the rig");
  }
  const std::vector<CoilTestStep> steps = CoilTestSequence(rig.num_coils());
  sensors::SensorModelOptions so;
  so.spec.name = "coil-test";
  so.spec.range_T = o.range_T;
  so.spec.lsb_T = o.lsb_T;
  so.spec.max_count = o.max_count;
  so.spec.overflow_code = -o.max_count - 2;
  so.spec.noise_floor_T = o.noise_T;
  so.spec.rate_Hz = o.rate_hz;
  so.spec.overload_offset_sigma_T = o.overload_offset_sigma_T;
  so.spec.set_reset_period_s = o.set_reset_period_s;
  so.timing = sensors::SensorTiming::kInstant;
  so.truth = sensors::TruthModel::kDipole;
  so.seed = o.seed;
  sensors::SensorModel sensors(rig, true_G, so);
  const sensors::PoseAt magnet_at = [&o](std::int64_t) { return o.magnet; };
  std::vector<sensors::RecordedSample> out;
  out.reserve(2 * steps.size() * static_cast<std::size_t>(std::max(0, o.frames_per_step)));
  std::int64_t frames = 0;
  const double dt = 1.0 / o.rate_hz;
  const int total = 2 * static_cast<int>(steps.size());
  int done = 0;
  for (int run = 0; run < 2; ++run) {
    const bool magnet = run == 1;
    for (const CoilTestStep& step : steps) {
      // One settling frame time after the step, then the batch.
      const std::int64_t t_step = std::llround(1e6 * dt * static_cast<double>(frames + done));
      sensors.PushCurrents(t_step, step.currents_A);
      for (int f = 0; f < o.frames_per_step; ++f) {
        const std::int64_t t = t_step + std::llround(1e6 * dt * (f + 1));
        sensors.PushCurrents(t, step.currents_A);
        sensors::RecordedSample s;
        s.utime = t;
        sensors.Read(t, magnet ? magnet_at : sensors::PoseAt(), &s.frame);
        s.frame.sequence = static_cast<std::uint32_t>(frames);
        for (int i = 0; i < 3 * ns; ++i) {
          if (!s.frame.valid[static_cast<std::size_t>(i)]) s.frame.field_T(i) = 0.0;
        }
        s.currents_A = step.currents_A;
        s.has_truth = magnet;
        if (magnet) s.truth = o.magnet;
        out.push_back(std::move(s));
        ++frames;
      }
      ++done;
      if (progress && done % 20 == 0) progress(done, total);
    }
  }
  if (progress) progress(total, total);
  return out;
}

namespace {

struct StepAverage {
  Eigen::VectorXd currents_A;
  Eigen::VectorXd mean_T;
  std::vector<bool> valid;   // every frame of the step valid on that axis
  Eigen::VectorXd spread_T;  // sample standard deviation within the step (0 if < 2 frames)
  bool magnet = false;
  MagnetPose truth;
  int frames = 0;
  int nonzero = 0;
  int coil_a = -1, coil_b = -1;
};

std::vector<StepAverage> GroupSteps(const std::vector<sensors::RecordedSample>& S) {
  std::vector<StepAverage> out;
  std::size_t k = 0;
  while (k < S.size()) {
    // Frames without currents, or with a non-finite current (a corrupt message), belong to
    // no step.
    if (S[k].currents_A.size() == 0 || !S[k].currents_A.allFinite()) {
      ++k;
      continue;
    }
    std::size_t e = k + 1;
    while (e < S.size() && S[e].currents_A.size() == S[k].currents_A.size() &&
           S[e].currents_A == S[k].currents_A && S[e].has_truth == S[k].has_truth) {
      ++e;
    }
    StepAverage st;
    const int n = S[k].frame.num_axes();
    st.currents_A = S[k].currents_A;
    st.magnet = S[k].has_truth;
    st.truth = S[k].truth;
    st.mean_T = Eigen::VectorXd::Zero(n);
    st.spread_T = Eigen::VectorXd::Zero(n);
    st.valid.assign(static_cast<std::size_t>(n), true);
    Eigen::VectorXd sq = Eigen::VectorXd::Zero(n);
    for (std::size_t j = k; j < e; ++j) {
      for (int i = 0; i < n; ++i) {
        if (!S[j].frame.valid[static_cast<std::size_t>(i)]) st.valid[static_cast<std::size_t>(i)] = false;
        st.mean_T(i) += S[j].frame.field_T(i);
        sq(i) += S[j].frame.field_T(i) * S[j].frame.field_T(i);
      }
    }
    st.frames = static_cast<int>(e - k);
    st.mean_T /= st.frames;
    if (st.frames > 1) {
      for (int i = 0; i < n; ++i) {
        const double var = (sq(i) - st.frames * st.mean_T(i) * st.mean_T(i)) / (st.frames - 1);
        st.spread_T(i) = std::sqrt(std::max(0.0, var));
      }
    }
    for (int c = 0; c < st.currents_A.size(); ++c) {
      if (st.currents_A(c) != 0.0) {
        ++st.nonzero;
        if (st.coil_a < 0) {
          st.coil_a = c;
        } else {
          st.coil_b = c;
        }
      }
    }
    out.push_back(std::move(st));
    k = e;
  }
  return out;
}

void Accumulate(const StepAverage& st, const Eigen::VectorXd& expected, const Eigen::VectorXd& b0,
                Eigen::Vector3d* err, Eigen::Vector3d* meas, Eigen::Vector3d* coil, std::int64_t* n) {
  for (int i = 0; i < st.mean_T.size(); ++i) {
    if (!st.valid[static_cast<std::size_t>(i)]) continue;
    (*err)(i % 3) += std::abs(st.mean_T(i) - expected(i));
    (*meas)(i % 3) += std::abs(st.mean_T(i));
    (*coil)(i % 3) += std::abs(st.mean_T(i) - b0(i));
    ++*n;
  }
}

RelativeError Finish(const Eigen::Vector3d& err, const Eigen::Vector3d& meas, const Eigen::Vector3d& coil,
                     std::int64_t n) {
  RelativeError r;
  for (int a = 0; a < 3; ++a) {
    r.per_axis(a) = meas(a) > 0 ? err(a) / meas(a) : 0.0;
    r.coil_part(a) = coil(a) > 0 ? err(a) / coil(a) : 0.0;
  }
  r.overall = meas.sum() > 0 ? err.sum() / meas.sum() : 0.0;
  r.coil_part_overall = coil.sum() > 0 ? err.sum() / coil.sum() : 0.0;
  r.samples = n;
  return r;
}

// The runtime's maglev localizer (`options`, kind maglev, subtracting G I) on each step's
// average, warm-started from step to step as it runs on a live frame stream.
LocalizationDuringTest LocalizeSteps(const Rig& rig, const std::vector<const StepAverage*>& steps,
                                     const Eigen::MatrixXd& G, const Eigen::VectorXd& offsets_T,
                                     const localize::LocalizerOptions& options) {
  LocalizationDuringTest out;
  localize::LmLocalizer localizer(rig, options, G);
  std::vector<double> errs;
  sensors::SensorFrame frame;
  for (const StepAverage* st : steps) {
    ++out.steps;
    const int n = static_cast<int>(st->mean_T.size());
    frame.Reset(n / 3, 0);
    for (int i = 0; i < n; ++i) {
      frame.valid[static_cast<std::size_t>(i)] = st->valid[static_cast<std::size_t>(i)];
      frame.field_T(i) = st->valid[static_cast<std::size_t>(i)] ? st->mean_T(i) - offsets_T(i) : 0.0;
    }
    localize::LocalizerInput in;
    in.frame = &frame;
    in.currents_A = &st->currents_A;
    const localize::PoseEstimate e = localizer.Solve(in);
    out.truth_m = st->truth.position_m;
    // As calibration validation counts them (array_fit.h FrameError::ok): no converged fit,
    // or one that left the workspace, is a failure; one that only fails the residual gate is a
    // localization the runtime would reject.
    if (e.status == localize::EstimateStatus::kNotConverged ||
        e.status == localize::EstimateStatus::kNoData ||
        (e.status == localize::EstimateStatus::kImplausible && e.reason != "residual high")) {
      ++out.failed;
      continue;
    }
    if (e.status == localize::EstimateStatus::kImplausible) ++out.rejected;
    out.mean_estimate_m += e.pose.position_m;
    errs.push_back((e.pose.position_m - st->truth.position_m).norm());
  }
  if (!errs.empty()) {
    out.mean_estimate_m /= static_cast<double>(errs.size());
    double sum = 0.0;
    for (double e : errs) sum += e;
    out.mean_position_error_m = sum / static_cast<double>(errs.size());
    std::sort(errs.begin(), errs.end());
    out.median_position_error_m = errs[errs.size() / 2];
  }
  return out;
}

}  // namespace

CoilTestAnalysis AnalyzeCoilTest(const Rig& rig,
                                 const std::vector<sensors::RecordedSample>& samples,
                                 const Eigen::MatrixXd& model_G, const sensors::SensorSpec& sensor,
                                 const std::function<void(int, int)>& progress) {
  const std::vector<StepAverage> steps = GroupSteps(samples);
  const int na = 3 * rig.num_sensors();
  const int nc = rig.num_coils();
  if (model_G.rows() != na || model_G.cols() != nc) {
    throw std::invalid_argument("coil test: model gain matrix does not match the rig");
  }
  std::vector<const StepAverage*> without, with;
  for (const StepAverage& s : steps) {
    if (s.currents_A.size() != nc || s.mean_T.size() != na) continue;
    (s.magnet ? with : without).push_back(&s);
  }
  if (without.empty() && with.empty()) {
    throw std::invalid_argument("no coil-test steps (frames with coil currents)");
  }
  const auto any_valid = [](const StepAverage* st) {
    return std::find(st->valid.begin(), st->valid.end(), true) != st->valid.end();
  };
  if (std::none_of(without.begin(), without.end(), any_valid) &&
      std::none_of(with.begin(), with.end(), any_valid)) {
    throw std::invalid_argument(fmt::format(
        "0 of {} coil-test steps have a valid reading (every axis invalid or non-finite)",
        without.size() + with.size()));
  }
  CoilTestAnalysis A;
  A.num_steps_without = static_cast<int>(without.size());
  A.num_steps_with = static_cast<int>(with.size());

  // Baselines: zero-current averages per run.
  auto baseline = [&](const std::vector<const StepAverage*>& run) {
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(na), cnt = Eigen::VectorXd::Zero(na);
    for (const StepAverage* s : run) {
      if (s->nonzero != 0) continue;
      for (int i = 0; i < na; ++i) {
        if (!s->valid[static_cast<std::size_t>(i)]) continue;
        sum(i) += s->mean_T(i);
        cnt(i) += 1;
      }
    }
    for (int i = 0; i < na; ++i) sum(i) = cnt(i) > 0 ? sum(i) / cnt(i) : 0.0;
    return sum;
  };
  const std::vector<const StepAverage*>& fit_run = without.empty() ? with : without;
  A.baseline_T = baseline(without);
  const Eigen::VectorXd b0_fit = baseline(fit_run);
  const Eigen::VectorXd b0_with = baseline(with);

  // Empirical gains from the single steps: slope through the shared baseline.
  A.empirical_G = model_G;
  Eigen::MatrixXd sxy = Eigen::MatrixXd::Zero(na, nc), sxx = Eigen::MatrixXd::Zero(na, nc);
  Eigen::MatrixXi cnt = Eigen::MatrixXi::Zero(na, nc);
  std::int64_t sat = 0, tot = 0;
  double spread_ss = 0.0;
  std::int64_t spread_n = 0;
  int frames_per_step = 1;
  for (const StepAverage* s : fit_run) {
    if (s->nonzero != 1) continue;
    const int c = s->coil_a;
    const double I = s->currents_A(c);
    frames_per_step = std::max(frames_per_step, s->frames);
    for (int i = 0; i < na; ++i) {
      ++tot;
      if (!s->valid[static_cast<std::size_t>(i)]) {
        ++sat;
        continue;
      }
      sxy(i, c) += I * (s->mean_T(i) - b0_fit(i));
      sxx(i, c) += I * I;
      ++cnt(i, c);
      spread_ss += s->spread_T(i) * s->spread_T(i);
      ++spread_n;
    }
  }
  A.empirical_steps = Eigen::MatrixXi::Zero(na, nc);
  for (int i = 0; i < na; ++i) {
    for (int c = 0; c < nc; ++c) {
      if (cnt(i, c) >= 4 && sxx(i, c) > 0) {
        A.empirical_steps(i, c) = cnt(i, c);
        A.empirical_G(i, c) = sxy(i, c) / sxx(i, c);
      } else {
        ++A.fallback_entries;
      }
    }
  }
  A.saturated_fraction = tot > 0 ? static_cast<double>(sat) / static_cast<double>(tot) : 0.0;
  A.frame_noise_T = spread_n > 0 ? std::sqrt(spread_ss / static_cast<double>(spread_n)) : 0.0;
  // One frame's error: the spread the frames show, floored at the quantization. Chips quieter
  // than an LSB (the virtual board's) read the same count in every frame of a step, so the
  // spread is ~0 while each step's mean is still off by up to half an LSB; a sigma of ~0 would
  // make every residual of the coil identification an outlier.
  const double frame_sigma_T = std::max(A.frame_noise_T, sensor.QuantizationSigma_T());
  // The sequence's sum of I^2 per coil: 4.08 A^2 for 16 nonzero levels of 0.1..0.8 A
  // (2 x 0.01 x (1 + 4 + ... + 64)); a live test may step otherwise (--step-A).
  const double sum_I2 = sxx.size() > 0 ? sxx.maxCoeff() : 0.0;
  A.predicted_gain_sigma_TpA =
      sum_I2 > 0.0 ? frame_sigma_T / std::sqrt(static_cast<double>(frames_per_step) * sum_I2) : 0.0;
  if (progress) progress(1, 3);

  // Relative errors on the pair steps.
  const double moment = rig.magnet.Moment_Am2();
  auto evaluate = [&](const std::vector<const StepAverage*>& run, bool magnet, bool empirical) {
    Eigen::Vector3d err = Eigen::Vector3d::Zero(), meas = err, coil = err;
    std::int64_t n = 0;
    const Eigen::VectorXd& b0 = magnet ? b0_with : A.baseline_T;
    for (const StepAverage* s : run) {
      if (s->nonzero != 2) continue;
      Eigen::VectorXd expected;
      if (empirical) {
        expected = b0 + A.empirical_G * s->currents_A;
      } else {
        expected = model_G * s->currents_A;
        if (magnet) {
          for (int k = 0; k < rig.num_sensors(); ++k) {
            const SensorSite& site = rig.sensors[static_cast<std::size_t>(k)];
            expected.segment<3>(3 * k) += site.axes * physics::DipoleField(moment * s->truth.direction,
                                                                            s->truth.position_m, site.position_m);
          }
        }
      }
      Accumulate(*s, expected, b0, &err, &meas, &coil, &n);
    }
    return Finish(err, meas, coil, n);
  };
  // Traces of every step for plots (Figure 4-10).
  std::vector<const StepAverage*> all_steps;
  all_steps.reserve(without.size() + with.size());
  for (const StepAverage* s : without) all_steps.push_back(s);
  for (const StepAverage* s : with) all_steps.push_back(s);
  const int nsteps = static_cast<int>(all_steps.size());
  A.trace_measured.resize(nsteps, na);
  A.trace_physical.resize(nsteps, na);
  A.trace_empirical.resize(nsteps, na);
  A.trace_valid.resize(nsteps, na);
  for (int k = 0; k < nsteps; ++k) {
    const StepAverage* s = all_steps[static_cast<std::size_t>(k)];
    Eigen::VectorXd phys = model_G * s->currents_A;
    if (s->magnet) {
      for (int q = 0; q < rig.num_sensors(); ++q) {
        const SensorSite& site = rig.sensors[static_cast<std::size_t>(q)];
        phys.segment<3>(3 * q) +=
            site.axes * physics::DipoleField(moment * s->truth.direction, s->truth.position_m, site.position_m);
      }
    }
    const Eigen::VectorXd emp = (s->magnet ? b0_with : A.baseline_T) + A.empirical_G * s->currents_A;
    A.trace_measured.row(k) = s->mean_T.transpose();
    A.trace_physical.row(k) = phys.transpose();
    A.trace_empirical.row(k) = emp.transpose();
    for (int i = 0; i < na; ++i) A.trace_valid(k, i) = s->valid[static_cast<std::size_t>(i)] ? 1 : 0;
    A.trace_magnet.push_back(s->magnet);
    A.trace_currents.push_back(s->currents_A);
  }
  A.physical_without = evaluate(without, false, false);
  A.empirical_without = evaluate(without, false, true);
  A.physical_with = evaluate(with, true, false);
  A.empirical_with = evaluate(with, true, true);
  if (progress) progress(2, 3);

  // Localization during the with-magnet pair steps (Table 4-12), maglev model: frame - offsets
  // - G I. The offsets are the no-magnet baseline (zero when only the magnet run exists).
  std::vector<const StepAverage*> pairs_with;
  for (const StepAverage* s : with) {
    if (s->nonzero == 2) pairs_with.push_back(s);
  }
  const Eigen::VectorXd no_offsets = Eigen::VectorXd::Zero(na);
  const localize::LocalizerOptions lo =
      localize::RuntimeLocalizerOptions(localize::LocalizerKind::kMaglev, sensor, 0.0);
  A.localize_physical = LocalizeSteps(rig, pairs_with, model_G, no_offsets, lo);
  A.localize_empirical = LocalizeSteps(rig, pairs_with, A.empirical_G,
                                       without.empty() ? no_offsets : A.baseline_T, lo);
  if (progress) progress(3, 3);
  return A;
}

double GainMatrixRelativeError(const Eigen::MatrixXd& G, const Eigen::MatrixXd& true_G, double max_field_T,
                               double current_A) {
  double num = 0.0, den = 0.0;
  for (int i = 0; i < G.rows(); ++i) {
    for (int c = 0; c < G.cols(); ++c) {
      if (std::abs(true_G(i, c)) * current_A > max_field_T) continue;
      num += std::abs(G(i, c) - true_G(i, c));
      den += std::abs(true_G(i, c));
    }
  }
  return den > 0 ? num / den : 0.0;
}

void SaveCoilModel(const Eigen::MatrixXd& G, const Eigen::VectorXd& baseline_T, const std::string& description,
                   const std::string& path) {
  YAML::Emitter out;
  out << YAML::Comment("magloc empirical coil model: gain_gauss_per_A[row][coil], rows = sensor-major axes");
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << "magloc-coil-model-1";
  out << YAML::Key << "description" << YAML::Value << description;
  out << YAML::Key << "rows" << YAML::Value << G.rows();
  out << YAML::Key << "coils" << YAML::Value << G.cols();
  out << YAML::Key << "baseline_gauss" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < baseline_T.size(); ++i) out << kGaussPerTesla * baseline_T(i);
  out << YAML::EndSeq;
  out << YAML::Key << "gain_gauss_per_A" << YAML::Value << YAML::BeginSeq;
  for (int i = 0; i < G.rows(); ++i) {
    out << YAML::Flow << YAML::BeginSeq;
    for (int c = 0; c < G.cols(); ++c) out << kGaussPerTesla * G(i, c);
    out << YAML::EndSeq;
  }
  out << YAML::EndSeq << YAML::EndMap;
  io::WriteFileAtomic(path, std::string(out.c_str()) + "\n");
}

Eigen::MatrixXd LoadCoilModel(const std::string& path, Eigen::VectorXd* baseline_T) {
  using validate::YamlInteger;
  using validate::YamlNumber;
  const YAML::Node root = validate::LoadYamlFile(path);
  if (!root.IsMap()) throw io::FileError(path + ": (top): expected a coil-model mapping");
  if (validate::YamlText(root["format"], path, "format") != "magloc-coil-model-1") {
    throw io::FileError(path + ": format: expected 'magloc-coil-model-1'");
  }
  const int rows = static_cast<int>(YamlInteger(root["rows"], path, "rows", 1, 3 * 4096));
  const int coils = static_cast<int>(YamlInteger(root["coils"], path, "coils", 1, 4096));
  const YAML::Node g = root["gain_gauss_per_A"];
  if (!g || !g.IsSequence() || static_cast<int>(g.size()) != rows) {
    throw io::FileError(path + ": gain_gauss_per_A: expected " + std::to_string(rows) + " rows");
  }
  Eigen::MatrixXd G(rows, coils);
  for (int i = 0; i < rows; ++i) {
    const YAML::Node row = g[static_cast<std::size_t>(i)];
    const std::string key = "gain_gauss_per_A[" + std::to_string(i) + "]";
    if (!row.IsSequence() || static_cast<int>(row.size()) != coils) {
      throw io::FileError(fmt::format("{}: {}: expected {} values", path, key, coils));
    }
    for (int c = 0; c < coils; ++c) {
      const std::string entry = fmt::format("{}[{}]", key, c);
      const double v = YamlNumber(row[static_cast<std::size_t>(c)], path, entry);
      if (std::abs(v) > 1e6) {
        throw io::FileError(fmt::format("{}: {}: {} G/A is not a coil gain (|gain| <= 1e6)", path,
                                        entry, validate::Format(v)));
      }
      G(i, c) = kTeslaPerGauss * v;
    }
  }
  for (int c = 0; c < coils; ++c) {
    if (G.col(c).cwiseAbs().maxCoeff() == 0.0) {
      throw io::FileError(path + ": gain_gauss_per_A: coil " + std::to_string(c) +
                          " has zero gain on every axis");
    }
  }
  if (baseline_T != nullptr) *baseline_T = Eigen::VectorXd::Zero(rows);
  if (const YAML::Node b = root["baseline_gauss"]) {
    if (!b.IsSequence() || static_cast<int>(b.size()) != rows) {
      throw io::FileError(path + ": baseline_gauss: expected " + std::to_string(rows) + " values");
    }
    for (int i = 0; i < rows; ++i) {
      const double v = YamlNumber(b[static_cast<std::size_t>(i)], path,
                                  "baseline_gauss[" + std::to_string(i) + "]");
      if (baseline_T != nullptr) (*baseline_T)(i) = kTeslaPerGauss * v;
    }
  }
  return G;
}

}  // namespace magloc::calib
