// The threaded real-time levitation pipeline over LCM (see pipeline.h).
#include "magloc/bus/pipeline.h"

#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include "magloc/bus/channels.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/bus/lcm_devices.h"
#include "magloc/bus/recording.h"
#include "magloc/control/coil_driver.h"
#include "magloc/control/levitation_controller.h"
#include "magloc/control/plant.h"
#include "magloc/core/units.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_controller_status.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::bus {

namespace {

using Clock = std::chrono::steady_clock;

std::int64_t MicrosSince(Clock::time_point start) {
  return std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - start).count();
}

}  // namespace

PipelineResult RunPipeline(const Rig& model_rig, const PipelineConfig& config,
                           const control::LocalizerFactory& factory, std::atomic<bool>* stop_ext,
                           const PipelineStatus& status) {
  const control::LevitationSimConfig& sc = config.sim;
  const sensors::SensorSpec spec = sensors::SensorSpecByName(sc.sensor);
  const bool control_is_optotrak = sc.control_source == "optotrak";
  std::vector<std::string> mag_names = sc.magnetic_localizers;
  if (!control_is_optotrak) {
    bool listed = false;
    for (const auto& n : mag_names) listed = listed || n == sc.control_source;
    if (!listed) mag_names.insert(mag_names.begin(), sc.control_source);
  }

  // Everything that can fail at construction, before any thread starts.
  auto model_coils = std::make_shared<const physics::CoilArrayField>(
      physics::MakeCoilArray(model_rig, sc.model_field));
  Rig plant_rig = model_rig;
  plant_rig.coils = control::PerturbCoils(model_rig.coils, sc.coil_error, sc.seed);
  auto plant_coils = std::make_shared<const physics::CoilArrayField>(
      physics::MakeCoilArray(plant_rig, sc.plant_field));
  const Eigen::MatrixXd model_gain = physics::GainMatrix(model_rig, *model_coils);
  std::vector<std::unique_ptr<localize::Localizer>> localizers;
  for (const auto& n : mag_names) {
    auto loc = factory ? factory(n, model_rig, spec, model_gain) : nullptr;
    if (!loc) throw std::invalid_argument("unknown localizer '" + n + "'");
    localizers.push_back(std::move(loc));
  }
  auto sim_bus = std::make_unique<LcmBus>(config.lcm_url);
  auto ctrl_bus = std::make_unique<LcmBus>(config.lcm_url);
  std::vector<std::unique_ptr<LcmBus>> loc_buses;
  for (std::size_t k = 0; k < localizers.size(); ++k) {
    loc_buses.push_back(std::make_unique<LcmBus>(config.lcm_url));
  }
  // This threaded pipeline feeds neither measured currents nor a shared clock with the plant:
  // it keeps the alpha-beta/PD controller until the runtime replaces it.
  control::ControllerConfig ctrl_cfg = sc.controller;
  ctrl_cfg.estimator = control::EstimatorKind::kAlphaBeta;
  control::LevitationController controller(model_rig, model_coils, ctrl_cfg);

  std::atomic<bool> stop{false};
  PipelineResult res;
  std::mutex res_mutex;
  const Clock::time_point start = Clock::now();
  auto should_stop = [&] { return stop.load() || (stop_ext != nullptr && stop_ext->load()); };

  // --- sim thread ---------------------------------------------------------------------------
  std::thread sim_thread([&] {
    control::SimulatedCoilDriver driver(plant_rig, sc.amplifier);
    control::SetpointPath path(sc.path);
    control::PlantState init;
    const control::Setpoint s0 = path.At(0.0);
    init.pose.position_m = s0.position_m;
    init.pose.direction = s0.direction;
    init.velocity_mps = s0.velocity_mps;
    control::MagnetPlant plant(model_rig.magnet, plant_coils, sc.plant, init);
    control::SimulatedOptotrak optotrak(sc.optotrak, sc.seed);
    std::unique_ptr<sensors::SimulatedSensorArray> array;
    if (!localizers.empty()) {
      sensors::SimulatedArrayConfig acfg;
      acfg.spec = spec;
      acfg.noise.background_T = sc.plant.background_field_T;
      acfg.seed = sc.seed + 17;
      array = std::make_unique<sensors::SimulatedSensorArray>(
          plant_rig, acfg, physics::GainMatrix(plant_rig, *plant_coils));
    }
    long currents_in = 0;
    bool released = false;
    sim_bus->Subscribe<magloc::lcmt_coil_currents>(
        channels::kCurrents, [&](const magloc::lcmt_coil_currents& m) {
          control::CoilVector c = control::CoilVector::Zero(plant_rig.num_coils());
          const int n = std::min<int>(m.num_coils, plant_rig.num_coils());
          for (int i = 0; i < n; ++i) c[i] = m.current_A[static_cast<std::size_t>(i)];
          driver.Command(c, m.utime);
          ++currents_in;
          released = true;  // Out of the launch fixture once the controller drives the coils.
        });
    const double dt = sc.plant_dt_s;
    const std::int64_t dt_us = std::llround(dt * 1e6);
    // Truth history (one entry per plant step) to score the estimates that come back.
    std::vector<Eigen::Vector3d> truth_history;
    truth_history.reserve(static_cast<std::size_t>(sc.duration_s / dt) + 2);
    std::map<std::string, control::ErrorStats> loc_stats;
    std::vector<std::string> scored = mag_names;
    scored.push_back("optotrak");
    for (const std::string& name : scored) {
      loc_stats[name];
      sim_bus->Subscribe<magloc::lcmt_magnet_pose>(
          channels::PoseChannel(name), [&, name](const magloc::lcmt_magnet_pose& m) {
            if (m.status != 0 && m.status != 4) return;
            const long idx = static_cast<long>(m.utime_sample / dt_us);
            if (idx < 0 || idx >= static_cast<long>(truth_history.size())) return;
            if (1e-6 * static_cast<double>(m.utime_sample) < sc.score_after_s) return;
            const Eigen::Vector3d p(m.position_m[0], m.position_m[1], m.position_m[2]);
            loc_stats[name].Add((p - truth_history[static_cast<std::size_t>(idx)]).norm());
          });
    }
    const long opt_steps = std::max(1L, std::lround(1.0 / (sc.optotrak.rate_hz * dt)));
    const long sensor_steps =
        spec.rate_Hz > 0.0 ? std::max(1L, std::lround(1.0 / (spec.rate_Hz * dt))) : opt_steps;
    const control::AlternationConfig& alt = sc.controller.alternation;
    double next_alt = alt.settle_s;
    const double floor_z = model_rig.coil_top_z_m() + 0.5 * model_rig.magnet.length_m;
    const long total = std::lround(sc.duration_s / dt);
    control::ErrorStats tracking;
    sensors::SensorFrame frame;
    long frames = 0;
    double max_I = 0.0, last_status = -1.0;
    std::string failure;
    long n = 0;
    for (; n <= total && !should_stop(); ++n) {
      const double t = static_cast<double>(n) * dt;
      const std::int64_t t_us = static_cast<std::int64_t>(n) * dt_us;
      // Pace: not ahead of the wall clock; take commands as they come.
      while (MicrosSince(start) < t_us) {
        sim_bus->Handle(0.0);
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
      const MagnetPose truth = plant.state().pose;
      truth_history.push_back(truth.position_m);
      sim_bus->Handle(0.0);
      if (n % opt_steps == 0) {
        const bool visible = sc.optotrak.dropout_after_s < 0.0 || t < sc.optotrak.dropout_after_s;
        magloc::lcmt_magnet_pose m;
        if (visible) {
          EstimateToLcm(optotrak.Measure(truth, t_us), MicrosSince(start), "optotrak",
                        sc.optotrak.rate_hz, &m);
          sim_bus->Publish(channels::PoseChannel("optotrak"), m);
        }
        PoseToLcm(truth, MicrosSince(start), t_us, "truth", &m);
        sim_bus->Publish(channels::kTruth, m);
        const control::Setpoint sp = path.At(t);
        const double err = (truth.position_m - sp.position_m).norm();
        if (t >= sc.score_after_s) tracking.Add(err);
        if (!truth.position_m.allFinite() || truth.position_m.z() < floor_z) {
          failure = "the magnet fell onto the coils";
        } else if (err > sc.envelope_m) {
          failure = "left the position envelope around the setpoint";
        } else if (AngleBetween(truth.direction, sp.direction) > sc.envelope_rad) {
          failure = "tilted beyond the orientation envelope";
        }
        if (status && t - last_status >= 0.1) {
          last_status = t;
          status(t, err, released ? "running" : "waiting for currents");
        }
        if (!failure.empty()) break;
      }
      bool due = false;
      if (array) {
        if (alt.enabled) {
          if (t + 1e-9 >= next_alt) {
            due = true;
            next_alt += alt.period_s;
          }
        } else {
          due = n % sensor_steps == 0;
        }
      }
      if (due) {
        const Eigen::VectorXd currents = driver.currents_A();
        array->SetTruth(truth, currents);
        array->Read(&frame, 0.0);
        frame.utime_sample = t_us;
        for (int s = 0; s < frame.num_sensors; ++s) {
          const Eigen::Vector3d bg =
              model_rig.sensors[static_cast<std::size_t>(s)].axes * sc.controller.background_field_T;
          for (int a = 0; a < 3; ++a) {
            if (frame.valid[static_cast<std::size_t>(3 * s + a)]) frame.field_T(3 * s + a) -= bg(a);
          }
        }
        magloc::lcmt_coil_currents cm;
        CurrentsToLcm(currents, t_us, true, &cm);
        sim_bus->Publish(channels::kCurrentsMeasured, cm);
        magloc::lcmt_sensor_frame fm;
        FrameToLcm(frame, MicrosSince(start), "sim " + sc.sensor, 0, &fm);
        sim_bus->Publish(channels::kFrame, fm);
        ++frames;
      }
      driver.Advance(t_us, dt);
      if (released) plant.Step(driver.currents_A(), dt);
      max_I = std::max(max_I, driver.currents_A().cwiseAbs().maxCoeff());
    }
    // Estimates of the last frames still in flight.
    for (int k = 0; k < 5; ++k) sim_bus->Handle(0.005);
    tracking.Finish();
    for (auto& [name, st] : loc_stats) st.Finish();
    stop = true;
    std::lock_guard<std::mutex> lock(res_mutex);
    res.tracking_m = tracking;
    res.sim_time_s = static_cast<double>(std::min(n, total)) * dt;
    res.frames_published = frames;
    res.currents_to_plant = currents_in;
    res.max_abs_current_A = max_I;
    res.localization_m = loc_stats;
    if (!failure.empty()) {
      res.stable = false;
      res.failure = failure;
    }
  });

  // --- localizer threads --------------------------------------------------------------------
  std::vector<std::thread> loc_threads;
  for (std::size_t k = 0; k < localizers.size(); ++k) {
    loc_threads.emplace_back([&, k] {
      LcmBus& bus = *loc_buses[k];
      localize::Localizer& loc = *localizers[k];
      const std::string name = mag_names[k];
      const std::string channel = channels::PoseChannel(name);
      Eigen::VectorXd currents = Eigen::VectorXd::Zero(model_rig.num_coils());
      sensors::SensorFrame frame;
      bool fresh = false;
      long published = 0, good = 0, solved_in_window = 0;
      auto window_start = Clock::now();
      double rate_hz = 0.0;
      bus.Subscribe<magloc::lcmt_coil_currents>(channels::kCurrentsMeasured,
                                                [&](const magloc::lcmt_coil_currents& m) {
                                                  const Eigen::VectorXd c = CurrentsFromLcm(m);
                                                  if (c.size() == currents.size()) currents = c;
                                                });
      bus.Subscribe<magloc::lcmt_sensor_frame>(channels::kFrame,
                                               [&](const magloc::lcmt_sensor_frame& m) {
                                                 fresh = FrameFromLcm(m, &frame);
                                               });
      const Eigen::Vector3d given = sc.path.direction.normalized();
      while (!should_stop()) {
        bus.Handle(0.02);
        if (!fresh) continue;
        fresh = false;  // Only the latest frame is solved; a backlog is dropped.
        localize::LocalizerInput in;
        in.frame = &frame;
        in.currents_A = &currents;
        in.given_direction = &given;
        const auto t0 = Clock::now();
        localize::PoseEstimate e = loc.Solve(in);
        e.utime_sample = frame.utime_sample;
        e.solve_time_s = std::chrono::duration<double>(Clock::now() - t0).count();
        ++solved_in_window;
        const double win = std::chrono::duration<double>(Clock::now() - window_start).count();
        if (win >= 1.0) {
          rate_hz = static_cast<double>(solved_in_window) / win;
          solved_in_window = 0;
          window_start = Clock::now();
        }
        magloc::lcmt_magnet_pose m;
        EstimateToLcm(e, MicrosSince(start), name, rate_hz, &m);
        bus.Publish(channel, m);
        ++published;
        if (e.good()) ++good;
      }
      std::lock_guard<std::mutex> lock(res_mutex);
      res.estimates_published[name] = published;
      res.good_estimates[name] = good;
    });
  }

  // --- controller thread --------------------------------------------------------------------
  std::thread ctrl_thread([&] {
    LcmBus& bus = *ctrl_bus;
    LcmCoilDriver driver(&bus, model_rig);
    control::SetpointPath path(sc.path);
    long poses = 0, cycles = 0;
    bus.Subscribe<magloc::lcmt_magnet_pose>(channels::PoseChannel(sc.control_source),
                                            [&](const magloc::lcmt_magnet_pose& m) {
                                              controller.OnPose(EstimateFromLcm(m));
                                              ++poses;
                                            });
    const double period = 1.0 / sc.controller.rate_hz;
    control::ControllerState last_state = control::ControllerState::kIdle;
    double last_status = -1.0;
    long cycles_in_window = 0;
    double window_t = 0.0, rate = 0.0;
    std::string state_name = "idle";
    for (long k = 0; !should_stop(); ++k) {
      const double t = static_cast<double>(k) * period;
      // Take poses until this cycle is due.
      for (;;) {
        const double left = t - 1e-6 * static_cast<double>(MicrosSince(start));
        if (left <= 0.0) break;
        bus.Handle(std::min(left, 0.01));
        if (should_stop()) break;
      }
      const control::Setpoint sp = path.At(t);
      const control::ControlOutput& o = controller.Step(t, sp);
      if (o.state != control::ControllerState::kIdle) {
        driver.set_feasible(o.feasible);
        driver.Command(o.currents_A, static_cast<std::int64_t>(t * 1e6));
      }
      ++cycles;
      ++cycles_in_window;
      if (t - window_t >= 1.0) {
        rate = static_cast<double>(cycles_in_window) / (t - window_t);
        cycles_in_window = 0;
        window_t = t;
      }
      if (o.state != last_state || t - last_status >= 1.0 / config.status_rate_hz) {
        last_state = o.state;
        last_status = t;
        magloc::lcmt_controller_status st;
        st.utime = MicrosSince(start);
        st.state = control::ToString(o.state);
        st.message = o.reason;
        st.localizer = sc.control_source;
        for (int i = 0; i < 3; ++i) {
          st.setpoint_m[i] = sp.position_m[i];
          st.setpoint_direction[i] = sp.direction[i];
        }
        st.tracking_error_m = (o.estimate.position_m - sp.position_m).norm();
        st.wrench_residual = o.residual;
        st.watchdog_trips = controller.watchdog_trips();
        st.cycle_time_s = o.compute_time_s;
        st.control_rate_hz = rate;
        bus.Publish(channels::kStatus, st);
        state_name = st.state;
      }
    }
    std::lock_guard<std::mutex> lock(res_mutex);
    res.poses_to_controller = poses;
    res.control_cycles = cycles;
    res.watchdog_trips = controller.watchdog_trips();
    res.last_state = state_name;
  });

  sim_thread.join();
  stop = true;
  ctrl_thread.join();
  for (auto& th : loc_threads) th.join();
  if (res.watchdog_trips > 0 && res.stable) {
    res.stable = false;
    res.failure = "watchdog tripped";
  }
  return res;
}

}  // namespace magloc::bus
