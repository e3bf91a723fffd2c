// magloc sim levitate: closed-loop levitation in the simulated plant, and the levitation flags
// the other levitation commands share.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

namespace magloc::app {

using nlohmann::json;

LevitationSimConfig ConfigFromOptions(const Rig& rig, const LevitationOptions& o,
                                      std::uint64_t seed) {
  std::string warning;
  LevitationSimConfig c;
  try {
    c = sim::BuildSimConfig(rig, o, seed, &warning);
  } catch (const sim::SetupError& e) {
    throw UsageError(e.what());
  }
  if (!warning.empty()) fmt::print(stderr, "warning: {}\n", warning);
  return c;
}

std::shared_ptr<const Eigen::MatrixXd> CoilModelFromOptions(const Rig& rig,
                                                            const LevitationOptions& o,
                                                            LevitationSimConfig* cfg, bool quiet) {
  sim::CoilModelResolution r;
  try {
    r = sim::ResolveCoilModel(rig, o, cfg);
  } catch (const sim::SetupError& e) {
    throw UsageError(e.what());
  }
  if (!quiet && !r.summary.empty()) fmt::print(stderr, "{}\n", r.summary);
  return r.gain_override;
}

void AddAlternationTimingOptions(CLI::App* cmd, LevitationOptions* o) {
  AddAlternationTimingOptions(cmd, &o->alt_period_ms, &o->alt_window_ms, &o->alt_settle_ms);
}

void AddLevitationOptions(CLI::App* cmd, LevitationOptions* o) {
  cmd->add_option("--localizer", o->localizer,
                  "Pose source the controller follows: optotrak|maglev|dipole|given-orientation")
      ->check(CLI::IsMember({"optotrak", "maglev", "dipole", "given-orientation"}));
  cmd->add_option("--alongside", o->alongside,
                  "Magnetic localizers run beside it for comparison (comma list, or none)");
  AddSensorOption(cmd, &o->sensor, "Simulated magnetometers: hmc5983|future|ideal");
  AddCoilModelErrorOption(cmd, &o->coil_model_error,
                          "How the real coils differ from the model: none|realistic|FRACTION "
                          "(0.001 or 0.1%); realistic = gain 2%, centre 0.5 mm, tilt 1 deg (1 "
                          "sigma)");
  cmd->add_option("--coil-model", o->coil_model,
                  "The lab's coil model: physical (nominal rig) | calibrated[:FRAMES] (run the "
                  "coil test on the plant first, identify each coil's gain, centre and tilt: G "
                  "for the localizers and A(pose) for the controller) | empirical[:FRAMES] (the "
                  "same test, its empirical G for the localizers only) | FILE (coil-test "
                  "--save-model G or --save-coils identified coils)");
  cmd->add_option("--coil-model-uncertainty", o->coil_model_uncertainty,
                  "The lab's stated relative error of the physical coil model or a model file: "
                  "the localizers' residual gate allows for it (calibrated and empirical models "
                  "state their coil test's residual instead); never the world's "
                  "--coil-model-error")
      ->check(NumberInRange(0.0, 1.0));
  cmd->add_option("--sensor-timing", o->sensor_timing,
                  "window: a reading is the field averaged over the sensor's conversion window "
                  "(HMC5983 6 ms, future 1 ms), ready at its end; instant: sampled at the trigger")
      ->check(CLI::IsMember({"window", "instant"}));
  cmd->add_option("--eddy-ms", o->eddy_ms,
                  "Eddy-current lag of the coil field at the sensors, first order (ms; default "
                  "the rig's sensor_board.eddy_tau_ms)")
      ->check(NumberInRange(0.0, 100.0));
  cmd->add_option("--eddy-model-ms", o->eddy_model_ms,
                  "The localizers' model of the eddy lag: they subtract G x the measured currents "
                  "through this first-order lag (ms; default the rig's sensor_board.eddy_tau_ms)")
      ->check(NumberInRange(0.0, 100.0));
  cmd->add_option("--localizer-currents", o->localizer_currents,
                  "What the magnetic localizers subtract: window (G x the measured currents "
                  "averaged over the frame's window) | latest (the latest measured currents)")
      ->check(CLI::IsMember({"window", "latest"}));
  cmd->add_option("--amp-ripple-mA", o->amp_ripple_mA,
                  "Amplifier PWM ripple amplitude per coil (mA, x U(0.5, 1.5), 20 kHz, seeded)")
      ->check(NumberInRange(0.0, 1000.0));
  cmd->add_option("--amp-offset-mA", o->amp_offset_mA,
                  "Amplifier zero offset, 1 sigma per coil (mA, seeded; the lab's offset "
                  "calibration removes its field)")
      ->check(NumberInRange(0.0, 1000.0));
  cmd->add_flag("--alternation", o->alternation,
                "Coil-quiet sensing windows: currents zero for --alt-window-ms every "
                "--alt-period-ms, sensors sampled --alt-settle-ms into the window");
  AddAlternationTimingOptions(cmd, o);
  AddSetpointPathOption(cmd, &o->path, {"hold", "circle", "steps"},
                        "Setpoint path: hold|circle|steps (steps: 5 mm in x, y, z and 0.2 rad "
                        "tilt, 2 s each)");
  cmd->add_option("--estimator", o->estimator,
                  "kalman (EKF with bias states + LQR, default) | alpha-beta (the thesis's PD "
                  "with a fixed alpha-beta observer)")
      ->check(CLI::IsMember({"kalman", "alpha-beta"}));
  cmd->add_option("--measurement-inflation", o->measurement_inflation,
                  "Kalman: the localizer's covariance is trusted times this squared (a fit's "
                  "covariance knows nothing of coil-model error)")
      ->check(PositiveNumber(1e6));
  cmd->add_option("--current-change-weight", o->current_change_weight,
                  "Kalman: allocation penalty rho on |I - I_previous|^2 against |I|^2 (0 = "
                  "minimum norm)")
      ->check(NonNegativeNumber(1e6));
  cmd->add_option("--allocation-rows", o->allocation_rows,
                  "5 (force + 2 torques) | 6 (also the field along the magnet axis, "
                  "--field-along-axis-mT, default 1.0 mT)")
      ->check(CLI::IsMember({5, 6}));
  cmd->add_option("--duration", o->duration_s, "Simulated seconds")->check(PositiveNumber(86400.0));
  cmd->add_flag("--lockstep", o->lockstep,
                "As fast as possible, deterministic (default: paced to the wall clock)");
  cmd->add_option("--rate-hz", o->rate_hz, "Control rate (Hz)")->check(PositiveNumber(1e5));
  cmd->add_option("--latency-ms", o->latency_ms, "Sensor sample -> current applied (ms)")
      ->check(NonNegativeNumber(1000.0));
  cmd->add_option("--position-hz", o->position_hz, "Translation loop natural frequency (Hz)")
      ->check(PositiveNumber(1000.0));
  cmd->add_option("--direction-hz", o->direction_hz, "Tilt loop natural frequency (Hz)")
      ->check(PositiveNumber(1000.0));
  cmd->add_option("--integral-hz", o->integral_hz,
                  "Integral action on position and tilt, ki = kp 2 pi f (0 = pure PD, default)")
      ->check(NonNegativeNumber(1000.0));
  cmd->add_option("--field-along-axis-mT", o->field_along_axis_mT,
                  "Also ask the allocation for this field along the magnet axis (mT): > 0 makes "
                  "the tilt passively stable (implies --allocation-rows 6)")
      ->check(FiniteNumber());
  AddHeightOption(cmd, &o->height_mm,
                  "Height of the path centre above the coil tops (mm; workspace 20-60)");
  cmd->add_option("--supply-v", o->supply_V, "Amplifier supply voltage (V)")
      ->check(PositiveNumber(1000.0));
  cmd->add_flag("--no-realtime", o->no_realtime,
                "Real-time runs: plain threads, no SCHED_FIFO or memory locking (default: both, "
                "where permitted; a warning where not)");
  cmd->add_option("--exact-field", o->exact_field,
                  "Plant coil field from the exact evaluator instead of the table (slow)");
}

std::string StatusLine(const runtime::CycleSnapshot& s) {
  const double err_mm = s.tracking_error_m * 1e3;
  std::string line = fmt::format("t {:6.2f} s  {:<14} err {:6.3f} mm  Imax {:4.2f} A", s.t_s,
                                 control::ToString(s.control->state), err_mm,
                                 s.control->currents_A.cwiseAbs().maxCoeff());
  if (s.latest == nullptr || s.truth == nullptr) return line;
  for (const auto& [name, e] : *s.latest) {
    if (name == "optotrak") continue;
    const double le = (e.pose.position_m - s.truth->position_m).norm() * 1e3;
    line += fmt::format(
        "  {} {}", name,
        e.good() ? fmt::format("{:.2f} mm", le) : std::string(localize::ToString(e.status)));
  }
  return line;
}

LevitationResult RunWithPacing(const Rig& rig, const LevitationSimConfig& cfg,
                               const LevitationOptions& o, bool status_line,
                               runtime::Outbox* outbox, world::World::Taps taps,
                               LevitationSimConfig* resolved) {
  const bool tty = StdoutIsTerminal() || status_line;
  const auto wall0 = std::chrono::steady_clock::now();
  double last_print = -1.0;
  runtime::CycleHook observer = [&](const runtime::CycleSnapshot& s) {
    if (!o.lockstep) {
      const auto target = wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                      std::chrono::duration<double>(s.t_s));
      std::this_thread::sleep_until(target);
    }
    if (status_line && s.t_s - last_print >= 0.1) {
      last_print = s.t_s;
      if (tty && StdoutIsTerminal()) {
        std::fprintf(stdout, "\r%s\x1b[K", StatusLine(s).c_str());
        std::fflush(stdout);
      } else if (s.t_s - std::floor(s.t_s) < 0.1) {
        std::fprintf(stdout, "%s\n", StatusLine(s).c_str());
      }
    }
    return true;
  };
  LevitationSimConfig run = cfg;
  const auto gain = CoilModelFromOptions(rig, o, &run, !status_line);
  LevitationResult r =
      RunSimulated(rig, run, MakeLocalizerFactory(run.coil_model_uncertainty, gain),
                   Scheduler::kLockstep, observer, outbox, false, nullptr, std::move(taps));
  if (resolved != nullptr) *resolved = run;
  if (status_line && StdoutIsTerminal()) std::fprintf(stdout, "\n");
  return r;
}

void RegisterSimLevitate(CLI::App& sim) {
  CLI::App* cmd = sim.add_subcommand("levitate", "Closed-loop levitation in simulation");
  auto o = std::make_shared<LevitationOptions>();
  auto rig_path = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  auto seed = std::make_shared<std::uint64_t>(1);
  AddRigOption(cmd, rig_path.get());
  AddJsonOption(cmd, json_out.get());
  AddSeedOption(cmd, seed.get());
  AddLevitationOptions(cmd, o.get());
  cmd->footer(
      "The plant's coils differ from the model's by the seeded --coil-model-error; the\n"
      "controller and localizers use the model and the estimated pose only.\n"
      "Example:\n  magloc sim levitate --lockstep --path circle --duration 30 --json\n"
      "  magloc sim levitate --lockstep --localizer maglev --sensor future "
      "--coil-model-error none");
  cmd->callback([=] {
    const Rig rig = LoadRigOrDefault(*rig_path);
    LevitationSimConfig cfg = ConfigFromOptions(rig, *o, *seed);
    // The report names the coil model the run used (resolved by the run).
    LevitationResult r = RunWithPacing(rig, cfg, *o, false, nullptr, {}, &cfg);
    if (*json_out) {
      std::cout << ResultJson(cfg, r).dump(2) << "\n";
    } else {
      PrintSummary(cfg, r);
    }
    // The report is printed either way (a fall is a result to study); the status says it.
    if (!r.stable) throw RunError("levitation failed: " + r.failure);
  });
}

}  // namespace magloc::app
