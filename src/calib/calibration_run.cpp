#include "magloc/calib/calibration_run.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <fmt/format.h>

#include "magloc/core/units.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::calib {

namespace {

constexpr std::size_t kMinFrames = 20;  // FitArrayCalibration's own minimum

std::size_t CountReadable(const std::vector<sensors::RecordedSample>& samples) {
  std::size_t n = 0;
  for (const auto& s : samples) n += s.frame.num_valid() > 0 ? 1 : 0;
  return n;
}

double RmsOver(const std::vector<SensorFitReport>& reports, double SensorFitReport::*field) {
  double sum = 0.0;
  for (const auto& r : reports) sum += (r.*field) * (r.*field);
  return std::sqrt(sum / static_cast<double>(std::max<std::size_t>(1, reports.size())));
}

}  // namespace

std::string CalibrationRunConfig::Validate() const {
  if (block_frames < 1)
    return fmt::format("--block: must be at least 1 frame, got {}", block_frames);
  if (every_blocks < 2) {
    return fmt::format(
        "--every: must be at least 2 (every block held out leaves none to fit), "
        "got {}",
        every_blocks);
  }
  return "";
}

CalibrationRunResult RunCalibration(const Rig& rig,
                                    const std::vector<sensors::RecordedSample>& with_truth,
                                    const CalibrationRunConfig& config,
                                    const CoilModelForFit& coil_model, const std::string& name,
                                    const CalibrationRunProgress& progress) {
  if (const std::string e = config.Validate(); !e.empty()) throw std::invalid_argument(e);
  const bool maglev = config.kind == DataKind::kMaglev;
  if (maglev && (coil_model.coils == nullptr || !coil_model.gain)) {
    throw std::invalid_argument("maglev data need a coil model (the fit's coil term and G)");
  }
  const std::size_t readable = CountReadable(with_truth);
  if (readable < kMinFrames) {
    throw CalibrationRunFailed(
        fmt::format("{}: {} of {} frames with truth have a valid reading (all axes invalid, "
                    "non-finite or saturated); at least {} are needed to calibrate",
                    name, readable, with_truth.size(), kMinFrames));
  }
  CalibrationRunResult out;
  std::vector<sensors::RecordedSample> train, held;
  SplitHeldOut(with_truth, config.block_frames, config.every_blocks, &train, &held);
  if (held.empty() || train.size() < kMinFrames) {
    throw CalibrationRunFailed(fmt::format(
        "{}: {} frames with truth are too few to calibrate with held-out validation ({} to "
        "train, {} held out)",
        name, with_truth.size(), train.size(), held.size()));
  }
  out.training_frames = train.size();
  out.held_out_frames = held.size();

  FitOptions fo;
  fo.fit_position = config.fit_position;
  fo.fit_polynomial = config.fit_polynomial;
  Eigen::MatrixXd G;
  if (maglev) {
    fo.coils = coil_model.coils;
    G = coil_model.gain(rig);
  }
  try {
    out.calibration = FitArrayCalibration(rig, train, fo, &out.reports, progress.fit);
  } catch (const std::invalid_argument& e) {
    throw CalibrationRunFailed(e.what());
  }
  for (const auto& r : out.reports) out.unfitted_sensors += r.frames == 0 ? 1 : 0;
  out.fit_rms_before_T = RmsOver(out.reports, &SensorFitReport::rms_before_T);
  out.fit_rms_after_T = RmsOver(out.reports, &SensorFitReport::rms_after_T);

  // The held-out frames through the localizer the runtime flies (its gates included), raw and
  // then through the calibration, the coil model then seeing the sensors where they are.
  const localize::LocalizerOptions lo = localize::RuntimeLocalizerOptions(
      maglev ? localize::LocalizerKind::kMaglev : localize::LocalizerKind::kDipole,
      sensors::Hmc5983Gain7(), 0.0);
  const int n_held = static_cast<int>(held.size());
  const auto validate = [&progress, n_held](int offset) -> std::function<void(int, int)> {
    if (!progress.validate) return nullptr;
    return [&progress, n_held, offset](int done, int) {
      progress.validate(offset + done, 2 * n_held);
    };
  };
  out.before =
      Summarize(LocalizeAndCompare(rig, held, nullptr, maglev ? &G : nullptr, lo, validate(0)));
  Eigen::MatrixXd G_after;
  if (maglev) {
    Rig moved = rig;
    ApplyCalibration(out.calibration, &moved);
    G_after = coil_model.gain(moved);
  }
  out.after = Summarize(LocalizeAndCompare(rig, held, &out.calibration, maglev ? &G_after : nullptr,
                                           lo, validate(n_held)));
  if (out.after.frames == out.after.failed) {
    throw CalibrationRunFailed(fmt::format(
        "{}: 0 of {} held-out frames localized with the fitted calibration ({} without it)", name,
        out.after.frames, out.before.frames - out.before.failed));
  }
  // A calibration is only worth writing when the runtime would use what it localizes, and when
  // it does not make the held-out error worse than the raw frames (a fit to absurd reference
  // poses leaves the sensors as they were; one to misaligned poses moves them the wrong way).
  const int accepted_after = out.after.frames - out.after.failed - out.after.rejected;
  const int accepted_before = out.before.frames - out.before.failed - out.before.rejected;
  if (accepted_after == 0) {
    throw CalibrationRunFailed(fmt::format(
        "{}: the runtime localizer's gates accepted 0 of {} held-out frames with the fitted "
        "calibration ({} converged; {} accepted without it)",
        name, out.after.frames, out.after.frames - out.after.failed, accepted_before));
  }
  if (out.before.position_scored > 0 && out.after.position_scored > 0 &&
      out.after.mean_position_error_m > out.before.mean_position_error_m) {
    throw CalibrationRunFailed(fmt::format(
        "{}: the fitted calibration makes the held-out error worse: {:.2f} mm with it, {:.2f} mm "
        "without ({} and {} of {} frames scored)",
        name, kMmPerM * out.after.mean_position_error_m, kMmPerM * out.before.mean_position_error_m,
        out.after.position_scored, out.before.position_scored, out.after.frames));
  }
  return out;
}

CalibrationComparison CompareCalibrations(const ArrayCalibration& injected,
                                          const ArrayCalibration& fitted) {
  CalibrationComparison c;
  c.sensors = std::min(injected.num_sensors(), fitted.num_sensors());
  if (c.sensors == 0) return c;
  double rot = 0, pos = 0, gain = 0, off = 0, rot0 = 0, pos0 = 0, gain0 = 0, off0 = 0;
  for (int s = 0; s < c.sensors; ++s) {
    const auto& a = injected.sensors[static_cast<std::size_t>(s)];
    const auto& b = fitted.sensors[static_cast<std::size_t>(s)];
    rot += (a.rotation - b.rotation).squaredNorm();
    rot0 += a.rotation.squaredNorm();
    pos += (a.position_offset_m - b.position_offset_m).squaredNorm();
    pos0 += a.position_offset_m.squaredNorm();
    for (int k = 0; k < 3; ++k) {
      const auto& x = a.axes[static_cast<std::size_t>(k)];
      const auto& y = b.axes[static_cast<std::size_t>(k)];
      gain += (x.gain - y.gain) * (x.gain - y.gain);
      gain0 += (x.gain - 1) * (x.gain - 1);
      off += (x.offset_T - y.offset_T) * (x.offset_T - y.offset_T);
      off0 += x.offset_T * x.offset_T;
    }
  }
  const double m = 3.0 * c.sensors;  // per component
  c.rotation_injected_rad = std::sqrt(rot0 / m);
  c.rotation_residual_rad = std::sqrt(rot / m);
  c.position_injected_m = std::sqrt(pos0 / m);
  c.position_residual_m = std::sqrt(pos / m);
  c.gain_injected = std::sqrt(gain0 / m);
  c.gain_residual = std::sqrt(gain / m);
  c.offset_injected_T = std::sqrt(off0 / m);
  c.offset_residual_T = std::sqrt(off / m);
  return c;
}

}  // namespace magloc::calib
