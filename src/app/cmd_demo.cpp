// magloc demo: the main job, real-time levitation on the bus with the viewer beside it.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>
#include <thread>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <lcm/lcm-cpp.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/app/stop_signals.h"
#include "magloc/bus/channels.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/bus/live_log.h"
#include "magloc/bus/recording.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"
#include "magloc/runtime/recording_outbox.h"
#include "safe_exit.h"

namespace magloc::app {

using nlohmann::json;

namespace {

/// SCHED_FIFO priority of the bus publisher thread (below every runtime thread).
constexpr int kOutboxPriority = 50;

/// Starts `magloc viewer --lcm URL` as a child process (GLFW wants its own main thread).
pid_t StartViewer(const std::string& url) {
  char exe[4096];
  const ssize_t n = readlink("/proc/self/exe", exe, sizeof(exe) - 1);
  if (n <= 0) return -1;
  exe[n] = '\0';
  const pid_t pid = fork();
  if (pid == 0) {
    execl(exe, "magloc", "viewer", "--lcm", url.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

/// `demo --record`: the run's own messages, lossless (runtime::RecordingOutbox), passed on to
/// the bus (when there is one) for a viewer.
class DemoRecorder {
 public:
  DemoRecorder(runtime::LcmOutbox* bus, const std::string& path) : out_(path, bus, "--record") {}
  runtime::RecordingOutbox* outbox() { return &out_; }
  /// Ends the recording and commits the log. @throws RunError on a write error.
  void Stop() {
    try {
      out_.Stop();
    } catch (const std::exception& e) {
      throw RunError(e.what());
    }
  }
  std::int64_t events() const { return out_.events(); }

 private:
  runtime::RecordingOutbox out_;
};

/// The simulated world's truth and measured currents on the bus (what the plant bridge
/// publishes), for the viewer and recorders. `recording`: the measured currents of every plant
/// step (the history the localizers' window means come from, so `magloc replay` of the
/// recording subtracts the same currents), not one sample per frame.
template <typename Sink>
world::World::Taps WorldTaps(Sink* outbox, bool recording) {
  world::World::Taps taps;
  taps.currents_every_step = recording;
  taps.on_truth = [outbox](std::int64_t u, const control::PlantState& s) {
    outbox->Truth(s.pose, u);
  };
  taps.on_currents = [outbox](std::int64_t u, const control::CoilVector& c) {
    outbox->Measured(c, u);
  };
  return taps;
}

/// The live status line of a real-time run (about 10 Hz from the controller thread): one
/// rewritten line on a terminal, one line a second otherwise.
runtime::CycleHook RealtimeStatusHook(bool enabled) {
  if (!enabled) return nullptr;
  const bool tty = StdoutIsTerminal();
  auto last_line = std::make_shared<double>(-1.0);
  return [tty, last_line](const runtime::CycleSnapshot& s) {
    const runtime::DeadlineStats& d = *s.deadlines;
    const std::string line = fmt::format(
        "t {:5.1f} s  {:<14} tracking error {:6.3f} mm  {:5.0f} Hz  late {} skipped {} worst "
        "{:.2f} ms",
        s.t_s, control::ToString(s.control->state), s.tracking_error_m * 1e3, d.measured_rate_hz,
        d.late_cycles, d.skipped_cycles, d.worst_lateness_s * 1e3);
    if (tty) {
      std::fprintf(stdout, "\r%s\x1b[K", line.c_str());
      std::fflush(stdout);
    } else if (s.t_s - *last_line >= 1.0) {
      *last_line = s.t_s;
      std::fprintf(stdout, "%s\n", line.c_str());
      std::fflush(stdout);
    }
    return true;
  };
}

}  // namespace

void RegisterDemo(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand(
      "demo", "The main job: levitate along the circle, Optotrak in the loop, maglev beside it");
  auto o = std::make_shared<LevitationOptions>();
  o->sensor = "future";
  o->coil_model_error = "0.0001";
  // The demo's lab states its coil model that good too (the localizers' residual gate; it is the
  // lab's word, not the world's draw: issue 21); `replay`'s --coil-model-error default is the same.
  o->coil_model_uncertainty = 1e-4;
  o->duration_s = 15.0;
  // Real time on a shared machine: the 6th allocation row (1 mT along the magnet axis) makes
  // the tilt passively stable, so a cycle lost to the scheduler costs millimetres, not the
  // magnet (5 rows: tilt e-folds in 4-5 ms).
  o->allocation_rows = 6;
  auto rig_path = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  auto seed = std::make_shared<std::uint64_t>(1);
  auto lcm_url = std::make_shared<std::string>(kDefaultLcmUrl);
  auto in_process = std::make_shared<bool>(false);
  auto record_path = std::make_shared<std::string>();
  auto viewer_mode = std::make_shared<std::string>("auto");
  AddRigOption(cmd, rig_path.get());
  AddJsonOption(cmd, json_out.get());
  AddSeedOption(cmd, seed.get());
  AddLcmOption(cmd, lcm_url.get());
  AddLevitationOptions(cmd, o.get());
  cmd->add_flag("--in-process", *in_process,
                "One thread, no LCM (also the fallback when the LCM provider cannot be opened)");
  cmd->add_option("--record", *record_path,
                  "Record every bus channel (frames, poses, currents, truth, status) to this LCM "
                  "log (lcm-logger format)");
  cmd->add_option("--viewer", *viewer_mode,
                  "Open the live viewer: auto (when a display and a terminal are present), on, off")
      ->check(CLI::IsMember({"auto", "on", "off"}))
      ->capture_default_str();
  cmd->footer(
      "Real time by default: the threaded pipeline (sim, localizer and controller threads)\n"
      "over LCM, so `magloc viewer` can watch it live; --lockstep runs in-process, fast.\n"
      "Defaults: circle, 15 s, Optotrak in the loop, maglev localizer beside it on the\n"
      "'future' sensor, coil model calibrated to 0.01%, Kalman estimator + LQR with 6\n"
      "allocation rows (1 mT along the axis). Finishes by itself; needs no terminal.\n"
      "Example:\n  magloc demo\n  magloc demo --sensor hmc5983 --coil-model-error realistic "
      "--duration 10\n  magloc demo --lockstep --localizer maglev --coil-model-error none");
  cmd->callback([=] {
    const Rig rig = LoadRigOrDefault(*rig_path);
    LevitationSimConfig cfg = ConfigFromOptions(rig, *o, *seed);
    if (!*json_out) {
      fmt::print(
          "magloc demo: levitating along the {} for {:.0f} s, controller on {}, {} beside "
          "it, sensor {}, coil model error {}\n",
          o->path, o->duration_s, o->localizer,
          cfg.magnetic_localizers.empty() ? std::string("nothing")
                                          : cfg.magnetic_localizers.front(),
          o->sensor, o->coil_model_error);
      std::fflush(stdout);
    }
    bool use_pipeline = !o->lockstep && !*in_process;
    if (use_pipeline) {
      try {
        bus::LcmBus probe(*lcm_url);
      } catch (const bus::BusError& e) {
        fmt::print("  LCM unavailable ({}); running in-process\n", e.what());
        use_pipeline = false;
      }
    }
    if (!use_pipeline) {
      // One thread on the simulated clock; with --record its messages are written to the log
      // as they are made (lossless, see DemoRecorder) and still go out on the bus, paced to the
      // wall clock, for a viewer.
      std::unique_ptr<runtime::LcmOutbox> outbox;
      std::unique_ptr<DemoRecorder> recorder;
      if (!record_path->empty()) {
        if (o->lockstep) {
          throw UsageError(
              "--record: not with --lockstep (unpaced); use --in-process, or "
              "`magloc record --source sim --path levitate`");
        }
        try {
          outbox = std::make_unique<runtime::LcmOutbox>(*lcm_url, 0);
        } catch (const bus::BusError& e) {
          if (!*json_out) fmt::print("  recording without the bus ({})\n", e.what());
        }
        recorder = std::make_unique<DemoRecorder>(outbox.get(), *record_path);
      }
      const LevitationResult r = RunWithPacing(
          rig, cfg, *o, !*json_out, recorder ? recorder->outbox() : nullptr,
          recorder ? WorldTaps(recorder->outbox(), true) : world::World::Taps{}, &cfg);
      if (outbox) outbox->Close();
      if (recorder) {
        recorder->Stop();
        if (!*json_out) {
          fmt::print("  recorded {} events to {}\n", recorder->events(), *record_path);
        }
      }
      if (*json_out) {
        std::cout << ResultJson(cfg, r).dump(2) << "\n";
      } else {
        PrintSummary(cfg, r);
      }
      if (!r.stable) throw RunError("levitation failed: " + r.failure);
      return;
    }
    const bool tty = StdoutIsTerminal();
    auto outbox =
        std::make_unique<runtime::LcmOutbox>(*lcm_url, o->no_realtime ? 0 : kOutboxPriority);
    // --record: the run's own messages, every one (a recorder on udpm loses messages when the
    // machine is busy), and everything still published for the viewer.
    std::unique_ptr<DemoRecorder> recorder;
    if (!record_path->empty())
      recorder = std::make_unique<DemoRecorder>(outbox.get(), *record_path);
    runtime::Outbox* run_outbox = recorder ? static_cast<runtime::Outbox*>(recorder->outbox())
                                           : static_cast<runtime::Outbox*>(outbox.get());
    pid_t viewer = -1;
#ifdef MAGLOC_HAVE_VIEWER
    const char* display = std::getenv("DISPLAY");
    const bool have_display = display != nullptr && *display != '\0';
    if (*viewer_mode == "on" || (*viewer_mode == "auto" && have_display && tty && !*json_out)) {
      if (!have_display) throw UsageError("--viewer on: no display (DISPLAY is not set)");
      viewer = StartViewer(*lcm_url);
      std::this_thread::sleep_for(std::chrono::milliseconds(500));  // let it subscribe
    }
#endif
    const auto gain = CoilModelFromOptions(rig, *o, &cfg, *json_out);
    // SIGINT/SIGTERM end the run as a stop (the last MAGLOC_STATUS "stopped", exit 1: see
    // safe_exit.h); the coils are the simulated world's, gone with it.
    std::optional<StopSignals> signals(std::in_place);
    LevitationResult r = RunSimulated(
        rig, cfg, MakeLocalizerFactory(cfg.coil_model_uncertainty, gain), Scheduler::kRealtime,
        RealtimeStatusHook(!*json_out), run_outbox, false, &StopSignals::Flag(),
        // Recording: every plant step's measured currents (the history the localizers' window
        // means come from), not one sample per frame.
        recorder ? WorldTaps(recorder->outbox(), true) : WorldTaps(outbox.get(), false));
    signals.reset();
    const std::string stopped_by = ApplyExitRule(&r, nullptr);
    PublishFinalStatus(run_outbox, stopped_by, r, nullptr, cfg.control_source);
    if (recorder) recorder->Stop();
    outbox->Close();
    if (tty && !*json_out) std::fprintf(stdout, "\n");
    if (recorder) {
      if (!*json_out) {
        fmt::print("  recorded {} events to {}\n", recorder->events(), *record_path);
      }
    }
    if (*json_out) {
      json j = ResultJson(cfg, r);
      j["lcm_url"] = *lcm_url;
      j["stopped_by"] = stopped_by;
      std::cout << j.dump(2) << "\n";
    } else {
      fmt::print(
          "demo: {} for {:.1f} s over {}: tracking rms {:.3f} mm (max {:.3f}), "
          "{} control cycles, max |I| {:.2f} A, watchdog trips {}\n",
          r.stable ? "STABLE" : "FAILED", r.sim_time_s, *lcm_url, r.tracking_m.rms * 1e3,
          r.tracking_m.max * 1e3, r.control_cycles, r.max_abs_current_A, r.watchdog_trips);
      for (const auto& [name, st] : r.localizers) {
        fmt::print("  {:<10} localization rms {:.3f} mm, max {:.3f} mm, good {}/{}\n", name,
                   st.position_m.rms * 1e3, st.position_m.max * 1e3, st.good, st.estimates);
      }
      fmt::print("  {}\n", DeadlineLine(r));
      if (!r.realtime.warning.empty()) fmt::print("  warning: {}\n", r.realtime.warning);
      if (!r.stable) fmt::print("  failure: {}\n", r.failure);
    }
    if (viewer > 0) {
      // Table 3-5 item 20: the maglev deactivates at the end of the path, the GUI stays up.
      fmt::print("  the viewer stays open: close its window (or press q) to exit\n");
      std::fflush(stdout);
      int st = 0;
      waitpid(viewer, &st, 0);
    }
    if (!r.stable) throw RunError("levitation failed: " + r.failure);
  });
}

}  // namespace magloc::app
