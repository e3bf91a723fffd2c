// magloc replay (Table 3-5 items 14-17): a recorded log through the runtime with replay devices.
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <memory>
#include <thread>

#include <lcm/lcm-cpp.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/replay/replay.h"
#include "magloc/runtime/replay_devices.h"
#include "magloc/runtime/runtime.h"
#include "recording_app.h"

namespace magloc::app {

namespace {

using nlohmann::json;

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
    std::cerr << "note: the viewer exited with status "
              << (WIFEXITED(status) ? WEXITSTATUS(status) : -1)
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

}  // namespace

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
  cmd->add_option("--algo", f->algo, "auto | dipole | maglev | given-orientation")
      ->capture_default_str();
  cmd->add_option("--calibration", f->calibration, "Apply this array calibration (CAL.yaml)");
  cmd->add_option("--impl", f->impl,
                  "lm: the runtime's localizers (the only one; calib was removed)")
      ->capture_default_str();
  cmd->add_option("--coil-model", f->coil_model,
                  "Empirical coil model (from coil-test --save-model)");
  cmd->add_option("--sensor", f->sensor,
                  "Noise model the localizer weights with: auto (the log's simulated sensor, else "
                  "hmc5983) | hmc5983 | future | ideal")
      ->capture_default_str();
  cmd->add_option("--coil-model-error", f->coil_model_error,
                  "Coil-model error fraction the localizer allows for (as `demo "
                  "--coil-model-uncertainty`; at least 1e-4)")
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
  cmd->add_option("--lcm", f->lcm_url,
                  "Publish frames and estimates on this LCM URL (e.g. for the viewer)")
      ->check(LcmUrl());
  cmd->add_option("--out", f->out, "Record the replayed frames and estimates to this log");
  cmd->add_flag("--viewer", f->viewer,
                "Show the replay in `magloc viewer` (publishes on --lcm, default udpm)");
  cmd->add_flag("--as-live", f->as_live,
                "Solve only the frames the live localizer solved (the log's estimates' sample "
                "times): a busy real-time localizer skips frames, and a warm-started solve "
                "depends on the frame before it");
  AddRigOption(cmd, &f->rig);
  AddSeedOption(cmd, &f->seed);
  AddJsonOption(cmd, &f->json);
  cmd->footer(
      "Example:\n  magloc replay run.lcmlog --fast --calibration cal.yaml --json\n"
      "A truncated or corrupt log replays its valid part and says where it stopped.");
  cmd->callback([f] { RunReplay(*f); });
}

}  // namespace magloc::app
