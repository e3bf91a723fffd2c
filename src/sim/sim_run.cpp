// A simulated levitation run through the runtime (see sim_run.h).
#include "magloc/sim/sim_run.h"

#include <algorithm>
#include <stdexcept>

#include "magloc/bus/channels.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"

namespace magloc::sim {

std::vector<std::string> LevitationSimConfig::LocalizerNames() const {
  std::vector<std::string> names = magnetic_localizers;
  if (control_source != "optotrak" &&
      std::find(names.begin(), names.end(), control_source) == names.end()) {
    names.insert(names.begin(), control_source);
  }
  return names;
}

runtime::RuntimeConfig LevitationSimConfig::ToRuntime() const {
  runtime::RuntimeConfig r;
  r.control_source = control_source;
  r.duration_s = duration_s;
  r.envelope_m = envelope_m;
  r.envelope_rad = envelope_rad;
  r.score_after_s = score_after_s;
  r.controller = controller;
  r.path = path;
  r.realtime = realtime;
  r.localizer_latest_currents = localizer_latest_currents;
  r.eddy_model_tau_s = eddy_model_tau_s;
  return r;
}

world::WorldConfig LevitationSimConfig::ToWorld() const {
  world::WorldConfig w;
  w.sensor = sensor;
  w.sensors_enabled = !LocalizerNames().empty();
  const control::AlternationConfig& alt = controller.alternation;
  if (alt.enabled) {
    w.frames.period_s = alt.period_s;
    w.frames.first_s = alt.settle_s;
  } else {
    double rate = 0.0;
    try {
      rate = sensors::SensorSpecByName(sensor).rate_Hz;
    } catch (const std::exception&) {
      rate = 0.0;  // Validate() reports the unknown sensor.
    }
    w.frames.period_s = rate > 0.0 ? 0.0 : 1.0 / controller.rate_hz;
  }
  w.coil_error = coil_error;
  w.seed = seed;
  w.plant_dt_s = plant_dt_s;
  w.plant_field = plant_field;
  w.plant = plant;
  w.amplifier = amplifier;
  w.optotrak = optotrak;
  w.imu_noise_rad = imu_noise_rad;
  w.sensor_timing = sensor_timing;
  w.eddy_tau_s = eddy_tau_s;
  w.amplifier_errors = amplifier_errors;
  const control::Setpoint s0 = control::SetpointPath(path).At(0.0);
  w.initial.pose.position_m = s0.position_m;
  w.initial.pose.direction = s0.direction;
  w.initial.velocity_mps = s0.velocity_mps;
  return w;
}

std::string LevitationSimConfig::Validate() const {
  if (!(controller.rate_hz > 0.0)) return "controller.rate_hz: must be positive";
  if (!tracker_enabled && control_source == "optotrak") {
    return "tracker: none, but the controller follows the Optotrak";
  }
  if (const std::string e = ToWorld().Validate(); !e.empty()) return e;
  if (const std::string e = ToRuntime().Validate(); !e.empty()) return e;
  for (const std::string& n : LocalizerNames()) {
    try {
      localize::LocalizerKindByName(n);
    } catch (const std::exception& e) {
      return std::string("localizer: ") + e.what();
    }
  }
  return "";
}

runtime::RunResult RunSimulated(const Rig& rig, const LevitationSimConfig& cfg,
                                const LocalizerFactory& factory, Scheduler scheduler,
                                const runtime::CycleHook& hook, runtime::Outbox* outbox,
                                bool record_cycle_times, std::atomic<bool>* stop,
                                world::World::Taps world_taps) {
  if (const std::string e = cfg.Validate(); !e.empty()) throw std::invalid_argument(e);
  // The lab's model: the nominal rig, or its identified coils.
  Rig model_rig = rig;
  if (!cfg.model_coils.empty()) {
    if (cfg.model_coils.size() != rig.coils.size()) {
      throw std::invalid_argument("model_coils: " + std::to_string(cfg.model_coils.size()) +
                                  " coils for a rig of " + std::to_string(rig.coils.size()));
    }
    model_rig.coils = cfg.model_coils;
  }
  auto model_coils = std::make_shared<const physics::CoilArrayField>(
      physics::MakeCoilArray(model_rig, cfg.model_field));
  world::World world(rig, cfg.ToWorld());
  std::vector<runtime::NamedLocalizer> localizers;
  const std::vector<std::string> names = cfg.LocalizerNames();
  if (!names.empty()) {
    if (!factory) throw std::invalid_argument("magnetic localizers requested but no factory");
    const sensors::SensorSpec spec = sensors::SensorSpecByName(cfg.sensor);
    const Eigen::MatrixXd model_gain = physics::GainMatrix(model_rig, *model_coils);
    for (const std::string& n : names) {
      auto loc = factory(n, model_rig, spec, model_gain);
      if (!loc) throw std::invalid_argument("unknown localizer '" + n + "'");
      localizers.push_back({n, std::move(loc)});
    }
  }
  runtime::Devices d;
  d.coils = &world.coil_driver();
  d.sensors = names.empty() ? nullptr : &world.sensor_array();
  d.currents = &world.current_monitor();
  d.imu = &world.imu();
  d.tracker = cfg.tracker_enabled ? &world.tracker() : nullptr;
  d.truth = &world.truth();
  d.outbox = outbox;
  d.frame_source = "sim " + cfg.sensor;
  // The lab's offset calibration (coils on at 0 A, no magnet) also removes the field of the
  // amplifiers' zero offsets.
  d.calibration = calib::FrameCalibration(nullptr, world.ZeroCurrentOffsets());
  runtime::RunResult r;
  world.set_taps(std::move(world_taps));
  if (scheduler == Scheduler::kLockstep) {
    devices::SimClock clock;
    d.clock = &clock;
    runtime::Runtime rt(model_rig, model_coils, cfg.ToRuntime(), d, std::move(localizers));
    r = rt.RunLockstep(&world, &clock, hook, record_cycle_times);
  } else {
    devices::WallClock clock;
    d.clock = &clock;
    runtime::Runtime rt(model_rig, model_coils, cfg.ToRuntime(), d, std::move(localizers));
    world.set_epoch_us(clock.NowMicros());
    r = rt.RunRealtime(&world, stop, hook);
  }
  const world::WorldReport wr = world.report();
  r.max_abs_current_A = wr.max_abs_current_A;
  if (wr.total_axes > 0) {
    r.masked_axis_fraction =
        static_cast<double>(wr.masked_axes) / static_cast<double>(wr.total_axes);
    r.overflow_axis_fraction =
        static_cast<double>(wr.overflow_axes) / static_cast<double>(wr.total_axes);
  }
  r.overload_events = wr.overload_events;
  return r;
}

RecordedLevitation RecordLevitation(const Rig& rig, const LevitationSimConfig& cfg,
                                    const LocalizerFactory& factory,
                                    const std::function<void(sensors::SensorFrame*)>& frame_errors,
                                    bus::LogWriter* writer,
                                    const std::function<void(double t_s)>& progress) {
  RecordedLevitation out;
  lcmt_sensor_frame fmsg;
  lcmt_magnet_pose pmsg;
  lcmt_coil_currents cmsg;
  sensors::SensorFrame frame;
  auto observer = [&](const runtime::CycleSnapshot& c) {
    if (progress) progress(c.t_s);
    if (!c.new_frame || c.frame == nullptr) return true;
    const std::int64_t t = c.frame->utime_sample;
    bus::CurrentsToLcm(*c.frame_currents_A, t, true, &cmsg);
    writer->Write(bus::channels::kCurrents, t, cmsg);
    if (c.truth != nullptr) {
      bus::PoseToLcm(c.frame_truth != nullptr ? *c.frame_truth : *c.truth, t, t, "truth", &pmsg);
      writer->Write(bus::channels::kTruth, t, pmsg);
    }
    if (c.latest != nullptr) {
      for (const auto& [name, est] : *c.latest) {
        if (name == "optotrak") {
          bus::PoseToLcm(est.pose, t, t, "optotrak", &pmsg);
        } else {
          bus::EstimateToLcm(est, t, name, 0.0, &pmsg);
        }
        writer->Write(bus::channels::PoseChannel(name), t, pmsg);
      }
    }
    frame = *c.frame;
    if (frame_errors) frame_errors(&frame);
    bus::FrameToLcm(frame, t, "sim levitate", 0, &fmsg);
    writer->Write(bus::channels::kFrameRaw, t, fmsg);
    ++out.frames;
    return true;
  };
  out.run = RunSimulated(rig, cfg, factory, Scheduler::kLockstep, observer);
  return out;
}

}  // namespace magloc::sim
