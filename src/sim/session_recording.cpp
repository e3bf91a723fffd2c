#include "magloc/sim/session_recording.h"

#include <cmath>
#include <memory>
#include <random>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>

#include "magloc/bus/channels.h"
#include "magloc/calib/calibrated_sensor_array.h"
#include "magloc/core/units.h"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::sim {

std::function<Eigen::VectorXd(double)> WanderingCurrents(int n, double amp_A, std::uint64_t seed) {
  std::mt19937_64 rng(seed ^ 0xC0115ULL);
  std::uniform_real_distribution<double> ph(0.0, 2.0 * kPi), fr(0.1, 0.6);
  std::vector<double> p1(static_cast<std::size_t>(n)), p2(p1), f1(p1), f2(p1);
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    p1[k] = ph(rng);
    p2[k] = ph(rng);
    f1[k] = fr(rng);
    f2[k] = fr(rng);
  }
  return [=](double t) {
    Eigen::VectorXd I(n);
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      I(i) = amp_A * (0.6 * std::sin(2 * kPi * f1[k] * t + p1[k]) +
                      0.4 * std::sin(2 * kPi * f2[k] * t + p2[k]));
    }
    return I;
  };
}

std::string SessionRecordingConfig::Validate() const {
  if (!(session.duration_s > 0.0) || session.duration_s > 3600.0) {
    return fmt::format("--duration: expected 0 < S <= 3600, got {}", session.duration_s);
  }
  if (!(session.rate_hz > 0.0) || session.rate_hz > 5000.0) {
    return fmt::format("--rate: expected 0 < Hz <= 5000, got {}", session.rate_hz);
  }
  if (!(session.noise_T >= 0.0) || !std::isfinite(session.noise_T)) {
    return fmt::format("--noise-gauss: expected a finite value >= 0, got {}",
                       kGaussPerTesla * session.noise_T);
  }
  if (!(current_amplitude_A >= 0.0) || current_amplitude_A > 100.0) {
    return fmt::format("--current-amplitude: expected 0 <= A <= 100, got {}", current_amplitude_A);
  }
  if (!localizer.empty()) {
    localize::LocalizerKind kind;
    try {
      kind = localize::LocalizerKindByName(localizer);
    } catch (const std::invalid_argument& e) {
      return std::string("--localizer: ") + e.what();
    }
    if (kind == localize::LocalizerKind::kMaglev && !wander_currents) {
      return "--localizer maglev needs coil currents (--currents wander or --path maglev)";
    }
  }
  return "";
}

SessionRecording RecordSession(const Rig& rig, const SessionRecordingConfig& config,
                               const calib::ArrayCalibration* calibration, bus::LogWriter* writer) {
  if (const std::string e = config.Validate(); !e.empty()) throw std::invalid_argument(e);
  if (calibration != nullptr && calibration->num_sensors() != rig.num_sensors()) {
    throw std::invalid_argument(fmt::format("the calibration has {} sensors, the rig {}",
                                            calibration->num_sensors(), rig.num_sensors()));
  }
  const calib::SessionOptions& o = config.session;
  SessionRecording out;
  out.injected = config.sensor_errors_seed != 0
                     ? calib::DrawSensorErrors(rig.num_sensors(), config.sensor_errors_seed)
                     : calib::ArrayCalibration::Identity(rig.num_sensors());
  calib::CoilFieldFn coil_fn;
  std::function<Eigen::VectorXd(double)> currents_fn;
  std::shared_ptr<physics::CoilArrayField> model_coils;
  if (config.wander_currents) {
    // The field comes from the real coils, which differ from the rig's nominal ones by
    // coil_error (the same seeded draw as sim levitate and coil-test --coil-model-error).
    Rig plant_rig = rig;
    plant_rig.coils = PerturbCoils(rig.coils, config.coil_error, o.seed);
    auto plant_coils = std::make_shared<physics::CoilArrayField>(physics::MakeCoilArray(plant_rig));
    coil_fn = [plant_coils](const Eigen::VectorXd& I, const Eigen::Vector3d& at) {
      return plant_coils->Field(I, at);
    };
    currents_fn = WanderingCurrents(rig.num_coils(), config.current_amplitude_A, o.seed);
    model_coils =
        std::make_shared<physics::CoilArrayField>(physics::MakeCoilArray(rig));  // the lab's model
  }
  const std::vector<sensors::RecordedSample> samples =
      calib::SimulateSession(rig, o, out.injected, coil_fn, currents_fn);
  out.frames = static_cast<long>(samples.size());
  out.tracker = o.path == calib::SessionPath::kVelmex ? "velmex" : "optotrak";
  const calib::FrameCalibration frame_cal =
      calibration ? calib::FrameCalibration(*calibration) : calib::FrameCalibration();
  bus::WriteSamples(samples, "sim", out.tracker, writer,
                    calibration
                        ? std::function<void(sensors::SensorFrame*)>(
                              [&frame_cal](sensors::SensorFrame* fr) { frame_cal.Apply(fr); })
                        : nullptr);
  if (!config.localizer.empty()) {
    // Live estimates, as the runtime would record them: its localizer with its options for
    // the HMC5983, on the rig moved by the calibration.
    const localize::LocalizerKind kind = localize::LocalizerKindByName(config.localizer);
    Rig lrig = rig;
    if (calibration) calib::ApplyCalibration(*calibration, &lrig);
    Eigen::MatrixXd G;
    if (kind != localize::LocalizerKind::kDipole && model_coils) {
      G = physics::GainMatrix(lrig, *model_coils);
    }
    localize::LmLocalizer localizer(
        lrig, localize::RuntimeLocalizerOptions(kind, sensors::Hmc5983Gain7(), 0.0), G);
    lcmt_magnet_pose pmsg;
    sensors::SensorFrame frame;
    for (const sensors::RecordedSample& s : samples) {
      frame = s.frame;
      frame_cal.Apply(&frame);
      localize::LocalizerInput in;
      in.frame = &frame;
      if (G.size() > 0 && s.currents_A.size() == G.cols()) in.currents_A = &s.currents_A;
      if (kind == localize::LocalizerKind::kGivenOrientation)
        in.given_direction = &s.truth.direction;
      localize::PoseEstimate e = localizer.Solve(in);
      e.utime_sample = s.frame.utime_sample;
      bus::EstimateToLcm(e, s.frame.utime_sample, config.localizer, o.rate_hz, &pmsg);
      writer->Write(bus::PoseChannel(config.localizer), s.frame.utime_sample, pmsg);
      // kImplausible is a converged fit the gates rejected (lm_localizer.h).
      const bool fit = e.status != localize::EstimateStatus::kNotConverged &&
                       e.status != localize::EstimateStatus::kNoData;
      out.converged += fit ? 1 : 0;
      out.accepted += fit && e.status != localize::EstimateStatus::kImplausible ? 1 : 0;
    }
  }
  out.events = static_cast<long>(writer->events_written());
  return out;
}

}  // namespace magloc::sim
