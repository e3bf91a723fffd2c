// magloc record | replay | export | calibrate | error | coil-test (thesis sections 3.8.2,
// 4.2.1, 4.2.2 and Table 3-5 items 0-17).
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <thread>

#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/app/stop_signals.h"
#include "magloc/bus/channels.h"
#include "magloc/bus/live_log.h"
#include "magloc/bus/log_checks.h"
#include "magloc/bus/recording.h"
#include "magloc/calib/array_fit.h"
#include "magloc/calib/calibrated_sensor_array.h"
#include "magloc/calib/calibration.h"
#include "magloc/calib/calibration_run.h"
#include "magloc/calib/coil_identification.h"
#include "magloc/calib/coil_test.h"
#include "magloc/calib/sim_session.h"
#include "magloc/core/coil_model_error.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/hw/hardware_sensor_array.h"
#include "magloc/hw/transport.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/replay/replay.h"
#include "magloc/runtime/replay_devices.h"
#include "magloc/runtime/runtime.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::app {

namespace {

using nlohmann::json;

physics::CoilArrayField MakeCoils(const Rig& rig) {
  try {
    return physics::MakeCoilArray(rig, physics::CoilModelKind::kTable);
  } catch (const std::exception&) {
    return physics::MakeCoilArray(rig, physics::CoilModelKind::kExact);
  }
}

bool IsCoilsFile(const std::string& path) {
  return !path.empty() && calib::IsIdentifiedCoilsFile(path);
}

// The rig with the coils of an identified-coils file (coil-test --save-coils), or as it is.
Rig WithCoilModel(const Rig& rig, const std::string& coil_model_path) {
  if (!IsCoilsFile(coil_model_path)) return rig;
  Rig out = rig;
  try {
    out.coils = calib::LoadIdentifiedCoils(coil_model_path, rig);
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
  return out;
}

Eigen::MatrixXd ModelGainMatrix(const Rig& rig_in, const std::string& coil_model_path) {
  if (IsCoilsFile(coil_model_path)) {
    const Rig rig = WithCoilModel(rig_in, coil_model_path);
    return physics::GainMatrix(rig, MakeCoils(rig));
  }
  const Rig& rig = rig_in;
  if (!coil_model_path.empty()) {
    Eigen::MatrixXd G;
    try {
      G = calib::LoadCoilModel(coil_model_path);
    } catch (const std::runtime_error& e) {
      throw UsageError(e.what());
    }
    if (G.rows() != rig.num_axes() || G.cols() != rig.num_coils()) {
      throw UsageError(fmt::format("{}: coil model is {}x{}, the rig needs {}x{}", coil_model_path,
                                   G.rows(), G.cols(), rig.num_axes(), rig.num_coils()));
    }
    return G;
  }
  return physics::GainMatrix(rig, MakeCoils(rig));
}

// Every log a command reads comes through here: a regular file (not a directory or a stream),
// read with the libraries' own stderr lines kept out of the terminal (--verbose shows them),
// and holding frames. A bad log is a bad input file: exit 2.
// `tap` (optional) sees every event of the same pass (bus::LoadRecording).
bus::Recording LoadLog(const std::string& path, bool quiet, const bus::EventTap& tap = nullptr) {
  io::CheckRegularFile(path);
  bus::Recording rec;
  try {
    const io::QuietStderr quiet_library(io::Verbose());
    bus::LogReader reader(path);
    rec = bus::LoadRecording(&reader, tap);
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
  const std::string why = rec.report.Describe();
  (void)quiet;  // the warning goes to stderr, so --json output on stdout stays clean
  if (!why.empty()) std::cerr << "warning: " << why << " - using the valid part\n";
  if (rec.samples.empty()) {
    throw UsageError(path + ": no sensor frames in the log" +
                     (why.empty() ? "" : " (" + why + ")"));
  }
  return rec;
}

// The log's frames and currents must have the rig's sizes; reference poses and currents must
// be finite (samples with a non-finite one lose it, and the count is reported).
void CheckLogForRig(bus::Recording* rec, const Rig& rig, const std::string& path) {
  const std::string why = bus::CheckFrameSizes(*rec, rig.num_axes(), rig.num_coils());
  if (!why.empty()) {
    throw UsageError(fmt::format("{}: {} (rig {})", path, why,
                                 rig.source_path.empty() ? rig.name : rig.source_path));
  }
  const bus::NonFiniteCounts bad = bus::CountNonFinite(*rec);
  if (bad.truth + bad.currents == 0) return;
  for (sensors::RecordedSample& s : rec->samples) {
    if (s.has_truth && !(s.truth.position_m.allFinite() && s.truth.direction.allFinite())) {
      s.has_truth = false;
    }
    if (s.currents_A.size() > 0 && !s.currents_A.allFinite()) s.currents_A.resize(0);
  }
  std::cerr << fmt::format("warning: {}: {} frame(s) with a non-finite reference pose and {} with "
                           "non-finite currents; those values are ignored\n",
                           path, bad.truth, bad.currents);
}

calib::ArrayCalibration LoadCal(const std::string& path) {
  try {
    return calib::LoadCalibration(path);
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
}

// A calibration for `rig`: one entry per sensor of the rig.
calib::ArrayCalibration LoadCal(const std::string& path, const Rig& rig) {
  calib::ArrayCalibration cal = LoadCal(path);
  if (cal.num_sensors() != rig.num_sensors()) {
    throw UsageError(fmt::format("{}: sensors: the calibration has {} sensors, the rig {} has {}",
                                 path, cal.num_sensors(),
                                 rig.source_path.empty() ? rig.name : rig.source_path,
                                 rig.num_sensors()));
  }
  return cal;
}

json ReportJson(const bus::LogReadReport& r) {
  return {{"complete", r.complete},         {"bytes_read", r.bytes_read},
          {"file_size", r.file_size},       {"events_read", r.events_read},
          {"events_skipped", r.events_skipped}, {"decode_failures", r.decode_failures},
          {"message", r.Describe()}};
}

// Figures are over the converged frames only (`converged` says how many); with none they
// are null, never a 0 computed over nothing.
json SummaryJson(const calib::ErrorSummary& s) {
  if (s.frames - s.failed <= 0) {
    return {{"frames", s.frames}, {"failed", s.failed}, {"converged", 0},
            {"position_error_mm", nullptr}, {"median_position_error_mm", nullptr},
            {"p95_position_error_mm", nullptr}, {"max_position_error_mm", nullptr},
            {"orientation_error_rad", nullptr}};
  }
  return {{"frames", s.frames},
          {"failed", s.failed},
          {"converged", s.frames - s.failed},
          {"position_error_mm", kMmPerM * s.mean_position_error_m},
          {"median_position_error_mm", kMmPerM * s.median_position_error_m},
          {"p95_position_error_mm", kMmPerM * s.p95_position_error_m},
          {"max_position_error_mm", kMmPerM * s.max_position_error_m},
          {"orientation_error_rad", s.mean_orientation_error_rad}};
}

// calibrate / error: the summary plus how many converged fits the runtime's gates would have
// rejected ("rejected", counted in the errors) and used ("accepted").
json CalibSummaryJson(const calib::ErrorSummary& s) {
  json j = SummaryJson(s);
  j["rejected"] = s.rejected;
  j["accepted"] = s.frames - s.failed - s.rejected;
  return j;
}

// The runtime's localizer options (the levitation runs' factory) for calibration data read by
// the HMC5983 (the board's sensor, and the simulated sessions' and coil test's), `kind` picked
// by the caller.
localize::LocalizerOptions CalibrationLocalizer(localize::LocalizerKind kind) {
  return localize::RuntimeLocalizerOptions(kind, sensors::Hmc5983Gain7(), 0.0);
}

std::function<void(int, int)> ProgressFn(Progress* p) {
  return [p](int done, int total) {
    (void)total;
    p->Update(done);
  };
}

// Smooth, seeded coil currents for a simulated "maglev" session: each coil a sum of two slow
// sinusoids, amplitude `amp_A`.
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
      I(i) = amp_A * (0.6 * std::sin(2 * kPi * f1[k] * t + p1[k]) + 0.4 * std::sin(2 * kPi * f2[k] * t + p2[k]));
    }
    return I;
  };
}

// ---------------------------------------------------------------------------------------------
struct RecordFlags {
  std::string source = "sim", out, path = "optotrak", rig, localizer, calibration, currents = "off",
              coil_error = "realistic", sensor = "hmc5983";
  double duration_s = 10.0, rate_hz = 160.0, noise_gauss = 0.002, current_amp_A = 0.2;
  std::uint64_t sensor_errors = 0, seed = 1;
  bool json = false;
};

void RunRecordHardware(const RecordFlags& f) {
  std::string error;
  std::unique_ptr<hw::Transport> transport = hw::MakeTransport(f.source, &error);
  if (!transport) throw UsageError("--source " + f.source + ": " + error);
  hw::HardwareSensorArray array(std::move(transport));
  if (!array.Connect(&error)) throw RunError(f.source + ": " + error);
  bus::LiveLog log(f.out, {f.rig, f.calibration}, "--out");
  bus::LogWriter& writer = log.writer();
  StopSignals signals;  // Ctrl-C ends the recording cleanly: the log is kept
  Progress progress("recording", static_cast<long>(f.duration_s * 10));
  const bus::ArrayRecording rec = bus::RecordArray(
      &array, f.source, f.duration_s, StopSignals::Flag(), &writer,
      [&progress](double elapsed_s) { progress.Update(static_cast<long>(elapsed_s * 10)); });
  progress.Finish();
  const std::int64_t frames = rec.frames, faults = rec.faults;
  if (frames == 0) {
    throw RunError(fmt::format("no valid frame from {} ({} faults): nothing recorded, {} untouched",
                               f.source, faults, f.out));
  }
  log.Finish();
  if (f.json) {
    std::cout << json{{"out", f.out}, {"frames", frames}, {"faults", faults}, {"source", array.Describe()}}.dump(2)
              << "\n";
  } else {
    std::cout << fmt::format("recorded {} frames from {} to {} ({} faults)\n", frames, f.source, f.out, faults);
  }
}

// A levitation run (the runtime in lockstep, controller on the simulated Optotrak) recorded as
// the lab would: raw frames (with the injected sensor errors applied to the simulated readings;
// sensor position offsets cannot be applied after the fact and are left out), the amplifiers'
// currents, the Optotrak and true poses, and the estimates of the magnetic localizers.
void RunRecordLevitation(const RecordFlags& f) {
  const Rig rig = LoadRigOrDefault(f.rig);
  LevitationSimConfig cfg;
  cfg.duration_s = f.duration_s;
  cfg.seed = f.seed;
  cfg.path.centre_m = Eigen::Vector3d(0.0, 0.0, rig.coil_top_z_m() + 0.040);
  // The lockstep sim reads the sensor array only for magnetic localizers: run one (maglev by
  // default) so that frames exist; the controller still follows the Optotrak.
  cfg.magnetic_localizers = {f.localizer.empty() ? std::string("maglev") : f.localizer};
  cfg.sensor = f.sensor;
  try {
    cfg.coil_error = control::ParseCoilModelError(f.coil_error);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--coil-error: ") + e.what());
  }
  calib::ArrayCalibration errors = f.sensor_errors != 0
                                       ? calib::DrawSensorErrors(rig.num_sensors(), f.sensor_errors)
                                       : calib::ArrayCalibration::Identity(rig.num_sensors());
  for (auto& s : errors.sensors) s.position_offset_m.setZero();
  io::AtomicOutput out_file(f.out, {f.rig}, "--out");
  bus::LogWriter writer(out_file.temp_path());
  Progress progress("recording levitation", static_cast<long>(f.duration_s * 10));
  // The levitation runs' one factory, with the localizers' least coil-model error allowance.
  const LocalizerFactory factory = MakeLocalizerFactory(0.0);
  // The injected errors on the simulated readings; a sensor with an invalid axis is dropped.
  auto inject = [&errors](sensors::SensorFrame* frame) {
    for (int s = 0; s < std::min(frame->num_sensors, errors.num_sensors()); ++s) {
      bool ok = true;
      for (int a = 0; a < 3; ++a) ok = ok && frame->valid[static_cast<std::size_t>(3 * s + a)];
      if (!ok) {
        for (int a = 0; a < 3; ++a) frame->valid[static_cast<std::size_t>(3 * s + a)] = false;
        continue;
      }
      frame->field_T.segment<3>(3 * s) =
          calib::SensorForward(errors.sensors[static_cast<std::size_t>(s)],
                               Eigen::Matrix3d::Identity(), frame->field_T.segment<3>(3 * s));
    }
  };
  sim::RecordedLevitation rl;
  try {
    rl = sim::RecordLevitation(rig, cfg, factory, inject, &writer, [&progress](double t_s) {
      progress.Update(static_cast<long>(t_s * 10));
    });
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  const LevitationResult& r = rl.run;
  const std::int64_t frames = rl.frames;
  progress.Finish();
  writer.Close();
  out_file.Commit();
  std::string injected;
  if (f.sensor_errors != 0) {
    injected = f.out + ".injected.yaml";
    calib::SaveCalibration(errors, injected);
  }
  if (f.json) {
    std::cout << json{{"out", f.out}, {"frames", frames}, {"path", "levitate"}, {"stable", r.stable},
                      {"failure", r.failure}, {"saturated_axis_fraction", r.saturated_axis_fraction},
                      {"injected", injected}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << fmt::format("recorded {} frames of a {} levitation run ({:.1f} s, {:.1f}% axes saturated) to {}\n",
                             frames, r.stable ? "stable" : "FAILED (" + r.failure + ")", r.sim_time_s,
                             100 * r.saturated_axis_fraction, f.out);
  }
}

// Records every MAGLOC_* channel of a live bus (a running `magloc sim levitate`, the virtual
// board, the hardware pipeline) for `duration` seconds: what lcm-logger would write.
void RunRecordLcm(const RecordFlags& f) {
  const std::string url_given = f.source.size() > 4 ? f.source.substr(4) : std::string();
  const std::string url = url_given.empty() ? std::string(kDefaultLcmUrl) : url_given;
  bus::BusRecorder recorder(url, f.out, {f.rig, f.calibration}, "--source " + f.source);
  StopSignals signals;  // Ctrl-C ends the recording cleanly: the log is kept
  const auto t0 = std::chrono::steady_clock::now();
  Progress progress("recording " + f.source, static_cast<long>(f.duration_s * 10));
  for (;;) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (elapsed >= f.duration_s || StopSignals::Flag().load()) break;
    progress.Update(static_cast<long>(elapsed * 10));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  progress.Finish();
  if (recorder.events() == 0) {
    throw RunError(
        fmt::format("no MAGLOC_* event arrived on {}: nothing recorded, {} untouched", url, f.out));
  }
  recorder.Stop();
  const std::int64_t events = recorder.events();
  if (f.json) {
    std::cout << json{{"out", f.out}, {"events", events}, {"source", f.source}}.dump(2) << "\n";
  } else {
    std::cout << fmt::format("recorded {} events from {} to {}\n", events, f.source, f.out);
  }
}

void RunRecord(const RecordFlags& f_in) {
  RecordFlags f = f_in;
  // "maglev" calibration data: the magnet moving with the coils on (slowly varying currents).
  if (f.path == "maglev" && f.currents == "off") f.currents = "wander";
  if (f.out.empty()) throw UsageError("--out LOG is required");
  io::CheckOutputPath(f.out, {f.rig, f.calibration}, "--out");
  if (f.source.rfind("lcm:", 0) == 0 || f.source == "lcm") return RunRecordLcm(f);
  if (f.source == "sim" && f.path == "levitate") return RunRecordLevitation(f);
  if (f.source.rfind("serial:", 0) == 0 || f.source.rfind("usb", 0) == 0) return RunRecordHardware(f);
  if (f.source != "sim") throw UsageError("--source: expected sim, serial:PATH or usb, got '" + f.source + "'");
  if (!(f.duration_s > 0.0) || f.duration_s > 3600.0) throw UsageError("--duration: expected 0 < S <= 3600");
  if (!(f.rate_hz > 0.0) || f.rate_hz > 5000.0) throw UsageError("--rate: expected 0 < Hz <= 5000");
  const Rig rig = LoadRigOrDefault(f.rig);
  calib::SessionOptions o;
  try {
    o.path = calib::SessionPathByName(f.path);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--path: ") + e.what());
  }
  o.duration_s = f.duration_s;
  o.rate_hz = f.rate_hz;
  o.seed = f.seed;
  o.noise_T = f.noise_gauss * kTeslaPerGauss;
  const calib::ArrayCalibration errors = f.sensor_errors != 0
                                             ? calib::DrawSensorErrors(rig.num_sensors(), f.sensor_errors)
                                             : calib::ArrayCalibration::Identity(rig.num_sensors());
  calib::CoilFieldFn coil_fn;
  std::function<Eigen::VectorXd(double)> currents_fn;
  std::shared_ptr<physics::CoilArrayField> coils;
  if (f.currents == "wander") {
    // The field comes from the real coils, which differ from the rig's nominal ones by
    // --coil-error (the same seeded draw as sim levitate and coil-test --coil-model-error).
    Rig plant_rig = rig;
    try {
      plant_rig.coils = PerturbCoils(rig.coils, control::ParseCoilModelError(f.coil_error), f.seed);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--coil-error: ") + e.what());
    }
    auto plant_coils = std::make_shared<physics::CoilArrayField>(MakeCoils(plant_rig));
    coil_fn = [plant_coils](const Eigen::VectorXd& I, const Eigen::Vector3d& at) {
      return plant_coils->Field(I, at);
    };
    currents_fn = WanderingCurrents(rig.num_coils(), f.current_amp_A, f.seed);
    coils = std::make_shared<physics::CoilArrayField>(MakeCoils(rig));  // the lab's model
  } else if (f.currents != "off") {
    throw UsageError("--currents: expected off or wander, got '" + f.currents + "'");
  }
  std::unique_ptr<calib::ArrayCalibration> cal;
  if (!f.calibration.empty()) {
    cal = std::make_unique<calib::ArrayCalibration>(LoadCal(f.calibration, rig));
  }
  io::AtomicOutput out_file(f.out, {f.rig, f.calibration}, "--out");

  const std::vector<sensors::RecordedSample> samples =
      calib::SimulateSession(rig, o, errors, coil_fn, currents_fn);
  bus::LogWriter writer(out_file.temp_path());
  const std::string tracker = o.path == calib::SessionPath::kVelmex ? "velmex" : "optotrak";
  const calib::FrameCalibration frame_cal =
      cal ? calib::FrameCalibration(*cal) : calib::FrameCalibration();
  bus::WriteSamples(samples, "sim", tracker, &writer,
                    cal ? std::function<void(sensors::SensorFrame*)>(
                              [&frame_cal](sensors::SensorFrame* fr) { frame_cal.Apply(fr); })
                        : nullptr);
  // Live estimates, as the runtime would record them: its localizer with its options.
  int converged = 0, accepted = 0;
  if (!f.localizer.empty()) {
    localize::LocalizerKind kind;
    try {
      kind = localize::LocalizerKindByName(f.localizer);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--localizer: ") + e.what());
    }
    if (kind == localize::LocalizerKind::kMaglev && !coils) {
      throw UsageError(
          "--localizer maglev needs coil currents (--currents wander or --path maglev)");
    }
    Rig lrig = rig;
    if (cal) calib::ApplyCalibration(*cal, &lrig);
    Eigen::MatrixXd G;
    if (kind != localize::LocalizerKind::kDipole && coils) G = physics::GainMatrix(lrig, *coils);
    localize::LmLocalizer localizer(lrig, CalibrationLocalizer(kind), G);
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
      bus::EstimateToLcm(e, s.frame.utime_sample, f.localizer, f.rate_hz, &pmsg);
      writer.Write(bus::PoseChannel(f.localizer), s.frame.utime_sample, pmsg);
      // kImplausible is a converged fit the gates rejected (lm_localizer.h).
      const bool fit = e.status != localize::EstimateStatus::kNotConverged &&
                       e.status != localize::EstimateStatus::kNoData;
      converged += fit ? 1 : 0;
      accepted += fit && e.status != localize::EstimateStatus::kImplausible ? 1 : 0;
    }
  }
  writer.Close();
  out_file.Commit();
  std::string injected;
  if (f.sensor_errors != 0) {
    injected = f.out + ".injected.yaml";
    calib::SaveCalibration(errors, injected);
  }
  if (f.json) {
    json j{{"out", f.out}, {"frames", samples.size()}, {"events", writer.events_written()},
           {"path", calib::ToString(o.path)}, {"tracker", tracker}, {"seed", f.seed},
           {"sensor_errors_seed", f.sensor_errors}, {"injected", injected}};
    if (!f.localizer.empty()) {
      j["estimates"] = {
          {"localizer", f.localizer}, {"converged", converged}, {"accepted", accepted}};
    }
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << fmt::format("recorded {} simulated frames ({} path, {} truth, {:.1f} s at {} Hz) to {}\n",
                             samples.size(), calib::ToString(o.path), tracker, f.duration_s, f.rate_hz, f.out);
    if (!injected.empty()) std::cout << "injected sensor errors (seed " << f.sensor_errors << "): " << injected << "\n";
  }
}

// ---------------------------------------------------------------------------------------------
struct ReplayFlags {
  std::string log, algo = "auto", rig, calibration, coil_model, lcm_url, out, impl = "lm";
  std::string sensor = "auto";
  double speed = 1.0, noise_gauss = 0.0;
  double coil_model_error = 1e-4;
  double window_ms = std::numeric_limits<double>::quiet_NaN();
  double eddy_model_ms = std::numeric_limits<double>::quiet_NaN();
  bool fast = false, simulated = false, json = false, viewer = false, as_live = false;
  std::uint64_t seed = 1;
};

void RunReplayImpl(const ReplayFlags& f);

// --viewer: start `magloc viewer` (live, on the default LCM URL) as a child process, replay at
// the requested speed publishing there, then wait for the viewer to be closed.
void RunReplay(const ReplayFlags& f) {
  if (!f.viewer) return RunReplayImpl(f);
  ReplayFlags g = f;
  if (g.lcm_url.empty()) g.lcm_url = kDefaultLcmUrl;
  g.fast = false;
  const pid_t child = ::fork();
  if (child < 0) throw RunError("--viewer: cannot start the viewer process");
  if (child == 0) {
    char self[] = "/proc/self/exe";
    char viewer[] = "viewer";
    char* argv[] = {self, viewer, nullptr};
    ::execv(self, argv);
    std::_Exit(127);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // let it subscribe
  RunReplayImpl(g);
  int status = 0;
  ::waitpid(child, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::cerr << "note: the viewer exited with status " << (WIFEXITED(status) ? WEXITSTATUS(status) : -1)
              << " (no display?); the replay itself ran\n";
  }
}

json LiveComparisonJson(const replay::LiveComparison& c) {
  return {{"channel", c.channel},
          {"live_estimates", c.live_estimates},
          {"replayed_estimates", c.replayed_estimates},
          {"matched", c.matched},
          {"status_differs", c.status_differs},
          {"max_position_difference_m", c.max_position_difference_m},
          {"max_direction_difference_rad", c.max_direction_difference_rad}};
}

void RunReplayImpl(const ReplayFlags& f) {
  replay::ReplayConfig cfg;
  cfg.log_name = f.log;
  cfg.algo = f.algo;
  cfg.sensor = f.sensor;
  cfg.simulated_sensors = f.simulated;
  cfg.simulated_noise_T = f.noise_gauss * kTeslaPerGauss;
  cfg.seed = f.seed;
  cfg.window_ms = f.window_ms;
  cfg.eddy_model_ms = f.eddy_model_ms;
  cfg.fast = f.fast;
  cfg.speed = f.speed;
  cfg.as_live = f.as_live;
  if (const std::string e = cfg.Validate(); !e.empty()) throw UsageError(e);
  if (f.impl == "calib") {
    throw UsageError(
        "--impl calib was removed: replay, calibrate, error and the coil test all "
        "use the runtime's localizer (--impl lm, the default)");
  }
  if (f.impl != "lm") throw UsageError("--impl: expected lm, got '" + f.impl + "'");
  if (!f.out.empty()) {
    io::CheckOutputPath(f.out, {f.log, f.calibration, f.coil_model, f.rig}, "--out");
  }
  // One pass of one reader: the frames (and the checks on them) and the replay devices' streams.
  runtime::ReplayStreamsReader streams_reader;
  bus::Recording rec = LoadLog(f.log, f.json, streams_reader.Tap());
  runtime::ReplayStreams streams = streams_reader.Finish(rec.report);
  Rig rig = LoadRigOrDefault(f.rig);
  CheckLogForRig(&rec, rig, f.log);
  std::unique_ptr<calib::ArrayCalibration> cal;
  if (!f.calibration.empty()) {
    cal = std::make_unique<calib::ArrayCalibration>(LoadCal(f.calibration, rig));
  }
  std::unique_ptr<lcm::LCM> lcm;
  if (!f.lcm_url.empty()) {
    lcm = std::make_unique<lcm::LCM>(f.lcm_url);
    if (!lcm->good()) throw RunError("--lcm " + f.lcm_url + ": cannot open the LCM provider");
  }
  std::unique_ptr<io::AtomicOutput> out_file;
  std::unique_ptr<bus::LogWriter> out;
  if (!f.out.empty()) {
    out_file = std::make_unique<io::AtomicOutput>(f.out, std::vector<std::string>{f.log}, "--out");
    out = std::make_unique<bus::LogWriter>(out_file->temp_path());
  }

  replay::ReplayIo rio;
  rio.calibration = cal.get();
  rio.gain = [&f](const Rig& model_rig) { return ModelGainMatrix(model_rig, f.coil_model); };
  // The localizer: the one factory the levitation runs use, named after the algorithm it runs.
  const LocalizerFactory lm = MakeLocalizerFactory(f.coil_model_error);
  rio.localizer = [lm](const std::string& algo, const Rig& lrig, const sensors::SensorSpec& spec,
                       const Eigen::MatrixXd& G) {
    try {
      return lm(algo, lrig, spec, G);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--algo ") + algo + ": " + e.what());
    }
  };
  rio.lcm = lcm.get();
  rio.out = out.get();
  std::unique_ptr<Progress> progress;
  rio.progress = [&progress](long done, long total) {
    if (!progress) progress = std::make_unique<Progress>("replay", total);
    progress->Update(done);
  };
  rio.warning = [](const std::string& w) { std::cerr << "warning: " << w << "\n"; };
  replay::ReplayResult r;
  try {
    r = replay::RunReplay(rec, streams, rig, cfg, rio);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  if (progress) progress->Finish();
  if (f.as_live && !f.json) {
    std::cout << fmt::format("--as-live: {} frames the live localizer solved, {} it skipped\n",
                             r.frames, r.live_skipped);
  }
  if (r.converged == 0) {
    throw RunError(fmt::format("{}: 0 of {} frames converged with {}; nothing to report{}", f.log,
                               r.frames, r.algo, out ? " (--out not written)" : ""));
  }
  if (out) {
    out->Close();
    out_file->Commit();
  }
  const calib::ErrorSummary& sum = r.error;
  if (f.json) {
    json j{{"log", f.log},
           {"frames", r.frames},
           {"converged", r.converged},
           {"algo", r.algo},
           {"impl", f.impl},
           {"simulated_sensors", f.simulated},
           {"calibration", f.calibration},
           {"wall_s", r.wall_s},
           {"solve_rate_hz", r.solve_rate_hz},
           {"cold_starts", r.cold_starts},
           {"log_report", ReportJson(rec.report)},
           {"sensor", r.sensor},
           {"window_us", r.window_us},
           {"currents", r.currents_channel},
           {"truth_channel", r.reference_channel},
           {"scheduler", r.run.scheduler}};
    if (f.as_live) j["as_live"] = {{"frames", r.frames}, {"skipped", r.live_skipped}};
    if (r.run.localizers.count("optotrak") > 0) {
      const runtime::LocalizerStats& o = r.run.localizers.at("optotrak");
      j["optotrak"] = {
          {"poses", o.estimates},
          {"position_error_mm",
           o.position_m.count > 0 ? json(kMmPerM * o.position_m.mean) : json(nullptr)}};
    }
    if (r.scored) j["error"] = SummaryJson(sum);
    if (r.live) j["live"] = LiveComparisonJson(*r.live);
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << fmt::format(
        "replayed {} frames of {} with {}{} in {:.2f} s ({} converged, {:.0f} solves/s)\n",
        r.frames, f.log, r.algo, f.simulated ? " on simulated sensors" : "", r.wall_s, r.converged,
        r.solve_rate_hz);
    if (r.scored && sum.failed == sum.frames) {
      std::cout << fmt::format(
          "error vs {}: no estimate passed the localizer's gates ({} frames rejected)\n",
          r.reference_channel, sum.failed);
    } else if (r.scored) {
      std::cout << fmt::format(
          "error vs {} ({} of {} frames rejected): position {:.3f} mm mean ({:.3f} median, "
          "{:.3f} p95), orientation {:.4f} rad\n",
          r.reference_channel, sum.failed, sum.frames, kMmPerM * sum.mean_position_error_m,
          kMmPerM * sum.median_position_error_m, kMmPerM * sum.p95_position_error_m,
          sum.mean_orientation_error_rad);
    }
    if (r.live) {
      std::cout << fmt::format(
          "vs the live {}: {} of {} estimates matched by sample time, max "
          "difference {:.3g} um\n",
          r.live->channel, r.live->matched, r.live->live_estimates,
          1e6 * r.live->max_position_difference_m);
    }
    if (!rec.report.Describe().empty()) std::cout << "note: " << rec.report.Describe() << "\n";
  }
}

// ---------------------------------------------------------------------------------------------
struct CalibrateFlags {
  std::string data = "optotrak", in, out, rig, injected, coil_model;
  int block = 10, every = 5;
  bool json = false, no_position = false, no_polynomial = false;
};

std::vector<sensors::RecordedSample> WithTruth(const bus::Recording& rec, const std::string& what) {
  std::vector<sensors::RecordedSample> out;
  for (const auto& s : rec.samples) {
    if (s.has_truth) out.push_back(s);
  }
  if (out.empty()) {
    throw UsageError(what + ": the log has no ground-truth poses (MAGLOC_POSE_OPTOTRAK, "
                            "MAGLOC_POSE_VELMEX or MAGLOC_TRUTH)");
  }
  return out;
}

void CheckDataKind(calib::DataKind kind, const bus::Recording& rec, const std::string& path) {
  if (kind == calib::DataKind::kMaglev && !rec.has_currents()) {
    throw UsageError(path + ": --data maglev needs coil currents in the log (MAGLOC_CURRENTS)");
  }
  if (kind == calib::DataKind::kVelmex && rec.truth_channel == "MAGLOC_POSE_OPTOTRAK") {
    std::cerr << "note: " << path << " carries Optotrak truth; treating it as Velmex data as asked\n";
  }
}

void RunCalibrate(const CalibrateFlags& f) {
  calib::DataKind kind;
  try {
    kind = calib::DataKindByName(f.data);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--data: ") + e.what());
  }
  if (f.out.empty()) throw UsageError("--out CAL.yaml is required");
  // Every input is read and checked before the fit, and the output only written when the fit
  // is usable: a failed run leaves an existing --out untouched.
  io::CheckOutputPath(f.out, {f.in, f.rig, f.injected, f.coil_model}, "--out");
  // An identified-coils model replaces the rig's coils: G at the (refitted) sensors from it.
  const bool physical_coils = f.coil_model.empty() || IsCoilsFile(f.coil_model);
  const Rig rig = WithCoilModel(LoadRigOrDefault(f.rig), f.coil_model);
  bus::Recording rec = LoadLog(f.in, f.json);
  CheckLogForRig(&rec, rig, f.in);
  CheckDataKind(kind, rec, f.in);
  std::unique_ptr<calib::ArrayCalibration> injected;
  if (!f.injected.empty()) {
    injected = std::make_unique<calib::ArrayCalibration>(LoadCal(f.injected, rig));
  }
  calib::CalibrationRunConfig cfg;
  cfg.kind = kind;
  cfg.block_frames = f.block;
  cfg.every_blocks = f.every;
  cfg.fit_position = !f.no_position;
  cfg.fit_polynomial = !f.no_polynomial;
  if (const std::string e = cfg.Validate(); !e.empty()) throw UsageError(e);
  // The coil model: the rig's (or identified) coils move their field with the calibrated
  // sensor positions; a measured gain matrix (coil-test --save-model) cannot, and is used as is.
  std::unique_ptr<physics::CoilArrayField> coils;
  calib::CoilModelForFit coil_model;
  if (kind == calib::DataKind::kMaglev) {
    coils = std::make_unique<physics::CoilArrayField>(MakeCoils(rig));
    coil_model.coils = coils.get();
    const Eigen::MatrixXd G = ModelGainMatrix(rig, f.coil_model);
    const physics::CoilArrayField* c = coils.get();
    coil_model.gain = [physical_coils, G, c](const Rig& at) {
      return physical_coils ? physics::GainMatrix(at, *c) : G;
    };
  }
  Progress pfit("calibrate: fitting sensors", rig.num_sensors());
  std::unique_ptr<Progress> pval;
  calib::CalibrationRunProgress progress;
  progress.fit = ProgressFn(&pfit);
  progress.validate = [&](int done, int total) {
    if (!pval) {
      pfit.Finish();
      pval = std::make_unique<Progress>("calibrate: held-out validation", total);
    }
    pval->Update(done);
  };
  calib::CalibrationRunResult run;
  try {
    run = calib::RunCalibration(rig, WithTruth(rec, f.in), cfg, coil_model, f.in, progress);
  } catch (const calib::CalibrationRunFailed& e) {
    throw RunError(std::string(e.what()) + "; calibration not written");
  }
  if (pval) pval->Finish();
  calib::ArrayCalibration& cal = run.calibration;
  cal.description = fmt::format("fit from {} ({} data, {} training frames, {} held out)", f.in,
                                f.data, run.training_frames, run.held_out_frames);
  if (run.unfitted_sensors > 0) {
    std::cerr << fmt::format(
        "warning: {} of {} sensors had no valid readings and are left "
        "uncalibrated\n",
        run.unfitted_sensors, run.reports.size());
  }
  try {
    calib::SaveCalibration(cal, f.out);
  } catch (const std::runtime_error& e) {
    throw RunError(e.what());
  }
  const calib::ErrorSummary& before = run.before;
  const calib::ErrorSummary& after = run.after;
  const double rms_before = run.fit_rms_before_T, rms_after = run.fit_rms_after_T;

  json j{{"before", CalibSummaryJson(before)},
         {"after", CalibSummaryJson(after)},
         {"data", f.data},
         {"in", f.in},
         {"out", f.out},
         {"training_frames", run.training_frames},
         {"held_out_frames", run.held_out_frames},
         {"fit_residual_rms_gauss",
          {{"before", kGaussPerTesla * rms_before}, {"after", kGaussPerTesla * rms_after}}}};
  if (injected) {
    const calib::CalibrationComparison c = calib::CompareCalibrations(*injected, cal);
    const auto pair = [](double injected_v, double residual_v) {
      return json{{"injected", injected_v}, {"residual", residual_v}};
    };
    j["recovered_vs_injected_rms"] = {
        {"rotation_deg",
         pair(c.rotation_injected_rad * 180 / kPi, c.rotation_residual_rad * 180 / kPi)},
        {"position_mm", pair(kMmPerM * c.position_injected_m, kMmPerM * c.position_residual_m)},
        {"gain", pair(c.gain_injected, c.gain_residual)},
        {"offset_gauss",
         pair(kGaussPerTesla * c.offset_injected_T, kGaussPerTesla * c.offset_residual_T)}};
  }
  if (f.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << fmt::format("calibrated {} sensors from {} ({} frames, {} held out) -> {}\n",
                             rig.num_sensors(), f.in, run.training_frames, run.held_out_frames,
                             f.out);
    // A figure over no frame is "-", never 0.
    const auto mm = [](const calib::ErrorSummary& e) {
      return e.frames > e.failed ? fmt::format("{:9.4f}", kMmPerM * e.mean_position_error_m)
                                 : fmt::format("{:>9}", "-");
    };
    const auto rad = [](const calib::ErrorSummary& e) {
      return e.frames > e.failed ? fmt::format("{:9.5f}", e.mean_orientation_error_rad)
                                 : fmt::format("{:>9}", "-");
    };
    std::cout << fmt::format("                      before      after\n");
    std::cout << fmt::format("position error (mm)  {}  {}\n", mm(before), mm(after));
    std::cout << fmt::format("orientation (rad)    {}  {}\n", rad(before), rad(after));
    std::cout << fmt::format("localized frames     {:>4} of {:<3} {:>4} of {}\n",
                             before.frames - before.failed, before.frames,
                             after.frames - after.failed, after.frames);
    std::cout << fmt::format("fit residual (G)     {:9.5f}  {:9.5f}\n", kGaussPerTesla * rms_before,
                             kGaussPerTesla * rms_after);
    if (j.contains("recovered_vs_injected_rms")) {
      std::cout << "recovered vs injected (rms): " << j["recovered_vs_injected_rms"].dump() << "\n";
    }
  }
}

// ---------------------------------------------------------------------------------------------
struct ErrorFlags {
  std::string data = "optotrak", in, out = "error.csv", rig, calibration, coil_model;
  bool json = false, given = false;
};

void RunErrorReport(const ErrorFlags& f) {
  calib::DataKind kind;
  try {
    kind = calib::DataKindByName(f.data);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--data: ") + e.what());
  }
  io::CheckOutputPath(f.out, {f.in, f.rig, f.calibration, f.coil_model}, "--out");
  Rig rig = LoadRigOrDefault(f.rig);
  bus::Recording rec = LoadLog(f.in, f.json);
  CheckLogForRig(&rec, rig, f.in);
  CheckDataKind(kind, rec, f.in);
  const std::vector<sensors::RecordedSample> all = WithTruth(rec, f.in);
  std::unique_ptr<calib::ArrayCalibration> cal;
  if (!f.calibration.empty()) {
    cal = std::make_unique<calib::ArrayCalibration>(LoadCal(f.calibration, rig));
  }
  Eigen::MatrixXd G;
  if (kind == calib::DataKind::kMaglev) {
    Rig moved = rig;
    if (cal) calib::ApplyCalibration(*cal, &moved);
    G = ModelGainMatrix(moved, f.coil_model);
  }
  Progress p("error", static_cast<long>(all.size()));
  const localize::LocalizerOptions lo =
      CalibrationLocalizer(f.given ? localize::LocalizerKind::kGivenOrientation
                                   : (G.size() > 0 ? localize::LocalizerKind::kMaglev
                                                   : localize::LocalizerKind::kDipole));
  const std::vector<calib::FrameError> errors = calib::LocalizeAndCompare(
      rig, all, cal.get(), G.size() > 0 ? &G : nullptr, lo, [&](int d, int) { p.Update(d); });
  p.Finish();
  const calib::ErrorSummary s = calib::Summarize(errors);
  if (s.frames == s.failed) {
    throw RunError(fmt::format("{}: 0 of {} frames localized; no error to report ({} not written)",
                               f.in, s.frames, f.out));
  }
  try {
    calib::WriteErrorCsv(errors, f.out);
  } catch (const std::runtime_error& e) {
    throw RunError(e.what());
  }
  if (f.json) {
    json j = CalibSummaryJson(s);
    j["in"] = f.in;
    j["out"] = f.out;
    j["data"] = f.data;
    j["calibration"] = f.calibration;
    j["given_orientation"] = f.given;
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << fmt::format(
        "{} of {} frames of {} localized ({}{}{}): position error {:.4f} mm mean, {:.4f} median, {:.4f} p95, "
        "{:.4f} max; orientation {:.5f} rad; {} failed -> {}\n",
        s.frames - s.failed, s.frames, f.in, f.data, cal ? ", calibrated" : ", raw", f.given ? ", given orientation" : "",
        kMmPerM * s.mean_position_error_m, kMmPerM * s.median_position_error_m, kMmPerM * s.p95_position_error_m,
        kMmPerM * s.max_position_error_m, s.mean_orientation_error_rad, s.failed, f.out);
  }
}

// ---------------------------------------------------------------------------------------------
struct CoilTestFlags {
  std::string source, out, analyze, rig, save_model, save_coils, coil_model, trace_csv;
  int trace_sensor = 6;
  std::string trace_axis = "z";
  double gain_error = 0.03, position_error_mm = 0.5;
  std::string coil_model_error;  ///< Overrides gain/position error when given.
  int frames_per_step = 8;
  std::uint64_t seed = 1;
  bool json = false;
};

json RelJson(const calib::RelativeError& r) {
  return {{"x", r.per_axis(0)},          {"y", r.per_axis(1)}, {"z", r.per_axis(2)}, {"overall", r.overall},
          {"coil_part_overall", r.coil_part_overall}, {"samples", r.samples}};
}
json LocJson(const calib::LocalizationDuringTest& l) {
  return {{"steps", l.steps},
          {"failed", l.failed},
          {"rejected", l.rejected},
          {"mean_estimate_mm",
           {kMmPerM * l.mean_estimate_m(0), kMmPerM * l.mean_estimate_m(1),
            kMmPerM * l.mean_estimate_m(2)}},
          {"truth_mm", {kMmPerM * l.truth_m(0), kMmPerM * l.truth_m(1), kMmPerM * l.truth_m(2)}},
          {"mean_position_error_mm", kMmPerM * l.mean_position_error_m},
          {"median_position_error_mm", kMmPerM * l.median_position_error_m}};
}

void PrintAnalysis(const calib::CoilTestAnalysis& A, json* j, double true_err_phys, double true_err_emp) {
  (*j)["steps"] = {{"without_magnet", A.num_steps_without}, {"with_magnet", A.num_steps_with}};
  (*j)["relative_error"] = {
      {"physical", {{"without_magnet", RelJson(A.physical_without)}, {"with_magnet", RelJson(A.physical_with)}}},
      {"empirical", {{"without_magnet", RelJson(A.empirical_without)}, {"with_magnet", RelJson(A.empirical_with)}}}};
  (*j)["localization"] = {{"physical", LocJson(A.localize_physical)}, {"empirical", LocJson(A.localize_empirical)}};
  (*j)["limits"] = {{"frame_noise_gauss", kGaussPerTesla * A.frame_noise_T},
                    {"predicted_gain_sigma_gauss_per_A", kGaussPerTesla * A.predicted_gain_sigma_TpA},
                    {"saturated_fraction_single_steps", A.saturated_fraction},
                    {"fallback_entries", A.fallback_entries}};
  if (true_err_phys >= 0) {
    (*j)["gain_matrix_error_vs_truth"] = {{"physical", true_err_phys}, {"empirical", true_err_emp}};
  }
}

void PrintAnalysisText(const calib::CoilTestAnalysis& A, double true_err_phys, double true_err_emp) {
  std::cout << "Relative error of coil models on the pair steps (Table 4-11), sum|meas-exp|/sum|meas|:\n";
  std::cout << "                        without magnet (x / y / z / all)           with magnet (x / y / z / all)\n";
  auto row = [](const char* name, const calib::RelativeError& a, const calib::RelativeError& b) {
    std::cout << fmt::format("{:<22}  {:.2e} {:.2e} {:.2e} {:.2e}   {:.2e} {:.2e} {:.2e} {:.2e}\n", name, a.per_axis(0),
                             a.per_axis(1), a.per_axis(2), a.overall, b.per_axis(0), b.per_axis(1), b.per_axis(2),
                             b.overall);
  };
  row("physical model", A.physical_without, A.physical_with);
  row("empirical model", A.empirical_without, A.empirical_with);
  std::cout << fmt::format("(over {} axis readings of {} steps without the magnet, {} of {} steps "
                           "with it)\n", A.physical_without.samples, A.num_steps_without,
                           A.physical_with.samples, A.num_steps_with);
  std::cout << fmt::format("relative to the coil field alone: physical {:.2e}, empirical {:.2e} (target 1e-4)\n",
                           A.physical_without.coil_part_overall, A.empirical_without.coil_part_overall);
  if (true_err_phys >= 0) {
    std::cout << fmt::format("gain matrix vs the simulated truth (sum|dG|/sum|G|, unsaturated entries): physical "
                             "{:.2e}, empirical {:.2e}\n",
                             true_err_phys, true_err_emp);
  }
  std::cout << fmt::format("limits: frame noise {:.2e} G rms, predicted gain sigma {:.2e} G/A, {:.1f}% of single-step "
                           "axis readings saturated, {} entries fell back to the model\n",
                           kGaussPerTesla * A.frame_noise_T, kGaussPerTesla * A.predicted_gain_sigma_TpA,
                           100 * A.saturated_fraction, A.fallback_entries);
  std::cout
      << "Average estimate of magnet position during the pair steps (Table 4-12), the runtime's "
         "maglev localizer:\n";
  auto loc = [](const char* name, const calib::LocalizationDuringTest& l) {
    std::cout << fmt::format(
        "{:<16} estimate ({:8.3f}, {:8.3f}, {:8.3f}) mm  truth ({:.3f}, {:.3f}, {:.3f}) mm  "
        "mean error {:.3f} mm, median {:.3f} mm, {} of {} failed, {} outside "
        "the localizer's gates\n",
        name, kMmPerM * l.mean_estimate_m(0), kMmPerM * l.mean_estimate_m(1),
        kMmPerM * l.mean_estimate_m(2), kMmPerM * l.truth_m(0), kMmPerM * l.truth_m(1),
        kMmPerM * l.truth_m(2), kMmPerM * l.mean_position_error_m,
        kMmPerM * l.median_position_error_m, l.failed, l.steps, l.rejected);
  };
  loc("physical model", A.localize_physical);
  loc("empirical model", A.localize_empirical);
}

void RunCoilTest(const CoilTestFlags& f) {
  const std::vector<std::string> inputs{f.analyze, f.coil_model, f.rig};
  if (!f.save_model.empty()) io::CheckOutputPath(f.save_model, inputs, "--save-model");
  if (!f.trace_csv.empty()) io::CheckOutputPath(f.trace_csv, inputs, "--trace-csv");
  if (!f.out.empty()) io::CheckOutputPath(f.out, inputs, "--out");
  const Rig rig = LoadRigOrDefault(f.rig);
  const bool trace_axis_ok = f.trace_axis == "x" || f.trace_axis == "y" || f.trace_axis == "z";
  if (!f.trace_csv.empty() &&
      (!trace_axis_ok || f.trace_sensor < 0 || f.trace_sensor >= rig.num_sensors())) {
    throw UsageError("--trace-sensor/--trace-axis: expected a sensor index of the rig, x, y or z");
  }
  std::string log = f.analyze;
  double true_err_phys = -1, true_err_emp = -1;
  Eigen::MatrixXd true_G;
  std::vector<CoilSpec> true_coils;
  const Eigen::MatrixXd model_G = ModelGainMatrix(rig, f.coil_model);
  if (f.analyze.empty()) {
    if (f.source.empty()) throw UsageError("give --source sim|serial:PATH|usb with --out LOG, or --analyze LOG");
    if (f.out.empty()) throw UsageError("--out LOG is required with --source");
    if (f.source != "sim") {
      throw RunError("coil-test --source " + f.source +
                     ": driving real coils is not available yet (no maglev driver); use --source sim");
    }
    if (f.frames_per_step < 1 || f.frames_per_step > 1000) throw UsageError("--frames-per-step: expected 1..1000");
    CoilModelError err;
    if (!f.coil_model_error.empty()) {
      try {
        err = ParseCoilModelError(f.coil_model_error);
      } catch (const std::invalid_argument& e) {
        throw UsageError(e.what());
      }
    } else {
      err.label = "gain/position";
      err.gain_sigma = f.gain_error;
      err.centre_sigma_m = f.position_error_mm * kMPerMm;
    }
    Rig truth_rig = rig;
    truth_rig.coils = PerturbCoils(rig.coils, err, f.seed);
    true_coils = truth_rig.coils;
    true_G = physics::GainMatrix(truth_rig, physics::MakeCoilArray(truth_rig, physics::CoilModelKind::kExact));
    calib::CoilTestSimOptions o;
    o.frames_per_step = f.frames_per_step;
    o.seed = f.seed;
    // The thesis's sensors: HMC5983 at gain 7, rated range masked, post-overload offsets.
    const sensors::SensorSpec hmc = sensors::Hmc5983Gain7();
    o.range_T = hmc.range_T;
    o.overload_offset_sigma_T = hmc.overload_offset_sigma_T;
    o.set_reset_period_s = hmc.set_reset_period_s;
    io::AtomicOutput out_file(f.out, inputs, "--out");
    bus::LogWriter writer(out_file.temp_path());
    Progress p("coil-test: simulating", 2 * 2 * 17 * rig.num_coils());
    const std::vector<sensors::RecordedSample> samples =
        calib::SimulateCoilTest(rig, true_G, o, [&](int d, int) { p.Update(d); });
    p.Finish();
    bus::WriteSamples(samples, "sim coil-test", "optotrak", &writer);
    const std::size_t frames = samples.size();
    writer.Close();
    out_file.Commit();
    if (!f.json) std::cout << fmt::format("recorded the coil test ({} frames) to {}\n", frames, f.out);
    log = f.out;
  }
  bus::Recording rec = LoadLog(log, f.json);
  CheckLogForRig(&rec, rig, log);
  Progress pa("coil-test: analysing", 3);
  calib::CoilTestAnalysis A;
  try {
    // The board's sensor (and the simulated test's): the HMC5983.
    A = calib::AnalyzeCoilTest(rig, rec.samples, model_G, sensors::Hmc5983Gain7(),
                               [&](int d, int) { pa.Update(d); });
  } catch (const std::invalid_argument& e) {
    throw RunError(log + ": " + e.what());
  }
  pa.Finish();
  if (true_G.size() > 0) {
    true_err_phys = calib::GainMatrixRelativeError(model_G, true_G);
    true_err_emp = calib::GainMatrixRelativeError(A.empirical_G, true_G);
  }
  if (!f.save_model.empty()) {
    calib::SaveCoilModel(A.empirical_G, A.baseline_T, "empirical coil model from " + log, f.save_model);
  }
  // Each coil's gain, centre and tilt from the same data (a physical model of the real coils).
  json ident;
  if (!f.save_coils.empty() || true_coils.size() > 0) {
    const calib::CoilIdentification id = calib::IdentifyCoils(WithCoilModel(rig, f.coil_model), A);
    if (!f.save_coils.empty()) {
      try {
        calib::SaveIdentifiedCoils(id, "identified from the coil test " + log, f.save_coils);
      } catch (const std::runtime_error& e) {
        throw RunError(e.what());
      }
    }
    double sg = 0, sc = 0, st = 0;
    for (const auto& c : id.coils) {
      sg += c.sigma(calib::kGain) * c.sigma(calib::kGain);
      sc += c.sigma.segment<3>(calib::kCentreX_mm).squaredNorm();
      st += c.sigma.segment<2>(calib::kTilt1_mrad).squaredNorm();
    }
    const double n = std::max<double>(1.0, static_cast<double>(id.coils.size()));
    ident = {{"failed", id.failed},
             {"predicted_sigma_rms", {{"gain", std::sqrt(sg / n)},
                                      {"centre_mm", std::sqrt(sc / n)},
                                      {"tilt_mrad", std::sqrt(st / n)}}}};
    if (!true_coils.empty()) {
      const Rig idr = [&] {
        Rig r = rig;
        r.coils = id.Specs();
        return r;
      }();
      const calib::CoilParameterError e = calib::CompareCoils(id, true_coils);
      const calib::CoilParameterError e0 = calib::CompareCoils(rig.coils, true_coils);
      const auto js = [](const calib::CoilParameterError& x) {
        return json{{"gain_rms", x.gain_rms},
                    {"gain_max", x.gain_max},
                    {"centre_rms_mm", kMmPerM * x.centre_rms_m},
                    {"centre_max_mm", kMmPerM * x.centre_max_m},
                    {"tilt_rms_deg", x.tilt_rms_rad * 180 / kPi},
                    {"tilt_max_deg", x.tilt_max_rad * 180 / kPi}};
      };
      ident["error_vs_truth"] = {{"identified", js(e)}, {"nominal", js(e0)},
                                 {"within_3_sigma", e.within_3_sigma}, {"coils", e.coils}};
      ident["gain_matrix_error_vs_truth"] =
          calib::GainMatrixRelativeError(physics::GainMatrix(idr, MakeCoils(idr)), true_G);
    }
  }
  if (!f.trace_csv.empty()) {
    const int axis = f.trace_axis == "x" ? 0 : f.trace_axis == "y" ? 1 : f.trace_axis == "z" ? 2 : -1;
    if (axis < 0 || f.trace_sensor < 0 || f.trace_sensor >= rig.num_sensors()) {
      throw UsageError("--trace-sensor/--trace-axis: expected a sensor index of the rig and x, y or z");
    }
    const int col = 3 * f.trace_sensor + axis;
    io::AtomicOutput trace(f.trace_csv, inputs, "--trace-csv");
    std::FILE* out = trace.file();
    std::fprintf(out, "step,magnet,kind,coil_a,current_a_A,valid,measured_gauss,physical_gauss,empirical_gauss\n");
    for (int k = 0; k < A.trace_measured.rows(); ++k) {
      const Eigen::VectorXd& I = A.trace_currents[static_cast<std::size_t>(k)];
      int nz = 0, first = -1;
      for (int c = 0; c < I.size(); ++c) {
        if (I(c) != 0.0) {
          ++nz;
          if (first < 0) first = c;
        }
      }
      std::fprintf(out, "%d,%d,%s,%d,%.3f,%d,%.6g,%.6g,%.6g\n", k, A.trace_magnet[static_cast<std::size_t>(k)] ? 1 : 0,
                   nz == 2 ? "pair" : "single", first, first >= 0 ? I(first) : 0.0, A.trace_valid(k, col),
                   kGaussPerTesla * A.trace_measured(k, col), kGaussPerTesla * A.trace_physical(k, col),
                   kGaussPerTesla * A.trace_empirical(k, col));
    }
    trace.Commit();
  }
  if (f.json) {
    json j{{"log", log}};
    PrintAnalysis(A, &j, true_err_phys, true_err_emp);
    if (!f.save_model.empty()) j["saved_model"] = f.save_model;
    if (!ident.is_null()) j["coil_identification"] = ident;
    if (!f.save_coils.empty()) j["saved_coils"] = f.save_coils;
    std::cout << j.dump(2) << "\n";
  } else {
    PrintAnalysisText(A, true_err_phys, true_err_emp);
    if (!f.save_model.empty()) std::cout << "empirical coil model saved to " << f.save_model << "\n";
    if (!ident.is_null()) std::cout << "coil identification (gain, centre, tilt per coil): " << ident.dump() << "\n";
    if (!f.save_coils.empty()) std::cout << "identified coils saved to " << f.save_coils << "\n";
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
void RegisterRecord(CLI::App& root) {
  auto f = std::make_shared<RecordFlags>();
  CLI::App* cmd = root.add_subcommand("record", "Record a run as an LCM log (lcm-logger compatible)");
  cmd->add_option("--source", f->source,
                  "sim | serial:PATH | usb[:BUS.ADDR] | lcm[:URL] (every MAGLOC_* channel of a live bus)")
      ->capture_default_str();
  cmd->add_option("--duration", f->duration_s, "Seconds to record")
      ->capture_default_str()
      ->check(PositiveNumber(7 * 86400.0));
  cmd->add_option("--out", f->out, "Output LCM log file")->required();
  cmd->add_option("--path", f->path, "sim: optotrak (hand motion) | velmex (grid) | circle | levitate (magloc sim levitate's loop)")->capture_default_str();
  cmd->add_option("--rate", f->rate_hz, "sim: frame rate (Hz)")
      ->capture_default_str()
      ->check(PositiveNumber(5000));
  cmd->add_option("--sensor-errors", f->sensor_errors,
                  "sim: inject seeded sensor errors (offsets, ~3 deg rotations, 5% gains, cubic, ~1 mm "
                  "positions); 0 = ideal sensors. Writes LOG.injected.yaml")
      ->capture_default_str();
  cmd->add_option("--noise-gauss", f->noise_gauss, "sim: noise floor per axis, 1 sigma (G)")
      ->capture_default_str()
      ->check(NonNegativeNumber(100));
  cmd->add_option("--currents", f->currents, "sim: off | wander (slowly varying coil currents: maglev data)")
      ->capture_default_str();
  cmd->add_option("--current-amplitude", f->current_amp_A, "sim: amplitude of --currents wander (A)")
      ->capture_default_str()
      ->check(NonNegativeNumber(100));
  cmd->add_option("--localizer", f->localizer, "Also record estimates: dipole | maglev | given-orientation");
  AddSensorOption(cmd, &f->sensor, "sim --path levitate: hmc5983 | future | ideal")
      ->capture_default_str();
  AddCoilModelErrorOption(
      cmd, &f->coil_error,
      "sim with the coils on (--path levitate, --path maglev or --currents wander): the "
      "real coils vs the rig's: none | realistic | 0.001 | 0.1% (seeded by --seed)",
      "--coil-error")
      ->capture_default_str();
  cmd->add_option("--calibration", f->calibration, "Also record calibrated frames (MAGLOC_FRAME) with CAL.yaml");
  AddRigOption(cmd, &f->rig);
  AddSeedOption(cmd, &f->seed);
  AddJsonOption(cmd, &f->json);
  cmd->footer(
      "Example:\n  magloc record --source sim --path optotrak --sensor-errors 5 --duration 20 "
      "--out run.lcmlog\n"
      "Channels: MAGLOC_FRAME_RAW, MAGLOC_POSE_OPTOTRAK|VELMEX (truth), MAGLOC_CURRENTS, "
      "MAGLOC_POSE_<LOCALIZER>.\n"
      "A live recording (serial, usb, lcm) goes to a temporary file beside --out, flushed every\n"
      "second, and replaces --out only when it ends cleanly (its duration, or Ctrl-C/SIGTERM);\n"
      "a run that fails keeps what it recorded as OUT.partial; one that recorded nothing exits 1\n"
      "and leaves --out untouched.");
  cmd->callback([f] { RunRecord(*f); });
}

void RegisterReplay(CLI::App& root) {
  auto f = std::make_shared<ReplayFlags>();
  CLI::App* cmd = root.add_subcommand(
      "replay", "Replay a recorded LCM log through the runtime (replay devices, no controller)");
  cmd->add_option("log", f->log, "LCM log file")->required();
  cmd->add_option("--speed", f->speed, "Replay speed factor (1 = recorded speed)")
      ->capture_default_str()
      ->check(PositiveNumber(1e6));
  cmd->add_flag("--fast", f->fast, "As fast as possible");
  cmd->add_flag("--simulated-sensors", f->simulated,
                "Regenerate readings from the recorded poses and currents (Table 3-5 #16)");
  cmd->add_option("--noise-gauss", f->noise_gauss, "Noise of --simulated-sensors (G)")
      ->capture_default_str()
      ->check(NonNegativeNumber(100));
  cmd->add_option("--algo", f->algo, "auto | dipole | maglev | given-orientation")->capture_default_str();
  cmd->add_option("--calibration", f->calibration, "Apply this array calibration (CAL.yaml)");
  cmd->add_option("--impl", f->impl,
                  "lm: the runtime's localizers (the only one; calib was removed)")
      ->capture_default_str();
  cmd->add_option("--coil-model", f->coil_model, "Empirical coil model (from coil-test --save-model)");
  cmd->add_option("--sensor", f->sensor,
                  "Noise model the localizer weights with: auto (the log's simulated sensor, else "
                  "hmc5983) | hmc5983 | future | ideal")
      ->capture_default_str();
  cmd->add_option("--coil-model-error", f->coil_model_error,
                  "Coil-model error fraction the localizer allows for (as `demo "
                  "--coil-model-error`; at least 1e-4)")
      ->capture_default_str()
      ->check(NonNegativeNumber(1.0));
  cmd->add_option("--window-ms", f->window_ms,
                  "Conversion window of the log's frames (ms; default: the simulated sensor's "
                  "window for frames of the runtime's simulated world, else 0 = instant)")
      ->check(NonNegativeNumber(1000.0));
  cmd->add_option("--eddy-model-ms", f->eddy_model_ms,
                  "The localizer's model of the eddy lag (ms; default the rig's "
                  "sensor_board.eddy_tau_ms)")
      ->check(NonNegativeNumber(100.0));
  cmd->add_option("--lcm", f->lcm_url, "Publish frames and estimates on this LCM URL (e.g. for the viewer)");
  cmd->add_option("--out", f->out, "Record the replayed frames and estimates to this log");
  cmd->add_flag("--viewer", f->viewer, "Show the replay in `magloc viewer` (publishes on --lcm, default udpm)");
  cmd->add_flag("--as-live", f->as_live,
                "Solve only the frames the live localizer solved (the log's estimates' sample "
                "times): a busy real-time localizer skips frames, and a warm-started solve "
                "depends on the frame before it");
  AddRigOption(cmd, &f->rig);
  AddSeedOption(cmd, &f->seed);
  AddJsonOption(cmd, &f->json);
  cmd->footer("Example:\n  magloc replay run.lcmlog --fast --calibration cal.yaml --json\n"
              "A truncated or corrupt log replays its valid part and says where it stopped.");
  cmd->callback([f] { RunReplay(*f); });
}

void RegisterExport(CLI::App& root) {
  auto log = std::make_shared<std::string>();
  auto csv = std::make_shared<std::string>();
  auto json_flag = std::make_shared<bool>(false);
  CLI::App* cmd = root.add_subcommand("export", "Export an LCM log to a tidy CSV");
  cmd->add_option("log", *log, "LCM log file")->required();
  cmd->add_option("--csv", *csv, "Output CSV (one row per frame)")->required();
  AddJsonOption(cmd, json_flag.get());
  cmd->footer("Example:\n  magloc export run.lcmlog --csv run.csv\n"
              "Columns: t_s, sequence, num_valid, truth_* (mm), <localizer>_* (mm), b<s><axis>_gauss, i<c>_A.");
  cmd->callback([log, csv, json_flag] {
    io::CheckOutputPath(*csv, {*log}, "--csv");
    const bus::Recording rec = LoadLog(*log, *json_flag);
    io::AtomicOutput out(*csv, {*log}, "--csv");
    std::int64_t rows = 0;
    try {
      rows = bus::ExportCsv(rec, out.temp_path());
    } catch (const std::runtime_error& e) {
      throw RunError(e.what());
    }
    out.Commit();
    if (*json_flag) {
      std::cout << json{{"log", *log}, {"csv", *csv}, {"rows", rows}, {"log_report", ReportJson(rec.report)}}.dump(2)
                << "\n";
    } else {
      std::cout << fmt::format("wrote {} rows to {}\n", rows, *csv);
    }
  });
}

void RegisterCalibrate(CLI::App& root) {
  auto f = std::make_shared<CalibrateFlags>();
  CLI::App* cmd = root.add_subcommand("calibrate", "Calibrate the sensor array from a recording (section 4.2.1)");
  cmd->add_option("--data", f->data, "velmex | optotrak | maglev")->capture_default_str();
  cmd->add_option("--in", f->in, "LCM log with frames and ground truth")->required();
  cmd->add_option("--out", f->out, "Output calibration (YAML)")->required();
  cmd->add_option("--injected", f->injected, "Compare the fit with these injected errors (LOG.injected.yaml)");
  cmd->add_option("--coil-model", f->coil_model, "maglev data: empirical coil model instead of the physical one");
  cmd->add_option("--block", f->block, "Held-out split: frames per block")
      ->capture_default_str()
      ->check(WholeNumber(1, 1000000));
  cmd->add_option("--every", f->every, "Held-out split: every Nth block is held out")
      ->capture_default_str()
      ->check(WholeNumber(2, 1000000));
  cmd->add_flag("--no-position", f->no_position, "Do not fit sensor position offsets");
  cmd->add_flag("--no-polynomial", f->no_polynomial, "Fit only offset, gain and rotation");
  AddRigOption(cmd, &f->rig);
  AddJsonOption(cmd, &f->json);
  cmd->footer(
      "Example:\n  magloc calibrate --data optotrak --in run.lcmlog --out cal.yaml --json\n"
      "Fits per sensor a rotation and position offset, per axis an offset and a cubic (Ceres LM) on 80% of\n"
      "the frames; --json prints {\"before\": {...}, \"after\": {...}} on the held-out 20%.");
  cmd->callback([f] { RunCalibrate(*f); });
}

void RegisterError(CLI::App& root) {
  auto f = std::make_shared<ErrorFlags>();
  CLI::App* cmd = root.add_subcommand("error", "Localization error against ground truth (Table 3-5 #9-13)");
  cmd->add_option("--data", f->data, "velmex | optotrak | maglev")->capture_default_str();
  cmd->add_option("--in", f->in, "LCM log with frames and ground truth")->required();
  cmd->add_option("--calibration", f->calibration, "Apply this array calibration first");
  cmd->add_option("--coil-model", f->coil_model, "maglev data: empirical coil model");
  cmd->add_option("--out", f->out, "Per-frame errors (CSV)")->capture_default_str();
  cmd->add_flag("--given-orientation", f->given, "Position only, orientation from the tracker (Table 4-10)");
  AddRigOption(cmd, &f->rig);
  AddJsonOption(cmd, &f->json);
  cmd->footer("Example:\n  magloc error --data optotrak --in run.lcmlog --calibration cal.yaml --out error.csv --json");
  cmd->callback([f] { RunErrorReport(*f); });
}

void RegisterCoilTest(CLI::App& root) {
  auto f = std::make_shared<CoilTestFlags>();
  CLI::App* cmd = root.add_subcommand("coil-test", "Coil calibration test (section 4.2.2, Tables 4-11/4-12)");
  cmd->add_option("--source", f->source, "sim (serial:/usb need a maglev driver: not available yet)");
  cmd->add_option("--out", f->out, "Record the test to this LCM log");
  cmd->add_option("--analyze", f->analyze, "Analyse a recorded coil test");
  cmd->add_option("--gain-error", f->gain_error, "sim: coil gain error, 1 sigma (fraction)")
      ->capture_default_str()
      ->check(NonNegativeNumber(1.0));
  cmd->add_option("--coil-model-error", f->coil_model_error,
                  "sim: the coils' errors as in sim levitate (none | realistic | FRACTION); "
                  "overrides --gain-error/--position-error-mm");
  cmd->add_option("--position-error-mm", f->position_error_mm, "sim: coil position error, 1 sigma per axis (mm)")
      ->capture_default_str()
      ->check(NonNegativeNumber(100.0));
  cmd->add_option("--frames-per-step", f->frames_per_step, "sim: frames recorded after each step")
      ->capture_default_str()
      ->check(WholeNumber(1, 1000));
  cmd->add_option("--save-model", f->save_model, "Save the empirical coil model (YAML)");
  cmd->add_option("--save-coils", f->save_coils,
                  "Identify each coil's gain, centre and tilt (Ceres, with covariances) and save them "
                  "(YAML; --coil-model of sim levitate, calibrate, localize)");
  cmd->add_option("--coil-model", f->coil_model, "Use this coil model as the 'physical' one");
  cmd->add_option("--trace-csv", f->trace_csv, "Write measured/expected per step of one axis (Figure 4-10)");
  cmd->add_option("--trace-sensor", f->trace_sensor, "Sensor of --trace-csv")
      ->capture_default_str()
      ->check(WholeNumber(0, 100000));
  cmd->add_option("--trace-axis", f->trace_axis, "Axis of --trace-csv: x, y or z")->capture_default_str();
  AddRigOption(cmd, &f->rig);
  AddSeedOption(cmd, &f->seed);
  AddJsonOption(cmd, &f->json);
  cmd->footer(
      "Example:\n  magloc coil-test --source sim --out coil.lcmlog\n  magloc coil-test --analyze coil.lcmlog "
      "--save-model coils.yaml --json\n"
      "Steps each coil -0.8..+0.8 A by 0.1 A, then adjacent pairs, without and with the magnet.");
  cmd->callback([f] {
    if (!f->analyze.empty() && !f->source.empty()) throw UsageError("give either --source or --analyze, not both");
    RunCoilTest(*f);
  });
}

}  // namespace magloc::app
