// magloc record | export (thesis section 3.8.2, Table 3-5): a simulated session, a simulated
// levitation run, a live board or a live bus recorded as an LCM log; a log exported to CSV.
#include <chrono>
#include <iostream>
#include <memory>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/app/stop_signals.h"
#include "magloc/bus/live_log.h"
#include "magloc/bus/recording.h"
#include "magloc/calib/calibration.h"
#include "magloc/calib/sim_session.h"
#include "magloc/core/coil_model_error.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/hw/hardware_sensor_array.h"
#include "magloc/hw/transport.h"
#include "magloc/sim/session_recording.h"
#include "magloc/sim/sim_run.h"
#include "recording_app.h"

namespace magloc::app {

namespace {

using nlohmann::json;

// ---------------------------------------------------------------------------------------------
struct RecordFlags {
  std::string source = "sim", out, path = "optotrak", rig, localizer, calibration, currents = "off",
              coil_error = "realistic", sensor = "hmc5983";
  double duration_s = 10.0, rate_hz = 160.0, noise_gauss = 0.002, current_amp_A = 0.2;
  std::uint64_t sensor_errors = 0, seed = 1;
  bool json = false;
  std::string recover;  ///< --recover TMPFILE
};

// `--recover TMP [--out LOG]`: the temporary file of a killed recording made a log again.
void RunRecover(const RecordFlags& f) {
  const bus::RecoveredRecording r = bus::RecoverRecording(f.recover, f.out);
  if (f.json) {
    std::cout << json{{"recovered", f.recover},
                      {"out", r.path},
                      {"events", r.events},
                      {"bytes", r.bytes},
                      {"torn_bytes_cut", r.torn_bytes},
                      {"corrupt_regions", r.corrupt_regions}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << fmt::format(
        "recovered {} events ({} bytes{}{}) from {} -> {}\n", r.events, r.bytes,
        r.torn_bytes > 0 ? fmt::format("; a torn last event of {} bytes cut", r.torn_bytes)
                         : std::string(),
        r.corrupt_regions > 0
            ? fmt::format("; {} corrupt region(s) skipped on reading", r.corrupt_regions)
            : std::string(),
        f.recover, r.path);
  }
}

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
    std::cout << json{{"out", f.out},
                      {"frames", frames},
                      {"faults", faults},
                      {"source", array.Describe()}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << fmt::format("recorded {} frames from {} to {} ({} faults)\n", frames, f.source,
                             f.out, faults);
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
      for (std::size_t a = 0; a < 3; ++a)
        ok = ok && frame->valid[3 * static_cast<std::size_t>(s) + a];
      if (!ok) {
        for (std::size_t a = 0; a < 3; ++a)
          frame->valid[3 * static_cast<std::size_t>(s) + a] = false;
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
    std::cout << json{{"out", f.out},
                      {"frames", frames},
                      {"path", "levitate"},
                      {"stable", r.stable},
                      {"failure", r.failure},
                      {"saturated_axis_fraction", r.saturated_axis_fraction},
                      {"injected", injected}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << fmt::format(
        "recorded {} frames of a {} levitation run ({:.1f} s, {:.1f}% axes saturated) to {}\n",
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
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // A write error (a full disk) ends the recording at once, with its reason (Stop()).
    if (elapsed >= f.duration_s || StopSignals::Flag().load() || recorder.failed()) break;
    progress.Update(static_cast<long>(elapsed * 10));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  progress.Finish();
  if (recorder.failed()) recorder.Stop();  // throws the error; the log is kept as .partial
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
  if (!f.recover.empty()) return RunRecover(f);
  if (f.out.empty()) throw UsageError("--out LOG is required");
  io::CheckOutputPath(f.out, {f.rig, f.calibration}, "--out");
  if (f.source.rfind("lcm:", 0) == 0 || f.source == "lcm") return RunRecordLcm(f);
  if (f.source == "sim" && f.path == "levitate") return RunRecordLevitation(f);
  if (f.source.rfind("serial:", 0) == 0 || f.source.rfind("usb", 0) == 0)
    return RunRecordHardware(f);
  if (f.source != "sim")
    throw UsageError("--source: expected sim, serial:PATH or usb, got '" + f.source + "'");
  const Rig rig = LoadRigOrDefault(f.rig);
  sim::SessionRecordingConfig cfg;
  try {
    cfg.session.path = calib::SessionPathByName(f.path);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--path: ") + e.what());
  }
  cfg.session.duration_s = f.duration_s;
  cfg.session.rate_hz = f.rate_hz;
  cfg.session.seed = f.seed;
  cfg.session.noise_T = f.noise_gauss * kTeslaPerGauss;
  if (f.currents != "off" && f.currents != "wander") {
    throw UsageError("--currents: expected off or wander, got '" + f.currents + "'");
  }
  cfg.wander_currents = f.currents == "wander";
  cfg.current_amplitude_A = f.current_amp_A;
  try {
    cfg.coil_error = control::ParseCoilModelError(f.coil_error);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--coil-error: ") + e.what());
  }
  cfg.sensor_errors_seed = f.sensor_errors;
  cfg.localizer = f.localizer;
  if (const std::string e = cfg.Validate(); !e.empty()) throw UsageError(e);
  std::unique_ptr<calib::ArrayCalibration> cal;
  if (!f.calibration.empty()) {
    cal = std::make_unique<calib::ArrayCalibration>(LoadCal(f.calibration, rig));
  }
  io::AtomicOutput out_file(f.out, {f.rig, f.calibration}, "--out");
  bus::LogWriter writer(out_file.temp_path());
  const sim::SessionRecording rec = sim::RecordSession(rig, cfg, cal.get(), &writer);
  writer.Close();
  out_file.Commit();
  std::string injected;
  if (f.sensor_errors != 0) {
    injected = f.out + ".injected.yaml";
    calib::SaveCalibration(rec.injected, injected);
  }
  if (f.json) {
    json j{{"out", f.out},
           {"frames", rec.frames},
           {"events", rec.events},
           {"path", calib::ToString(cfg.session.path)},
           {"tracker", rec.tracker},
           {"seed", f.seed},
           {"sensor_errors_seed", f.sensor_errors},
           {"injected", injected}};
    if (!f.localizer.empty()) {
      j["estimates"] = {
          {"localizer", f.localizer}, {"converged", rec.converged}, {"accepted", rec.accepted}};
    }
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << fmt::format(
        "recorded {} simulated frames ({} path, {} truth, {:.1f} s at {} Hz) to {}\n", rec.frames,
        calib::ToString(cfg.session.path), rec.tracker, f.duration_s, f.rate_hz, f.out);
    if (!injected.empty())
      std::cout << "injected sensor errors (seed " << f.sensor_errors << "): " << injected << "\n";
  }
}

}  // namespace

void RegisterRecord(CLI::App& root) {
  auto f = std::make_shared<RecordFlags>();
  CLI::App* cmd =
      root.add_subcommand("record", "Record a run as an LCM log (lcm-logger compatible)");
  cmd->add_option(
         "--source", f->source,
         "sim | serial:PATH | usb[:BUS.ADDR] | lcm[:URL] (every MAGLOC_* channel of a live bus)")
      ->capture_default_str();
  cmd->add_option("--duration", f->duration_s, "Seconds to record")
      ->capture_default_str()
      ->check(PositiveNumber(7 * 86400.0));
  cmd->add_option("--out", f->out, "Output LCM log file (required but with --recover)");
  cmd->add_option("--recover", f->recover,
                  "Make the temporary file of a killed recording (NAME.tmp-XXXXXX) a log again: "
                  "checked, a torn last event cut, renamed to NAME (or --out)");
  cmd->add_option("--path", f->path,
                  "sim: optotrak (hand motion) | velmex (grid) | circle | levitate (magloc sim "
                  "levitate's loop)")
      ->capture_default_str();
  cmd->add_option("--rate", f->rate_hz, "sim: frame rate (Hz)")
      ->capture_default_str()
      ->check(PositiveNumber(5000));
  cmd->add_option(
         "--sensor-errors", f->sensor_errors,
         "sim: inject seeded sensor errors (offsets, ~3 deg rotations, 5% gains, cubic, ~1 mm "
         "positions); 0 = ideal sensors. Writes LOG.injected.yaml")
      ->capture_default_str();
  cmd->add_option("--noise-gauss", f->noise_gauss, "sim: noise floor per axis, 1 sigma (G)")
      ->capture_default_str()
      ->check(NonNegativeNumber(100));
  cmd->add_option("--currents", f->currents,
                  "sim: off | wander (slowly varying coil currents: maglev data)")
      ->capture_default_str();
  cmd->add_option("--current-amplitude", f->current_amp_A,
                  "sim: amplitude of --currents wander (A)")
      ->capture_default_str()
      ->check(NonNegativeNumber(100));
  cmd->add_option("--localizer", f->localizer,
                  "Also record estimates: dipole | maglev | given-orientation");
  AddSensorOption(cmd, &f->sensor, "sim --path levitate: hmc5983 | future | ideal")
      ->capture_default_str();
  AddCoilModelErrorOption(
      cmd, &f->coil_error,
      "sim with the coils on (--path levitate, --path maglev or --currents wander): the "
      "real coils vs the rig's: none | realistic | 0.001 | 0.1% (seeded by --seed)",
      "--coil-error")
      ->capture_default_str();
  cmd->add_option("--calibration", f->calibration,
                  "Also record calibrated frames (MAGLOC_FRAME) with CAL.yaml");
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

void RegisterExport(CLI::App& root) {
  auto log = std::make_shared<std::string>();
  auto csv = std::make_shared<std::string>();
  auto json_flag = std::make_shared<bool>(false);
  CLI::App* cmd = root.add_subcommand("export", "Export an LCM log to a tidy CSV");
  cmd->add_option("log", *log, "LCM log file")->required();
  cmd->add_option("--csv", *csv, "Output CSV (one row per frame)")->required();
  AddJsonOption(cmd, json_flag.get());
  cmd->footer(
      "Example:\n  magloc export run.lcmlog --csv run.csv\n"
      "Columns: t_s, sequence, num_valid, truth_* (mm), <localizer>_* (mm), b<s><axis>_gauss, "
      "i<c>_A.");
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
      std::cout << json{{"log", *log},
                        {"csv", *csv},
                        {"rows", rows},
                        {"log_report", ReportJson(rec.report)}}
                       .dump(2)
                << "\n";
    } else {
      std::cout << fmt::format("wrote {} rows to {}\n", rows, *csv);
    }
  });
}

}  // namespace magloc::app
