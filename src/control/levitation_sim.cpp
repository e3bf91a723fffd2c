// The lockstep levitation simulation (see levitation_sim.h for the time line).
#include "magloc/control/levitation_sim.h"

#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>

#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::control {

void ErrorStats::Add(double e) {
  sum_sq += e * e;
  ++count;
  if (e > max) max = e;
}
void ErrorStats::Finish() { rms = count > 0 ? std::sqrt(sum_sq / static_cast<double>(count)) : 0.0; }

namespace {

long StepsPer(double period_s, double dt_s) {
  const long n = std::lround(period_s / dt_s);
  return n < 1 ? 1 : n;
}

}  // namespace

LevitationResult RunLevitation(const Rig& model_rig, const LevitationSimConfig& config,
                               const LocalizerFactory& factory, const CycleObserver& observer,
                               bool record_cycle_times) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (!(config.duration_s > 0.0) || !(config.plant_dt_s > 0.0) || config.plant_dt_s > 1e-3) {
    throw std::invalid_argument("duration must be > 0 and the plant step in (0, 1 ms]");
  }
  const sensors::SensorSpec spec = sensors::SensorSpecByName(config.sensor);
  const bool control_is_optotrak = config.control_source == "optotrak";
  std::vector<std::string> mag_names = config.magnetic_localizers;
  if (!control_is_optotrak) {
    bool listed = false;
    for (const auto& n : mag_names) listed = listed || n == config.control_source;
    if (!listed) mag_names.insert(mag_names.begin(), config.control_source);
  }

  // The lab's model, and the real coils (perturbed).
  auto model_coils = std::make_shared<const physics::CoilArrayField>(
      physics::MakeCoilArray(model_rig, config.model_field));
  Rig plant_rig = model_rig;
  plant_rig.coils = PerturbCoils(model_rig.coils, config.coil_error, config.seed);
  auto plant_coils = std::make_shared<const physics::CoilArrayField>(
      physics::MakeCoilArray(plant_rig, config.plant_field));

  LevitationController controller(model_rig, model_coils, config.controller);
  SimulatedCoilDriver driver(plant_rig, config.amplifier);
  SetpointPath path(config.path);
  PlantState init;
  {
    const Setpoint s0 = path.At(0.0);
    init.pose.position_m = s0.position_m;
    init.pose.direction = s0.direction;
    init.velocity_mps = s0.velocity_mps;
  }
  PlantConfig plant_cfg = config.plant;
  MagnetPlant plant(model_rig.magnet, plant_coils, plant_cfg, init);
  SimulatedOptotrak optotrak(config.optotrak, config.seed);

  // Magnetic sensing: the sensors see the plant's coils; the localizers get the model's G.
  std::unique_ptr<sensors::SimulatedSensorArray> array;
  std::vector<std::unique_ptr<localize::Localizer>> localizers;
  if (!mag_names.empty()) {
    if (!factory) throw std::invalid_argument("magnetic localizers requested but no factory");
    sensors::SimulatedArrayConfig acfg;
    acfg.spec = spec;
    acfg.noise.background_T = plant_cfg.background_field_T;
    acfg.seed = config.seed + 17;
    array = std::make_unique<sensors::SimulatedSensorArray>(
        plant_rig, acfg, physics::GainMatrix(plant_rig, *plant_coils));
    const Eigen::MatrixXd model_gain = physics::GainMatrix(model_rig, *model_coils);
    for (const auto& n : mag_names) {
      auto loc = factory(n, model_rig, spec, model_gain);
      if (!loc) throw std::invalid_argument("unknown localizer '" + n + "'");
      localizers.push_back(std::move(loc));
    }
  }

  const auto loop_wall0 = std::chrono::steady_clock::now();
  const double dt = config.plant_dt_s;
  const std::int64_t dt_us = std::llround(dt * 1e6);
  const long total_steps = std::lround(config.duration_s / dt);
  const long ctrl_steps = StepsPer(1.0 / config.controller.rate_hz, dt);
  const long opt_steps = StepsPer(1.0 / config.optotrak.rate_hz, dt);
  const long sensor_steps = spec.rate_Hz > 0.0 ? StepsPer(1.0 / spec.rate_Hz, dt) : ctrl_steps;
  const AlternationConfig& alt = config.controller.alternation;
  double next_alt_sample_s = alt.settle_s;
  const double floor_z = model_rig.coil_top_z_m() + 0.5 * model_rig.magnet.length_m;

  LevitationResult res;
  res.localizers["optotrak"];
  for (const auto& n : mag_names) res.localizers[n];
  if (record_cycle_times) res.cycle_compute_s.reserve(static_cast<std::size_t>(total_steps / ctrl_steps + 1));
  std::map<std::string, localize::PoseEstimate> latest;
  sensors::SensorFrame frame;
  bool have_frame = false;
  long saturated_axes = 0, total_axes = 0;
  double localize_compute_s = 0.0;
  std::mt19937_64 imu_rng(config.seed ^ 0x1A1ULL);
  std::normal_distribution<double> normal(0.0, 1.0);
  Setpoint sp = path.At(0.0);
  const ControlOutput* out = nullptr;
  bool released = false;
  CoilVector measured(model_rig.num_coils());
  CoilVector last_cmd = CoilVector::Zero(model_rig.num_coils());
  res.current_step_A.reserve(static_cast<std::size_t>(total_steps / ctrl_steps + 1));

  auto score_estimate = [&](const std::string& name, const localize::PoseEstimate& e,
                            const MagnetPose& truth, double t) {
    LocalizerStats& st = res.localizers[name];
    ++st.estimates;
    st.solve_time_s += e.solve_time_s;
    if (e.good() || e.status == localize::EstimateStatus::kColdStart) {
      ++st.good;
      if (t >= config.score_after_s) {
        st.position_m.Add((e.pose.position_m - truth.position_m).norm());
        st.direction_rad.Add(AngleBetween(e.pose.direction, truth.direction));
      }
    } else {
      ++st.rejected[std::string(localize::ToString(e.status)) +
                    (e.reason.empty() ? "" : ": " + e.reason)];
    }
    latest[name] = e;
  };

  for (long n = 0; n <= total_steps; ++n) {
    const double t = static_cast<double>(n) * dt;
    const std::int64_t t_us = static_cast<std::int64_t>(n) * dt_us;
    const MagnetPose truth = plant.state().pose;
    bool new_frame = false;

    const bool optotrak_visible =
        config.optotrak.dropout_after_s < 0.0 || t < config.optotrak.dropout_after_s;
    if (n % opt_steps == 0 && optotrak_visible) {
      const localize::PoseEstimate e = optotrak.Measure(truth, t_us);
      score_estimate("optotrak", e, truth, t);
      if (control_is_optotrak) controller.OnPose(e);
    }
    bool sensor_due = false;
    if (array) {
      if (alt.enabled) {
        if (t + 1e-9 >= next_alt_sample_s) {
          sensor_due = true;
          next_alt_sample_s += alt.period_s;
        }
      } else {
        sensor_due = n % sensor_steps == 0;
      }
    }
    if (sensor_due) {
      measured = driver.currents_A();
      const Eigen::VectorXd currents = measured;
      array->SetTruth(truth, currents);
      array->Read(&frame, 0.0);
      frame.utime_sample = t_us;
      // The lab's offset calibration: remove the background field it measured with the coils off
      // and no magnet (the model's belief, config.controller.background_field_T).
      for (int sidx = 0; sidx < frame.num_sensors; ++sidx) {
        const Eigen::Vector3d bg =
            model_rig.sensors[static_cast<std::size_t>(sidx)].axes * config.controller.background_field_T;
        for (int a = 0; a < 3; ++a) {
          if (frame.valid[static_cast<std::size_t>(3 * sidx + a)]) frame.field_T(3 * sidx + a) -= bg(a);
        }
      }
      have_frame = true;
      new_frame = true;
      ++res.frames;
      total_axes += frame.num_axes();
      saturated_axes += frame.num_axes() - frame.num_valid();
      Eigen::Vector3d e1, e2;
      PerpendicularBasis(truth.direction, &e1, &e2);
      const Eigen::Vector3d imu = RotateDirection(
          truth.direction, config.imu_noise_rad * (normal(imu_rng) * e1 + normal(imu_rng) * e2));
      for (std::size_t k = 0; k < localizers.size(); ++k) {
        localize::LocalizerInput in;
        in.frame = &frame;
        in.currents_A = &currents;
        in.given_direction = &imu;
        const auto s0 = std::chrono::steady_clock::now();
        localize::PoseEstimate e = localizers[k]->Solve(in);
        const double solve_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count();
        e.utime_sample = t_us;
        if (e.solve_time_s <= 0.0) e.solve_time_s = solve_s;
        score_estimate(mag_names[k], e, truth, t);
        if (mag_names[k] == config.control_source) {
          controller.OnPose(e);
          localize_compute_s += solve_s;
        }
      }
    }

    if (n % ctrl_steps == 0) {
      sp = path.At(t);
      out = &controller.Step(t, sp, &driver.currents_A());
      if (res.control_cycles > 0) {
        res.current_step_A.push_back((out->currents_A - last_cmd).cwiseAbs().maxCoeff());
      }
      last_cmd = out->currents_A;
      driver.Command(out->currents_A, t_us);
      ++res.control_cycles;
      if (!out->feasible) ++res.infeasible_cycles;
      if (record_cycle_times) res.cycle_compute_s.push_back(out->compute_time_s + localize_compute_s);
      localize_compute_s = 0.0;
      // Scores and the envelope, against the truth.
      const double pos_err = (truth.position_m - sp.position_m).norm();
      const double ang_err = AngleBetween(truth.direction, sp.direction);
      if (t >= config.score_after_s) {
        res.tracking_m.Add(pos_err);
        res.orientation_rad.Add(ang_err);
      }
      const char* failure = nullptr;
      if (!truth.position_m.allFinite() || truth.position_m.z() < floor_z) {
        failure = "the magnet fell onto the coils";
      } else if (pos_err > config.envelope_m) {
        failure = "left the position envelope around the setpoint";
      } else if (ang_err > config.envelope_rad) {
        failure = "tilted beyond the orientation envelope";
      }
      if (failure != nullptr) {
        res.stable = false;
        res.failure = failure;
        if (out->state == ControllerState::kWatchdog) {
          res.failure += " (watchdog: " + std::string(out->reason) + ")";
        }
        res.fell_at_s = t;
        res.sim_time_s = t;
        break;
      }
      if (observer) {
        CycleSnapshot snap;
        snap.t_s = t;
        snap.truth = &plant.state();
        snap.setpoint = &sp;
        snap.control = out;
        snap.actual_currents_A = &driver.currents_A();
        snap.latest = &latest;
        snap.frame = have_frame ? &frame : nullptr;
        snap.new_frame = new_frame;
        if (!observer(snap)) {
          res.sim_time_s = t;
          break;
        }
      }
    }
    driver.Advance(t_us, dt);
    // The magnet rests in its launch fixture (at the start pose, at rest) until the controller
    // has had its first pose: with alternation the first estimate comes `settle_s` in.
    if (released || (out != nullptr && out->state != ControllerState::kIdle)) {
      released = true;
      plant.Step(driver.currents_A(), dt);
    }
    res.max_abs_current_A = std::max(res.max_abs_current_A, driver.currents_A().cwiseAbs().maxCoeff());
    res.sim_time_s = t;
  }

  res.tracking_m.Finish();
  res.orientation_rad.Finish();
  for (auto& [name, st] : res.localizers) {
    st.position_m.Finish();
    st.direction_rad.Finish();
  }
  res.saturated_axis_fraction =
      total_axes > 0 ? static_cast<double>(saturated_axes) / static_cast<double>(total_axes) : 0.0;
  res.watchdog_trips = controller.watchdog_trips();
  if (res.watchdog_trips > 0 && res.stable) {
    res.stable = false;
    res.failure = "watchdog tripped";
  }
  res.control_rate_hz =
      res.sim_time_s > 0.0 ? static_cast<double>(res.control_cycles) / res.sim_time_s : 0.0;
  res.driver_faults = driver.faults();
  const auto wall1 = std::chrono::steady_clock::now();
  res.wall_time_s = std::chrono::duration<double>(wall1 - wall0).count();
  res.setup_time_s = std::chrono::duration<double>(loop_wall0 - wall0).count();
  // Lockstep speed: simulated time over the wall time of the loop (setup excluded).
  const double loop_s = std::chrono::duration<double>(wall1 - loop_wall0).count();
  res.realtime_factor = loop_s > 0.0 ? res.sim_time_s / loop_s : 0.0;
  return res;
}

}  // namespace magloc::control
