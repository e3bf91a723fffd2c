// `magloc levitate`: the closed loop on a live sensor board, coils and tracker on the bus (or the
// simulated world in process); and the plant bridge behind `magloc virtual-board --plant`.
//
// The coil side is the bus contract (README, "The hardware loop"): the controller publishes
// MAGLOC_CURRENTS; an amplifier bridge applies them and publishes MAGLOC_CURRENTS_MEASURED; the
// Optotrak bridge publishes MAGLOC_POSE_OPTOTRAK. `virtual-board --plant` is both bridges for
// the simulated rig, plus MAGLOC_TRUTH.
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/app/stop_signals.h"
#include "magloc/bus/channels.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/bus/recording.h"
#include "magloc/hw/hardware_sensor_array.h"
#include "magloc/hw/transport.h"
#include "magloc/hw/virtual_board.h"
#include "magloc/lcmt_bridge_status.hpp"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/physics/coil_field.h"
#include "magloc/runtime/amplifier_bridge.h"
#include "magloc/runtime/lcm_devices.h"
#include "magloc/runtime/scoped_fifo.h"
#include "safe_exit.h"

namespace magloc::app {

namespace {

constexpr int kBridgePriority = 70;  ///< The plant bridge's SCHED_FIFO priority.
/// liblcm's reader threads of the LCM devices `levitate` reads from: above the runtime's
/// localizer and estimator threads (75 and below), under its controller (80). Their work per
/// message is a few microseconds; what waits on them is the localizer (measured currents).
constexpr int kLoopReaderPriority = 78;

runtime::AmplifierBridgeConfig BridgeConfigFor(const Rig& rig, const PlantBoardFlags& p) {
  runtime::AmplifierBridgeConfig c;
  c.limits_A.resize(rig.num_coils());
  for (int i = 0; i < rig.num_coils(); ++i) {
    c.limits_A[i] = rig.coils[static_cast<std::size_t>(i)].current_limit_A;
  }
  c.watchdog_s = p.watchdog_ms * 1e-3;
  c.ramp_s = p.ramp_ms * 1e-3;
  c.slew_A_per_s = p.slew_A_per_s;
  c.max_age_s = p.max_age_ms * 1e-3;
  c.max_future_s = p.max_future_ms * 1e-3;
  c.thermal_rms_A = p.thermal_rms_A;
  c.total_rms_A2 = p.total_rms_A2;
  c.thermal_tau_s = p.thermal_tau_s;
  c.unsafe_no_watchdog = p.unsafe_no_watchdog;
  c.unsafe_no_clamp = p.unsafe_no_clamp;
  if (const std::string e = c.Validate(); !e.empty())
    throw UsageError("virtual-board --plant: " + e);
  return c;
}

void BridgeStatusToLcm(const runtime::AmplifierBridge& b, std::int64_t utime,
                       magloc::lcmt_bridge_status* m) {
  const runtime::AmplifierBridgeCounters& k = b.counters();
  const runtime::AmplifierBridgeConfig& c = b.config();
  m->utime = utime;
  m->armed = b.armed();
  m->state = b.state();
  m->reason = b.reason();
  m->accepted = k.accepted;
  m->arms = k.arms;
  m->rejected = k.rejected();
  m->rejected_size = k.rejected_size;
  m->rejected_non_finite = k.rejected_non_finite;
  m->rejected_limit = k.rejected_limit;
  m->rejected_stale = k.rejected_stale;
  m->rejected_future = k.rejected_future;
  m->rejected_disarmed = k.rejected_disarmed;
  m->watchdog_trips = static_cast<std::int32_t>(k.watchdog_trips);
  m->thermal_trips = static_cast<std::int32_t>(k.thermal_trips);
  m->watchdog_s = c.unsafe_no_watchdog ? 0.0 : c.watchdog_s;
  m->ramp_s = c.ramp_s;
  m->slew_A_per_s = c.slew_A_per_s;
  m->max_age_s = c.max_age_s;
  m->max_future_s = c.max_future_s;
  m->max_limit_A = c.limits_A.maxCoeff();
  m->limits_enforced = !c.unsafe_no_clamp;
  m->thermal_fraction = b.thermal_fraction();
  m->max_abs_output_A = b.output_A().cwiseAbs().maxCoeff();
}

runtime::CycleHook LoopStatusHook(bool enabled) {
  if (!enabled) return nullptr;
  auto last = std::make_shared<double>(-1.0);
  return [last](const runtime::CycleSnapshot& s) {
    if (s.t_s - *last < 1.0) return true;
    *last = s.t_s;
    const runtime::DeadlineStats& d = *s.deadlines;
    std::fprintf(stderr, "t %5.1f s  %-14s tracking error %6.3f mm  %5.0f Hz  late %ld skipped %ld\n",
                 s.t_s, control::ToString(s.control->state), s.tracking_error_m * 1e3,
                 d.measured_rate_hz, d.late_cycles, d.skipped_cycles);
    return true;
  };
}

struct LoopFlags {
  LevitationOptions o;
  std::string rig_path;
  std::string sensors = "sim";
  std::string coils = "sim";
  std::string tracker;  // default: sim with sim coils, else lcm
  std::string lcm_url = kDefaultLcmUrl;
  std::uint64_t seed = 1;
  bool json = false;
  std::int64_t frame_time_offset_us = 0;
  bool board_clock_is_host = false;
};

void RunLoop(const LoopFlags& f) {
  const Rig rig = LoadRigOrDefault(f.rig_path);
  LevitationSimConfig cfg = ConfigFromOptions(rig, f.o, f.seed);
  const std::string tracker = f.tracker.empty() ? (f.coils == "sim" ? "sim" : "lcm") : f.tracker;
  const bool sim_sensors = f.sensors == "sim";
  if (f.coils != "sim" && f.coils != "lcm") throw UsageError("--coils: lcm or sim, got '" + f.coils + "'");
  if (tracker != "sim" && tracker != "lcm" && tracker != "none") {
    throw UsageError("--tracker: lcm, sim or none, got '" + tracker + "'");
  }
  if (sim_sensors != (f.coils == "sim")) {
    throw UsageError("--sensors sim goes with --coils sim (the simulated world in process); a "
                     "live board goes with --coils lcm (the amplifier bridge)");
  }
  if (f.coils == "lcm" && tracker == "sim") {
    throw UsageError("--tracker sim needs the world in process (--coils sim); use lcm or none");
  }
  if (cfg.control_source == "optotrak" && tracker == "none") {
    throw UsageError("--tracker none: the controller follows the Optotrak (--localizer optotrak)");
  }
  LevitationResult r;
  nlohmann::json link_figures;  // the live board's link and the current monitor
  std::string stopped_by;
  std::optional<runtime::SafeStopResult> zero;  // the coils' ramp to zero (bus coils)
  auto outbox = std::make_unique<runtime::LcmOutbox>(f.lcm_url, f.o.no_realtime ? 0 : 50);
  StopSignals signals;
  const runtime::CycleHook hook = LoopStatusHook(!f.json);
  if (sim_sensors) {
    cfg.tracker_enabled = tracker != "none";
    if (const std::string e = cfg.Validate(); !e.empty()) throw UsageError(e);
    world::World::Taps taps;
    runtime::LcmOutbox* ob = outbox.get();
    taps.on_truth = [ob](std::int64_t u, const control::PlantState& s) { ob->Truth(s.pose, u); };
    taps.on_currents = [ob](std::int64_t u, const control::CoilVector& c) { ob->Measured(c, u); };
    const auto gain = CoilModelFromOptions(rig, f.o, &cfg, f.json);
    r = RunSimulated(rig, cfg, MakeLocalizerFactory(cfg.coil_model_uncertainty, gain),
                     Scheduler::kRealtime, hook, ob, false, &StopSignals::Flag(), taps);
    stopped_by = ApplyExitRule(&r, nullptr);  // the coils were the world's, gone with it
    PublishFinalStatus(ob, stopped_by, r, nullptr, cfg.control_source);
  } else {
    if (f.o.coil_model.rfind("calibrated", 0) == 0 || f.o.coil_model.rfind("empirical", 0) == 0) {
      throw UsageError("--coil-model: calibrated/empirical run the coil test on the simulated "
                       "plant; on a live rig give the file of `magloc coil-test --save-coils` "
                       "(identified coils) or `--save-model` (empirical G)");
    }
    runtime::RuntimeConfig rc = cfg.ToRuntime();
    rc.path_starts_at_first_pose = true;
    rc.predict_with_measured_currents = false;
    if (const std::string e = rc.Validate(); !e.empty()) throw UsageError(e);
    std::string error;
    std::unique_ptr<hw::Transport> transport = hw::MakeTransport(f.sensors, &error);
    if (!transport) throw UsageError("--sensors: " + error);
    hw::HardwareArrayOptions ao = hw::HardwareArrayOptionsFor(cfg.sensor);
    ao.frame_time_offset_us = f.frame_time_offset_us;
    ao.board_clock_is_host = f.board_clock_is_host;
    hw::HardwareSensorArray array(std::move(transport), ao);
    if (!array.Connect(&error)) throw RunError("--sensors " + f.sensors + ": " + error);
    // The LCM devices are built under SCHED_FIFO so that the reader threads liblcm starts
    // for them inherit it (scoped_fifo.h): as SCHED_OTHER threads they were starved by the
    // loop's FIFO threads and delivered the measured currents milliseconds late.
    std::optional<runtime::ScopedThreadFifo> readers;
    if (!f.o.no_realtime) readers.emplace(kLoopReaderPriority);
    runtime::LcmCoilDriver coils(f.lcm_url, rig);
    runtime::LcmCurrentMonitor monitor(f.lcm_url, rig.num_coils());
    monitor.set_max_abs_A(MeasuredCurrentLimit(rig));
    runtime::LcmTruthSource truth(f.lcm_url);
    std::unique_ptr<runtime::LcmTracker> lcm_tracker;
    if (tracker == "lcm") lcm_tracker = std::make_unique<runtime::LcmTracker>(f.lcm_url);
    readers.reset();
    devices::WallClock clock;
    // Every way out (the end, a signal, a failure, an exception) ramps the coils to zero and
    // waits for MAGLOC_CURRENTS_MEASURED to read it (runtime/safe_stop.h).
    runtime::SafeStopOptions stop_options = SafeStopDefaults();
    stop_options.newest_sample_utime = [&monitor] { return monitor.newest_utime(); };
    runtime::SafeStopDriver guarded(&coils, &monitor, &clock, stop_options);
    // The lab's coil model and its stated error (a live rig has no world to draw one from).
    const auto gain_override = CoilModelFromOptions(rig, f.o, &cfg, f.json);
    const LocalizerFactory factory =
        MakeLocalizerFactory(cfg.coil_model_uncertainty, gain_override);
    // The lab's model: the nominal coils, or identified ones (coil-test --save-coils).
    Rig model_rig = rig;
    if (!cfg.model_coils.empty()) model_rig.coils = cfg.model_coils;
    auto model_coils = std::make_shared<const physics::CoilArrayField>(
        physics::MakeCoilArray(model_rig, cfg.model_field));
    const sensors::SensorSpec spec = sensors::SensorSpecByName(cfg.sensor);
    const Eigen::MatrixXd gain = physics::GainMatrix(model_rig, *model_coils);
    std::vector<runtime::NamedLocalizer> locs;
    for (const std::string& n : cfg.LocalizerNames()) {
      locs.push_back({n, factory(n, model_rig, spec, gain)});
    }
    runtime::Devices d;
    d.clock = &clock;
    d.coils = &guarded;
    d.sensors = &array;
    d.currents = &monitor;
    d.tracker = lcm_tracker.get();
    d.truth = &truth;
    d.outbox = outbox.get();
    d.publish_tracker = false;   // already on the bus
    d.publish_commands = false;  // the driver publishes them
    d.frame_source = array.Describe();
    runtime::Runtime rt(model_rig, model_coils, rc, d, std::move(locs));
    if (!f.json) {
      fmt::print(stderr, "magloc levitate: sensors {}, coils on {} (MAGLOC_CURRENTS), tracker {}, "
                 "controller on {}, {:.0f} s\n", array.Describe(), f.lcm_url, tracker,
                 cfg.control_source, cfg.duration_s);
    }
    // Arm the amplifier bridge (a command of all zeros; a tripped bridge stays latched until
    // then), 20 ms at the control rate.
    for (int k = 0; k < 16; ++k) {
      guarded.Command(control::CoilVector::Zero(rig.num_coils()), clock.NowMicros());
      clock.SleepUntilMicros(clock.NowMicros() + 1250);
    }
    r = rt.RunRealtime(nullptr, &StopSignals::Flag(), hook);
    zero = guarded.Stop();
    link_figures = hw::LinkFiguresJson(array);
    const runtime::LcmCurrentMonitor::WaitCounters w = monitor.wait_counters();
    link_figures["current_monitor"] = {{"received", monitor.received()},
                                       {"rejected", monitor.rejected()},
                                       {"window_waits", w.waits},
                                       {"windows_uncovered", w.uncovered},
                                       {"waited_ms", 1e3 * w.waited_s}};
    if (monitor.received() == 0) {
      r.failure += r.failure.empty() ? "" : "; ";
      r.failure += "no MAGLOC_CURRENTS_MEASURED arrived (is the amplifier bridge running?)";
      r.stable = false;
    }
    stopped_by = ApplyExitRule(&r, &*zero);
    PublishFinalStatus(outbox.get(), stopped_by, r, &*zero, cfg.control_source);
    if (!f.json) fmt::print(stderr, "magloc levitate: {}\n", zero->message);
  }
  outbox->Close();
  if (f.json) {
    nlohmann::json j = ResultJson(cfg, r);
    j["lcm_url"] = f.lcm_url;
    j["sensors"] = f.sensors;
    j["coils"] = f.coils;
    j["tracker"] = tracker;
    j["stopped_by"] = stopped_by;
    if (zero) j["safe_stop"] = SafeStopJson(*zero);
    if (!link_figures.is_null()) j["link"] = link_figures;
    std::cout << j.dump(2) << "\n";
  } else {
    PrintSummary(cfg, r);
    if (r.scheduler == "realtime" && !r.realtime.warning.empty()) {
      fmt::print("  warning: {}\n", r.realtime.warning);
    }
  }
  if (!r.stable) throw RunError("levitation failed: " + r.failure);
}

}  // namespace

void RegisterLevitate(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand(
      "levitate", "The closed loop on the rig: live sensor board, coils and Optotrak on the bus");
  auto f = std::make_shared<LoopFlags>();
  f->o.alongside = "none";
  AddRigOption(cmd, &f->rig_path);
  AddJsonOption(cmd, &f->json);
  AddSeedOption(cmd, &f->seed);
  AddLcmOption(cmd, &f->lcm_url);
  cmd->add_option("--sensors", f->sensors,
                  "serial:PATH (the board, or a virtual board's link), usb[:BUS.ADDR], or sim "
                  "(the simulated world in process)")
      ->capture_default_str();
  cmd->add_option("--coils", f->coils,
                  "lcm: publish MAGLOC_CURRENTS for the amplifier bridge and take "
                  "MAGLOC_CURRENTS_MEASURED back; sim: the simulated world's amplifiers")
      ->capture_default_str();
  cmd->add_option("--tracker", f->tracker,
                  "lcm (MAGLOC_POSE_OPTOTRAK from the Optotrak bridge), sim, or none "
                  "(default: sim with --coils sim, else lcm)");
  AddLevitationOptions(cmd, &f->o);
  cmd->add_option("--frame-time-offset-us", f->frame_time_offset_us,
                  "Diagnostic: shift the sample time of wide frames by this much (us; the timing "
                  "the window-averaged coil subtraction depends on)")
      ->capture_default_str();
  cmd->add_flag("--board-clock-is-host", f->board_clock_is_host,
                "Wide frames: the board's clock is this host's CLOCK_REALTIME (virtual-board "
                "--host-clock); else it is mapped from the frames' arrival");
  cmd->footer(
      "Real time (SCHED_FIFO and locked memory where permitted). Stops at --duration, on a\n"
      "failure (truth from MAGLOC_TRUTH when a simulated plant publishes it, else the\n"
      "controller's own estimate against the envelope), or on SIGINT/SIGTERM.\n"
      "Example (the rig rehearsed on the virtual board):\n"
      "  magloc virtual-board --link /tmp/due --plant &\n"
      "  magloc levitate --sensors serial:/tmp/due --coils lcm --tracker lcm --duration 30\n"
      "  magloc levitate --sensors sim --coils sim --localizer maglev --sensor future");
  cmd->callback([f] { RunLoop(*f); });
}

PlantBoardResult RunPlantBoard(const Rig& rig, const PlantBoardFlags& p,
                               hw::VirtualBoardOptions board_options, std::uint64_t seed,
                               const std::string& link, const std::atomic<bool>& stop) {
  LevitationOptions o;
  o.path = p.path;
  o.height_mm = p.height_mm;
  o.coil_model_error = p.coil_model_error;
  o.latency_ms = p.latency_ms;
  o.supply_V = p.supply_V;
  o.alongside = "none";
  const LevitationSimConfig cfg = ConfigFromOptions(rig, o, seed);
  world::WorldConfig wc = cfg.ToWorld();
  wc.sensors_enabled = false;  // the board's chips are the sensors
  if (p.magnet == "held") {
    wc.magnet = world::WorldConfig::Magnet::kHeld;
  } else if (p.magnet == "absent") {
    wc.magnet = world::WorldConfig::Magnet::kAbsent;
  } else if (p.magnet != "free") {
    throw UsageError("--plant-magnet: expected free, held or absent, got '" + p.magnet + "'");
  }
  if (const std::string e = wc.Validate(); !e.empty()) throw UsageError(e);
  world::World world(rig, wc);
  devices::WallClock clock;
  // Above the plant loop: the Optotrak poses and the measured currents must never wait for it.
  runtime::LcmOutbox outbox(p.lcm_url, kBridgePriority + 2);
  world::World::Taps taps;
  taps.on_truth = [&outbox](std::int64_t u, const control::PlantState& s) {
    outbox.Truth(s.pose, u);
  };
  world.set_taps(taps);
  // The commands' reader thread (liblcm's) inherits SCHED_FIFO from this scope, above the
  // plant loop: a SCHED_OTHER reader is starved by the bridge's FIFO threads (scoped_fifo.h).
  std::optional<runtime::ScopedThreadFifo> readers(std::in_place, kBridgePriority + 4);
  bus::LcmBus commands(p.lcm_url);
  PlantBoardResult res;
  // The amplifier bridge's contract: commands applied at arrival (never queued by the
  // sender's clock), validated, watchdog, slew, I^2 t (runtime/amplifier_bridge.h).
  runtime::AmplifierBridge bridge(BridgeConfigFor(rig, p));
  commands.Subscribe<magloc::lcmt_coil_currents>(
      bus::channels::kCurrents, [&](const magloc::lcmt_coil_currents& m) {
        const Eigen::VectorXd c = bus::CurrentsFromLcm(m);
        const runtime::AmplifierBridge::Verdict v = bridge.OnCommand(c, m.utime, clock.NowMicros());
        if (v == runtime::AmplifierBridge::Verdict::kAccepted ||
            v == runtime::AmplifierBridge::Verdict::kArmed) {
          ++res.commands;
        } else {
          ++res.bad_commands;
        }
      });
  readers.reset();
  // The wide sensors on the host clock read the plant's history at their own times; the
  // HMC5983 chips read the state now.
  const bool exact = board_options.sensor != "hmc5983" && board_options.wide_host_clock;
  if (exact) {
    board_options.wide.window_mean = [&world](double t0_s, double t1_s, Eigen::VectorXd* m) {
      world.MeanFieldAtSensors(std::llround(t0_s * 1e6), std::llround(t1_s * 1e6), m);
    };
  }
  hw::VirtualBoard board(
      [&world, exact](int s, double t_s) {
        return exact ? world.FieldAtSensorAt(s, std::llround(t_s * 1e6)) : world.FieldAtSensor(s);
      },
      std::move(board_options));
  hw::Pty pty;
  hw::CreateLink(pty.slave_path(), link);
  std::atomic<bool> board_stop{false};
  std::thread board_thread([&] {
    runtime::SetThreadFifo(kBridgePriority - 10, nullptr);
    board.Run(&pty, board_stop);
  });
  std::string why;
  res.realtime = runtime::SetThreadFifo(kBridgePriority, &why);
  if (!res.realtime) res.warning = why;
  world.set_epoch_us(clock.NowMicros());
  const long measured_every = std::max<long>(
      1, std::lround(1e6 / (p.measured_rate_hz * static_cast<double>(world.step_us()))));
  long steps = 0;
  localize::PoseEstimate e;
  constexpr std::int64_t kMaxLagUs = 5000;
  const std::int64_t status_every_us = 50000;  // MAGLOC_BRIDGE_STATUS at 20 Hz, and on changes
  std::int64_t last_status = INT64_MIN;
  std::string last_state;
  auto publish_status = [&](std::int64_t now) {
    magloc::lcmt_bridge_status st;
    BridgeStatusToLcm(bridge, now, &st);
    commands.Publish(runtime::kBridgeStatusChannel, st);
    last_status = now;
    last_state = bridge.state();
  };
  // One plant step: the bridge's output goes to the amplifiers at the plant's time (zero only
  // after a non-zero output: a free magnet leaves its launch fixture at the first command).
  bool driven = false;
  auto step = [&] {
    const control::CoilVector& out = bridge.Tick(world.utime());
    const bool nonzero = out.cwiseAbs().maxCoeff() > 0.0;
    if (nonzero || driven) world.coil_driver().Command(out, world.utime());
    driven = nonzero;
    world.Sample();
    if (world.tracker().Read(&e, 0.0)) outbox.Pose("optotrak", e);
    if (steps % measured_every == 0) outbox.Measured(world.currents_A(), world.utime());
    world.Integrate();
    ++steps;
  };
  // Runs until `stop`; then (the way out) ramps to zero and runs on until the coils read zero.
  std::int64_t stop_began = -1;
  for (;;) {
    const std::int64_t now = clock.NowMicros();
    if (stop_began < 0 && stop.load()) {
      stop_began = now;
      bridge.Shutdown("stopped: the bridge is exiting");
    }
    if (stop_began >= 0) {
      const bool zero = bridge.output_A().cwiseAbs().maxCoeff() == 0.0 &&
                        world.currents_A().cwiseAbs().maxCoeff() < 0.01;
      if (zero || now - stop_began > 1000000) {
        res.zero_confirmed = zero;
        res.zero_took_s = 1e-6 * static_cast<double>(now - stop_began);
        res.zero_max_A = world.currents_A().cwiseAbs().maxCoeff();
        outbox.Measured(world.currents_A(), world.utime());
        publish_status(now);
        break;
      }
    }
    commands.Handle(0.0);
    const std::int64_t lag = now - world.utime();
    res.worst_lag_s = std::max(res.worst_lag_s, 1e-6 * static_cast<double>(lag));
    if (lag > kMaxLagUs) {
      world.Resync(now);
      ++res.slips;
      res.slipped_s += 1e-6 * static_cast<double>(lag);
    }
    while (world.utime() <= now) step();
    if (now - last_status >= status_every_us || last_state != bridge.state()) publish_status(now);
    clock.SleepUntilMicros(now + 250);
  }
  res.rejected = bridge.counters().rejected();
  res.watchdog_trips = bridge.counters().watchdog_trips;
  res.thermal_trips = bridge.counters().thermal_trips;
  res.peak_coil_rms_A = std::sqrt(bridge.peak_coil_A2());
  res.peak_total_A2 = bridge.peak_total_A2();
  board_stop = true;
  board_thread.join();
  hw::RemoveLink(pty.slave_path(), link);
  outbox.Close();
  res.frames = board.frames_sent();
  res.steps = steps;
  return res;
}

}  // namespace magloc::app
