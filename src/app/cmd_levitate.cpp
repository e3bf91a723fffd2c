// magloc sim levitate / sim study / bench control / demo: the levitation loop.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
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
#include "magloc/bus/channels.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/bus/live_log.h"
#include "magloc/bus/recording.h"
#include "magloc/calib/coil_identification.h"
#include "magloc/calib/coil_test.h"
#include "magloc/core/coil_model_error.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/runtime/recording_outbox.h"
#include "magloc/sensors/sensor_spec.h"
#include "magloc/sim/alternation_timing.h"
#include "magloc/sim/in_place_coil_test.h"
#include "magloc/sim/study.h"

namespace magloc::app {

using nlohmann::json;

namespace {
/// SCHED_FIFO priority of the bus publisher thread (below every runtime thread).
constexpr int kOutboxPriority = 50;
}  // namespace

LocalizerFactory MakeLocalizerFactory(
    double coil_model_error_fraction, std::shared_ptr<const Eigen::MatrixXd> gain_override) {
  return [coil_model_error_fraction, gain_override](
             const std::string& name, const Rig& rig, const sensors::SensorSpec& sensor,
             const Eigen::MatrixXd& gain) -> std::unique_ptr<localize::Localizer> {
    const localize::LocalizerOptions o = localize::RuntimeLocalizerOptions(
        localize::LocalizerKindByName(name), sensor, coil_model_error_fraction);
    if (o.kind == localize::LocalizerKind::kDipole) return localize::MakeLocalizer(rig, o);
    return localize::MakeLocalizer(rig, o, gain_override ? *gain_override : gain);
  };
}

namespace {

/// FRAMES of "calibrated[:FRAMES]" / "empirical[:FRAMES]" (default 32).
int CoilTestFrames(const std::string& spec, std::size_t prefix) {
  if (spec.size() <= prefix) return 32;
  if (spec[prefix] != ':') {
    throw UsageError("--coil-model: expected " + spec.substr(0, prefix) + "[:FRAMES]");
  }
  long long n = 0;
  std::string why;
  if (!validate::ParseInteger(spec.substr(prefix + 1), 1, 1024, &n, &why)) {
    throw UsageError("--coil-model " + spec.substr(0, prefix) + ":FRAMES: " + why);
  }
  return static_cast<int>(n);
}

}  // namespace

std::shared_ptr<const Eigen::MatrixXd> ResolveCoilModel(const Rig& rig, const LevitationOptions& o,
                                                        LevitationSimConfig* cfg, bool quiet) {
  cfg->model_coils.clear();
  cfg->coil_model_label = "nominal coils";
  cfg->coil_model_uncertainty = o.coil_model_uncertainty;
  if (o.coil_model.empty() || o.coil_model == "physical") return nullptr;
  const bool identify = o.coil_model.rfind("calibrated", 0) == 0;
  const bool empirical = o.coil_model.rfind("empirical", 0) == 0;
  if (!identify && !empirical) {
    try {
      if (calib::IsIdentifiedCoilsFile(o.coil_model)) {
        cfg->model_coils = calib::LoadIdentifiedCoils(o.coil_model, rig);
        cfg->coil_model_label = "identified coils (" + o.coil_model + ")";
        return nullptr;
      }
      cfg->coil_model_label = "empirical G (" + o.coil_model + ")";
      auto G = std::make_shared<Eigen::MatrixXd>(calib::LoadCoilModel(o.coil_model));
      if (G->rows() != rig.num_axes() || G->cols() != rig.num_coils()) {
        throw UsageError(fmt::format("--coil-model {}: a {}x{} model for a rig of {}x{}",
                                     o.coil_model, G->rows(), G->cols(), rig.num_axes(),
                                     rig.num_coils()));
      }
      return G;
    } catch (const UsageError&) {
      throw;
    } catch (const std::exception& e) {
      throw UsageError(std::string("--coil-model: ") + e.what());
    }
  }
  sim::InPlaceCoilTestConfig t;
  t.frames_per_step = CoilTestFrames(o.coil_model, identify ? 10 : 9);
  t.empirical = empirical;
  t.sensor = cfg->sensor;
  t.coil_error = cfg->coil_error;
  t.seed = cfg->seed;
  t.plant_field = cfg->plant_field;
  t.model_field = cfg->model_field;
  sim::InPlaceCoilTestResult r;
  try {
    r = sim::RunInPlaceCoilTest(rig, t);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--coil-model: ") + e.what());
  }
  if (empirical) {
    cfg->coil_model_label = "empirical G (in-place coil test)";
    cfg->coil_model_uncertainty = r.empirical_noise;
    if (!quiet) {
      fmt::print(stderr,
                 "coil model: in-place coil test ({} frames/step, {} sensor): empirical G "
                 "off the plant by {:.2e} (physical model {:.2e})\n",
                 t.frames_per_step, cfg->sensor, r.empirical_G_error, r.physical_G_error);
    }
    return r.empirical_G;
  }
  cfg->model_coils = r.identified_coils;
  cfg->coil_model_label = "identified coils (in-place coil test)";
  cfg->coil_model_uncertainty = r.identified_residual;
  if (!quiet) {
    const calib::CoilParameterError& e = r.identified_vs_plant;
    const calib::CoilParameterError& e0 = r.nominal_vs_plant;
    fmt::print(stderr,
               "coil model: in-place coil test ({} frames/step, {} sensor), coils identified "
               "({} failed): gain rms {:.2e} (nominal {:.2e}), centre rms {:.3f} mm ({:.3f}), "
               "tilt rms {:.3f} deg ({:.3f}); {}/{} within 3 sigma; G off the plant by {:.2e} "
               "(empirical {:.2e}, physical {:.2e})\n",
               t.frames_per_step, cfg->sensor, r.failed_coils, e.gain_rms, e0.gain_rms,
               e.centre_rms_m * 1e3, e0.centre_rms_m * 1e3, e.tilt_rms_rad * 180 / kPi,
               e0.tilt_rms_rad * 180 / kPi, e.within_3_sigma, e.coils, r.identified_G_error,
               r.empirical_G_error, r.physical_G_error);
  }
  return nullptr;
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
  cmd->add_option("--duration", o->duration_s, "Simulated seconds")
      ->check(PositiveNumber(86400.0));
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

LevitationSimConfig BuildSimConfig(const Rig& rig, const LevitationOptions& o,
                                   std::uint64_t seed) {
  LevitationSimConfig c;
  c.control_source = o.localizer;
  c.magnetic_localizers.clear();
  if (o.alongside != "none" && !o.alongside.empty()) {
    std::string s = o.alongside;
    std::size_t start = 0;
    while (start <= s.size()) {
      const std::size_t comma = s.find(',', start);
      const std::string name = s.substr(start, comma == std::string::npos ? std::string::npos
                                                                          : comma - start);
      if (!name.empty()) {
        try {
          localize::LocalizerKindByName(name);
        } catch (const std::exception& e) {
          throw UsageError(std::string("--alongside: ") + e.what());
        }
        if (name != o.localizer) c.magnetic_localizers.push_back(name);
      }
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
  }
  c.sensor = o.sensor;
  try {
    c.coil_error = ParseCoilModelError(o.coil_model_error);
  } catch (const std::exception& e) {
    throw UsageError(e.what());
  }
  c.seed = seed;
  c.duration_s = o.duration_s;
  c.controller.rate_hz = o.rate_hz;
  c.controller.position_natural_hz = o.position_hz;
  c.controller.direction_natural_hz = o.direction_hz;
  c.controller.position_integral_hz = o.integral_hz;
  int rows = o.allocation_rows;
  if (rows == 0) rows = std::isnan(o.field_along_axis_mT) ? 5 : 6;
  if (rows == 5 && !std::isnan(o.field_along_axis_mT)) {
    throw UsageError("--field-along-axis-mT: needs --allocation-rows 6");
  }
  c.controller.field_along_axis_T =
      rows == 6 ? (std::isnan(o.field_along_axis_mT) ? 1.0 : o.field_along_axis_mT) * 1e-3
                : std::numeric_limits<double>::quiet_NaN();
  c.controller.estimator_config.measurement_inflation = o.measurement_inflation;
  c.controller.current_change_weight = o.current_change_weight;
  try {
    c.controller.estimator = control::ParseEstimatorKind(o.estimator);
  } catch (const std::exception& e) {
    throw UsageError(std::string("--estimator: ") + e.what());
  }
  c.controller.direction_integral_hz = o.integral_hz;
  c.amplifier.latency_s = o.latency_ms * 1e-3;
  c.amplifier.supply_V = o.supply_V;
  c.eddy_tau_s = std::isnan(o.eddy_ms) ? rig.eddy_tau_s : o.eddy_ms * 1e-3;
  c.eddy_model_tau_s = std::isnan(o.eddy_model_ms) ? rig.eddy_tau_s : o.eddy_model_ms * 1e-3;
  c.coil_model_uncertainty = o.coil_model_uncertainty;
  sensors::SensorSpec spec;
  try {
    spec = sensors::SensorSpecByName(o.sensor);
  } catch (const std::exception& e) {
    throw UsageError(std::string("--sensor: ") + e.what());
  }
  c.controller.alternation.enabled = o.alternation;
  if (o.alternation) {
    // Defaults from the sensor's conversion window and the amplifier; given flags override.
    // The lab's eddy lag (--eddy-model-ms), not the world's: the lab sets its timing from
    // what it believes (issue 21).
    const Eigen::MatrixXd G = physics::GainMatrix(rig, physics::MakeCoilArray(rig, c.model_field));
    const sim::AlternationTiming t = sim::DeriveAlternationTiming(
        rig, spec, c.amplifier, G.size() > 0 ? G.cwiseAbs().maxCoeff() : 0.0, c.eddy_model_tau_s,
        o.rate_hz, o.alt_period_ms * 1e-3);
    control::AlternationConfig& a = c.controller.alternation;
    a.settle_s = std::isnan(o.alt_settle_ms) ? t.settle_s : o.alt_settle_ms * 1e-3;
    a.window_s = std::isnan(o.alt_window_ms) ? a.settle_s + spec.conversion_window_s
                                             : o.alt_window_ms * 1e-3;
    if (std::isnan(o.alt_period_ms)) {
      a.period_s = t.period_s;
      if (!std::isnan(o.alt_window_ms) || !std::isnan(o.alt_settle_ms)) {
        // A window the user gave: the default period's duty rule applies to it.
        const double cycle = 1.0 / o.rate_hz;
        a.period_s =
            std::max(t.period_s,
                     std::ceil(a.window_s / (1.0 - sim::kDefaultDutyFloor) / cycle - 1e-9) * cycle);
      }
    } else {
      a.period_s = o.alt_period_ms * 1e-3;
    }
    if (a.window_s + 1e-12 < spec.conversion_window_s) {
      throw UsageError(fmt::format(
          "--alt-window-ms: a {:.2f} ms quiet window cannot hold the {} sensor's {:.2f} ms "
          "conversion at all",
          a.window_s * 1e3, spec.name, spec.conversion_window_s * 1e3));
    }
    if (const std::string p = sim::AlternationConversionProblem(a, spec); !p.empty()) {
      fmt::print(stderr, "warning: alternation: {}\n", p);
    }
  }
  if (const std::string e = c.controller.Validate(); !e.empty()) throw UsageError(e);
  // The LQR's actuation delay: the latency plus the current loop's time constant L / (R + K).
  if (rig.num_coils() > 0) {
    const CoilSpec& coil = rig.coils.front();
    c.controller.actuation_delay_s =
        c.amplifier.latency_s + control::WheelerInductance_H(coil) /
                                    (coil.resistance_ohm + c.amplifier.loop_gain_ohm);
  }
  c.plant_field = o.exact_field ? physics::CoilModelKind::kExact : physics::CoilModelKind::kTable;
  c.realtime.enabled = !o.no_realtime;
  c.sensor_timing = sensors::SensorTimingByName(o.sensor_timing);
  c.localizer_latest_currents = o.localizer_currents == "latest";
  c.amplifier_errors.ripple_A = o.amp_ripple_mA * 1e-3;
  c.amplifier_errors.zero_offset_sigma_A = o.amp_offset_mA * 1e-3;
  c.path.kind = control::ParsePathKind(o.path);
  c.path.centre_m = Eigen::Vector3d(0.0, 0.0, rig.coil_top_z_m() + o.height_mm * 1e-3);
  return c;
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
    line += fmt::format("  {} {}", name,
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
  const auto gain = ResolveCoilModel(rig, o, &run, !status_line);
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
    LevitationSimConfig cfg = BuildSimConfig(rig, *o, *seed);
    // The JSON names the coil model the run used (resolved by the run).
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

namespace magloc::app {

namespace {

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1.0 - f) + v[i + 1] * f : v[i];
}

}  // namespace

namespace {

/// A study cell's levitation options: the grid's settings and the cell's axes.
LevitationOptions StudyCellOptions(const sim::StudyGrid& g, const sim::StudyCell& cell) {
  LevitationOptions c;
  c.localizer = g.localizer;
  c.alongside = "none";
  c.lockstep = true;
  c.duration_s = g.duration_s;
  c.path = g.path;
  c.alt_period_ms = g.alt_period_ms;
  c.alt_window_ms = g.alt_window_ms;
  c.alt_settle_ms = g.alt_settle_ms;
  c.sensor = cell.sensor;
  c.coil_model_error = cell.error;
  c.coil_model = cell.coil_model;
  c.alternation = cell.alternation;
  c.allocation_rows = cell.allocation_rows;
  c.field_along_axis_mT =
      cell.allocation_rows == 6 ? g.field_along_axis_mT : std::numeric_limits<double>::quiet_NaN();
  c.estimator = cell.estimator;
  c.height_mm = cell.height_mm;
  return c;
}

/// One study cell: its levitation options (the grid's settings + the cell's axes), run
/// lockstep on magnetic localization alone, scored from the start (a fall takes ~30 ms).
json RunStudyCell(const Rig& rig, const sim::StudyGrid& g, const sim::StudyCell& cell) {
  const LevitationOptions c = StudyCellOptions(g, cell);
  LevitationSimConfig cfg = BuildSimConfig(rig, c, g.seed);
  cfg.score_after_s = 0.0;
  const auto gain = ResolveCoilModel(rig, c, &cfg, /*quiet=*/true);
  const LevitationResult r = RunSimulated(
      rig, cfg, MakeLocalizerFactory(cfg.coil_model_uncertainty, gain), Scheduler::kLockstep);
  return ResultJson(cfg, r);
}

void PrintStudy(const json& doc, bool as_json) {
  if (as_json) {
    std::cout << doc.dump(2) << "\n";
    return;
  }
  fmt::print("magnetic localization alone ({}), path {}, {:g} s per cell, seed {}{}\n",
             doc.value("localizer", ""), doc.value("path", ""), doc.value("duration_s", 0.0),
             doc.value("seed", std::uint64_t{0}),
             doc.contains("shard")
                 ? fmt::format(", shard {}/{} ({} cells)", doc["shard"].value("index", 0),
                               doc["shard"].value("count", 1), doc["cells"].size())
                 : std::string());
  for (const auto& l : sim::StudyTable(doc)) fmt::print("{}\n", l);
}

}  // namespace

void RegisterSimStudy(CLI::App& sim) {
  CLI::App* cmd = sim.add_subcommand(
      "study",
      "Grid: sensor x coil-model error x coil model x alternation x allocation rows x "
      "estimator x height, magnetic localization alone; shards and their merge");
  auto g = std::make_shared<sim::StudyGrid>();
  auto rig_path = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  auto lists = std::make_shared<sim::StudyAxisLists>();
  auto shard_text = std::make_shared<std::string>("0/1");
  auto out_path = std::make_shared<std::string>();
  auto merge_paths = std::make_shared<std::vector<std::string>>();
  AddRigOption(cmd, rig_path.get());
  AddJsonOption(cmd, json_out.get());
  std::vector<CLI::Option*> grid_flags;
  grid_flags.push_back(AddSeedOption(cmd, &g->seed));
  grid_flags.push_back(
      cmd->add_option("--localizer", g->localizer, "Magnetic localizer in the loop")
          ->check(CLI::IsMember({"maglev", "dipole", "given-orientation"})));
  grid_flags.push_back(cmd->add_option("--sensors", lists->sensors,
                                       "Sensor axis (comma list: hmc5983, future, ideal)")
                           ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--errors", lists->errors,
                                       "Coil-model-error axis (comma list: none, realistic, "
                                       "FRACTION)")
                           ->capture_default_str());
  grid_flags.push_back(
      cmd->add_option("--coil-models", lists->coil_models,
                      "Coil-model axis: physical (nominal) and/or calibrated[:FRAMES] (in-place "
                      "coil test first; comma list)")
          ->capture_default_str());
  grid_flags.push_back(
      cmd->add_option("--alternation", lists->alternation, "Alternation axis (comma list: off, on)")
          ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--allocation-rows", lists->allocation_rows,
                                       "Allocation-rows axis (comma list: 5, 6)")
                           ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--estimators", lists->estimators,
                                       "Estimator axis (comma list: alpha-beta, kalman)")
                           ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--heights-mm", lists->heights_mm,
                                       "Height axis, above the coil tops (comma list, mm)")
                           ->capture_default_str());
  grid_flags.push_back(
      AddSetpointPathOption(cmd, &g->path, {"hold", "circle", "steps"}, "hold|circle|steps")
          ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--duration", g->duration_s, "Simulated seconds per cell")
                           ->check(PositiveNumber(86400.0))
                           ->capture_default_str());
  for (CLI::Option* alt :
       AddAlternationTimingOptions(cmd, &g->alt_period_ms, &g->alt_window_ms, &g->alt_settle_ms)) {
    grid_flags.push_back(alt);
  }
  grid_flags.push_back(cmd->add_option("--field-along-axis-mT", g->field_along_axis_mT,
                                       "6-row cells: field along the magnet axis (mT; default "
                                       "1.0)")
                           ->check(FiniteNumber()));
  CLI::Option* shard_opt = cmd->add_option(
      "--shard", *shard_text,
      "Run only shard I of N: the cells k with k mod N == I (e.g. 0/4); write it with --out");
  cmd->add_option("--out", *out_path,
                  "Also write the study document (JSON; a part file with --shard) here");
  cmd->add_option(
      "--merge", *merge_paths,
      "Merge part files (all N shards of one grid) and print what the unsharded run prints");
  cmd->footer(
      "Every cell: lockstep, the controller following the magnetic localizer alone (no\n"
      "Optotrak), seeded, scored from the start. A cell is stable if the magnet never left the\n"
      "10 mm / 0.5 rad envelope for the whole duration. Columns: est Hz = localizer estimates\n"
      "per simulated second; mode/s = the fastest open-loop mode of the LQR's model (Kalman\n"
      "cells); hover A = the largest hover current (limit 4 A).\n"
      "Example:\n  magloc sim study --duration 5 --json\n"
      "  for i in 0 1 2 3; do magloc sim study --shard $i/4 --out part$i.json; done\n"
      "  magloc sim study --merge part*.json");
  cmd->callback([=] {
    if (!merge_paths->empty()) {
      if (shard_opt->count() > 0) throw UsageError("--merge: not with --shard");
      for (CLI::Option* f : grid_flags) {
        if (f->count() > 0) {
          throw UsageError("--merge: the grid comes from the part files; drop " + f->get_name());
        }
      }
      std::vector<json> parts;
      for (const std::string& path : *merge_paths) {
        std::string text;
        try {
          text = io::ReadSmallFile(path, 256u << 20);
        } catch (const io::FileError& e) {
          throw UsageError(std::string("--merge: ") + e.what());
        }
        json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
        if (j.is_discarded()) throw UsageError("--merge: " + path + ": not JSON");
        parts.push_back(std::move(j));
      }
      json doc;
      try {
        doc = sim::MergeStudyParts(parts, *merge_paths);
      } catch (const sim::StudyError& e) {
        throw UsageError(e.what());
      }
      if (!out_path->empty())
        io::WriteFileAtomic(*out_path, doc.dump(2) + "\n", *merge_paths, "--out");
      PrintStudy(doc, *json_out);
      return;
    }
    try {
      sim::SetAxes(*lists, g.get());
    } catch (const sim::StudyError& e) {
      throw UsageError(e.what());
    }
    for (const auto& m : g->coil_models) {
      if (m != "physical") CoilTestFrames(m, 10);
    }
    if (const std::string e = g->Validate(); !e.empty()) throw UsageError(e);
    sim::Shard shard;
    try {
      shard = sim::ParseShard(*shard_text);
    } catch (const sim::StudyError& e) {
      throw UsageError(e.what());
    }
    if (!out_path->empty()) io::CheckOutputPath(*out_path, {}, "--out");
    const Rig rig = LoadRigOrDefault(*rig_path);
    // Every cell's flags are checked before the first one runs (a bad one fails in seconds).
    for (const sim::StudyCell& cell : sim::CellsOfShard(sim::ExpandGrid(*g), shard)) {
      BuildSimConfig(rig, StudyCellOptions(*g, cell), g->seed);
    }
    Progress progress("study",
                      static_cast<long>(sim::CellsOfShard(sim::ExpandGrid(*g), shard).size()));
    const json doc = sim::RunStudy(
        *g, shard,
        [&rig](const sim::StudyGrid& grid, const sim::StudyCell& cell) {
          return RunStudyCell(rig, grid, cell);
        },
        [&progress](std::size_t done, std::size_t) { progress.Update(static_cast<long>(done)); });
    progress.Finish();
    if (!out_path->empty()) io::WriteFileAtomic(*out_path, doc.dump(2) + "\n", {}, "--out");
    PrintStudy(doc, *json_out);
  });
}

void RegisterBenchControl(CLI::App& bench) {
  CLI::App* cmd = bench.add_subcommand(
      "control", "Control-cycle compute (localize + estimator + LQR + allocate) and lockstep speed");
  auto rig_path = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  auto duration = std::make_shared<double>(10.0);
  AddRigOption(cmd, rig_path.get());
  AddJsonOption(cmd, json_out.get());
  cmd->add_option("--duration", *duration, "Simulated seconds of each run")
      ->check(PositiveNumber(86400.0));
  cmd->footer(
      "cycle_us: per control cycle, the magnetic localizer's solve (maglev, future sensor, no\n"
      "coil-model error, in the loop) + the controller, p50/p99 over the run; control_us: the\n"
      "controller alone (estimator + LQR + allocation, the default Kalman design).\n"
      "realtime_factor: lockstep speed of the Done-when run (Optotrak in the loop, realistic\n"
      "coil-model error, circle), simulated seconds per wall second.\n"
      "Example:\n  magloc bench control --json");
  cmd->callback([=] {
    const Rig rig = LoadRigOrDefault(*rig_path);
    LevitationOptions a;
    a.localizer = "maglev";
    a.alongside = "none";
    a.sensor = "future";
    a.coil_model_error = "none";
    a.lockstep = true;
    a.duration_s = *duration;
    const LevitationSimConfig ca = BuildSimConfig(rig, a, 1);
    const LevitationResult ra = RunSimulated(rig, ca, MakeLocalizerFactory(0.0),
                                             Scheduler::kLockstep, nullptr, nullptr,
                                             /*record_cycle_times=*/true);
    std::vector<double> us;
    us.reserve(ra.cycle_compute_s.size());
    for (double s : ra.cycle_compute_s) us.push_back(s * 1e6);
    std::vector<double> ctrl_us;
    ctrl_us.reserve(ra.control_compute_s.size());
    for (double s : ra.control_compute_s) ctrl_us.push_back(s * 1e6);
    LevitationOptions b;
    b.alongside = "none";
    b.lockstep = true;
    b.duration_s = *duration;
    const LevitationSimConfig cb = BuildSimConfig(rig, b, 1);
    const LevitationResult rb =
        RunSimulated(rig, cb, MakeLocalizerFactory(0.02), Scheduler::kLockstep);
    const json j = {{"cycle_us", {{"p50", Percentile(us, 0.5)}, {"p99", Percentile(us, 0.99)},
                                  {"max", us.empty() ? 0.0 : *std::max_element(us.begin(), us.end())},
                                  {"cycles", us.size()}}},
                    {"control_us", {{"p50", Percentile(ctrl_us, 0.5)},
                                    {"p99", Percentile(ctrl_us, 0.99)},
                                    {"max", ctrl_us.empty() ? 0.0
                                                            : *std::max_element(ctrl_us.begin(),
                                                                                ctrl_us.end())}}},
                    {"estimator", control::ToString(ca.controller.estimator)},
                    {"realtime_factor", rb.realtime_factor},
                    {"cycle_run_stable", ra.stable},
                    {"realtime_run_stable", rb.stable}};
    if (*json_out) {
      std::cout << j.dump(2) << "\n";
    } else {
      fmt::print("control cycle (maglev solve + estimator + LQR + allocate): p50 {:.1f} us, p99 "
                 "{:.1f} us over {} cycles\ncontrol alone ({}): p50 {:.1f} us, p99 {:.1f} us\n"
                 "lockstep (Optotrak, realistic, circle): {:.1f}x real time\n",
                 Percentile(us, 0.5), Percentile(us, 0.99), us.size(),
                 control::ToString(ca.controller.estimator), Percentile(ctrl_us, 0.5),
                 Percentile(ctrl_us, 0.99), rb.realtime_factor);
    }
  });
}

namespace {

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
        s.t_s, control::ToString(s.control->state), s.tracking_error_m * 1e3,
        d.measured_rate_hz, d.late_cycles, d.skipped_cycles, d.worst_lateness_s * 1e3);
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
    LevitationSimConfig cfg = BuildSimConfig(rig, *o, *seed);
    if (!*json_out) {
      fmt::print("magloc demo: levitating along the {} for {:.0f} s, controller on {}, {} beside "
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
          throw UsageError("--record: not with --lockstep (unpaced); use --in-process, or "
                           "`magloc record --source sim --path levitate`");
        }
        try {
          outbox = std::make_unique<runtime::LcmOutbox>(*lcm_url, 0);
        } catch (const bus::BusError& e) {
          if (!*json_out) fmt::print("  recording without the bus ({})\n", e.what());
        }
        recorder = std::make_unique<DemoRecorder>(outbox.get(), *record_path);
      }
      const LevitationResult r =
          RunWithPacing(rig, cfg, *o, !*json_out, recorder ? recorder->outbox() : nullptr,
                        recorder ? WorldTaps(recorder->outbox(), true) : world::World::Taps{},
                        &cfg);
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
    auto outbox = std::make_unique<runtime::LcmOutbox>(*lcm_url,
                                                       o->no_realtime ? 0 : kOutboxPriority);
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
    const auto gain = ResolveCoilModel(rig, *o, &cfg, *json_out);
    const LevitationResult r = RunSimulated(
        rig, cfg, MakeLocalizerFactory(cfg.coil_model_uncertainty, gain), Scheduler::kRealtime,
        RealtimeStatusHook(!*json_out), run_outbox, false, nullptr,
        // Recording: every plant step's measured currents (the history the localizers' window
        // means come from), not one sample per frame.
        recorder ? WorldTaps(recorder->outbox(), true) : WorldTaps(outbox.get(), false));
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
      std::cout << j.dump(2) << "\n";
    } else {
      fmt::print("demo: {} for {:.1f} s over {}: tracking rms {:.3f} mm (max {:.3f}), "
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
