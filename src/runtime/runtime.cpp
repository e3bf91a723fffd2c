// The closed-loop runtime: stages and the two schedulers (see runtime.h).
#include "magloc/runtime/runtime.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

#include "magloc/core/units.h"
#include "magloc/runtime/lagged_currents.h"

namespace magloc::runtime {

void ErrorStats::Add(double e) {
  sum += e;
  sum_sq += e * e;
  ++count;
  if (e > max) max = e;
  const int n = static_cast<int>(bins.size());
  int k = 0;
  if (e > kLowest) {
    k = static_cast<int>(std::floor(std::log10(e / kLowest) * kBinsPerDecade));
    k = std::clamp(k, 0, n - 1);
  }
  ++bins[static_cast<std::size_t>(k)];
}
void ErrorStats::Finish() {
  rms = count > 0 ? std::sqrt(sum_sq / static_cast<double>(count)) : 0.0;
  mean = count > 0 ? sum / static_cast<double>(count) : 0.0;
  median = Quantile(0.5);
  p95 = Quantile(0.95);
}
double ErrorStats::Quantile(double q) const {
  if (count <= 0) return 0.0;
  // The bin holding the ceil(q count)-th smallest error; its geometric centre, within [0, max].
  const long rank = std::max(1L, static_cast<long>(std::ceil(q * static_cast<double>(count))));
  long seen = 0;
  for (std::size_t k = 0; k < bins.size(); ++k) {
    seen += bins[k];
    if (seen >= rank) {
      const double centre =
          kLowest * std::pow(10.0, (static_cast<double>(k) + 0.5) / kBinsPerDecade);
      return std::min(centre, max);
    }
  }
  return max;
}

std::string RuntimeConfig::Validate() const {
  if (control_source.empty()) return "control_source: empty";
  if (!(duration_s > 0.0)) return "duration_s: must be positive";
  if (!(envelope_m > 0.0) || !(envelope_rad > 0.0)) return "envelope: must be positive";
  if (!(score_after_s >= 0.0)) return "score_after_s: must be >= 0";
  if (!(status_rate_hz > 0.0)) return "status_rate_hz: must be positive";
  if (!(realtime.late_fraction > 0.0)) return "realtime.late_fraction: must be positive";
  if (!std::isfinite(eddy_model_tau_s) || eddy_model_tau_s < 0.0 || eddy_model_tau_s > 0.1) {
    return "eddy_model_tau_s: must be in [0, 100 ms]";
  }
  if (const std::string e = controller.Validate(); !e.empty()) return "controller: " + e;
  if (!(path.direction.norm() > 0.0) || !path.centre_m.allFinite()) return "path: bad pose";
  return "";
}

namespace {

long StepsPer(double period_s, double dt_s) {
  const long n = std::lround(period_s / dt_s);
  return n < 1 ? 1 : n;
}

double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

struct Runtime::LocalizerStage {
  std::string name;
  std::unique_ptr<localize::Localizer> localizer;
  bool in_loop = false;
  LocalizerStats stats;
  Eigen::VectorXd currents;
  /// The lab's eddy-lag model of this stage's frames (null without one).
  std::unique_ptr<LaggedCurrents> lagged;
};

Runtime::Runtime(const Rig& model_rig, std::shared_ptr<const physics::CoilArrayField> model_coils,
                 const RuntimeConfig& config, Devices devices,
                 std::vector<NamedLocalizer> localizers)
    : model_rig_(model_rig), config_(config), dev_(std::move(devices)), path_(config.path) {
  if (const std::string e = config_.Validate(); !e.empty()) {
    throw std::invalid_argument("runtime config: " + e);
  }
  if (dev_.clock == nullptr) throw std::invalid_argument("runtime: no clock");
  const bool monitor = config_.monitor_only;
  if (!monitor && dev_.coils == nullptr) throw std::invalid_argument("runtime: no coil driver");
  if (dev_.coils != nullptr && dev_.coils->num_coils() != model_rig.num_coils()) {
    throw std::invalid_argument("runtime: the coil driver has " +
                                std::to_string(dev_.coils->num_coils()) +
                                " coils, the rig " + std::to_string(model_rig.num_coils()));
  }
  control_is_tracker_ = !monitor && config_.control_source == "optotrak";
  if (control_is_tracker_ && dev_.tracker == nullptr) {
    throw std::invalid_argument("runtime: the controller follows the tracker, but there is none");
  }
  bool found = monitor || control_is_tracker_;
  for (NamedLocalizer& l : localizers) {
    if (!l.localizer) throw std::invalid_argument("runtime: localizer '" + l.name + "' is null");
    for (const auto& s : stages_) {
      if (s->name == l.name) throw std::invalid_argument("runtime: localizer '" + l.name + "' twice");
    }
    auto st = std::make_unique<LocalizerStage>();
    st->name = l.name;
    st->localizer = std::move(l.localizer);
    st->in_loop = !monitor && l.name == config_.control_source;
    found = found || st->in_loop;
    st->currents = Eigen::VectorXd::Zero(model_rig.num_coils());
    if (config_.eddy_model_tau_s > 0.0 && model_rig.num_coils() > 0) {
      st->lagged =
          std::make_unique<LaggedCurrents>(model_rig.num_coils(), config_.eddy_model_tau_s);
    }
    if (l.name == "maglev" && dev_.currents == nullptr) {
      throw std::invalid_argument("runtime: the maglev localizer needs a current monitor");
    }
    stages_.push_back(std::move(st));
  }
  if (!found) {
    throw std::invalid_argument("runtime: the controller follows '" + config_.control_source +
                                "', which is neither the tracker nor a localizer");
  }
  if (!stages_.empty() && dev_.sensors == nullptr) {
    throw std::invalid_argument("runtime: magnetic localizers need a sensor array");
  }
  if (!monitor) {
    controller_ = std::make_unique<control::LevitationController>(model_rig, std::move(model_coils),
                                                                  config_.controller);
    // Gains along the path are designed now, not in the loop (milliseconds each).
    controller_->PrepareDesigns(path_, config_.duration_s);
  }
  floor_z_m_ = model_rig.coil_top_z_m() + 0.5 * model_rig.magnet.length_m;
  // Stage 2: every frame is read through the one calibration wrapper, with the modelled
  // background added to the devices' own offsets.
  if (dev_.sensors != nullptr) {
    calib::FrameCalibration cal = dev_.calibration;
    if (config_.subtract_background) {
      cal.AddOffset(calib::UniformFieldOnAxes(model_rig_, config_.controller.background_field_T));
    }
    calibrated_sensors_ =
        std::make_unique<calib::CalibratedSensorArray>(dev_.sensors, std::move(cal));
  }
}

Runtime::~Runtime() = default;

void Runtime::FrameCurrents(LocalizerStage* stage, const sensors::SensorFrame& frame,
                            Eigen::VectorXd* out) {
  const Eigen::Index nc = model_rig_.num_coils();
  const std::int64_t w = std::max<std::int64_t>(0, frame.window_us);
  const std::int64_t t0 = frame.utime_sample - w / 2, t1 = t0 + w;
  bool ok = false;
  if (config_.localizer_latest_currents) {
    const std::int64_t now = dev_.clock->NowMicros();
    ok = dev_.currents->Currents(now, now, out);
  } else if (stage->lagged) {
    // Through the lab's eddy-lag model (runtime::LaggedCurrents: the exact window mean).
    ok = stage->lagged->WindowMean(*dev_.currents, t0, t1, out);
  } else {
    ok = dev_.currents->Currents(t0, t1, out);
  }
  if (!ok || out->size() != nc || !out->allFinite()) *out = Eigen::VectorXd::Zero(nc);
}

localize::PoseEstimate Runtime::Solve(LocalizerStage* stage, const sensors::SensorFrame& frame,
                                      Eigen::VectorXd* currents) {
  Eigen::VectorXd& c = stage->currents;
  if (dev_.currents != nullptr) FrameCurrents(stage, frame, &c);
  Eigen::Vector3d given;
  if (dev_.imu == nullptr || !dev_.imu->DirectionAt(frame.utime_sample, &given)) {
    given = path_.At(1e-6 * static_cast<double>(frame.utime_sample - epoch_us_)).direction;
  }
  localize::LocalizerInput in;
  in.frame = &frame;
  in.currents_A = &c;
  in.given_direction = &given;
  const auto s0 = std::chrono::steady_clock::now();
  localize::PoseEstimate e = stage->localizer->Solve(in);
  const double solve_s = SecondsSince(s0);
  e.utime_sample = frame.utime_sample;
  if (e.solve_time_s <= 0.0) e.solve_time_s = solve_s;
  if (currents != nullptr) *currents = c;
  return e;
}

void Runtime::Score(LocalizerStats* st, const localize::PoseEstimate& e) {
  ++st->estimates;
  st->solve_time_s += e.solve_time_s;
  if (e.good() || e.status == localize::EstimateStatus::kColdStart) {
    ++st->good;
    MagnetPose truth;
    const double t = 1e-6 * static_cast<double>(e.utime_sample - epoch_us_);
    if (t >= config_.score_after_s && dev_.truth != nullptr &&
        dev_.truth->TruthAt(e.utime_sample, &truth)) {
      st->position_m.Add((e.pose.position_m - truth.position_m).norm());
      st->direction_rad.Add(AngleBetween(e.pose.direction, truth.direction));
    }
  } else {
    ++st->rejected[std::string(localize::ToString(e.status)) +
                   (e.reason.empty() ? "" : ": " + e.reason)];
  }
}

localize::PoseEstimate Runtime::Rebased(const localize::PoseEstimate& e) const {
  localize::PoseEstimate r = e;
  r.utime_sample -= epoch_us_;
  return r;
}

bool Runtime::Deliver(const localize::PoseEstimate& e) {
  // A pose sampled before the run started (queued on the bus while the rig was being set up)
  // says nothing about now: it would start the controller on a stale state and trip the
  // watchdog on the first cycle.
  if (e.utime_sample < epoch_us_) {
    ++poses_before_start_;
    return false;
  }
  controller_->OnPose(Rebased(e));
  if (e.good() || e.status == localize::EstimateStatus::kColdStart) pose_delivered_ = true;
  return true;
}

std::string Runtime::ControlCycle(double t, std::int64_t utime, RunResult* res,
                                  control::Setpoint* sp, const control::ControlOutput** out_p,
                                  MagnetPose* truth, bool* have_truth, double* err_m) {
  double path_t = t;
  if (config_.path_starts_at_first_pose) {
    if (path_t0_s_ < 0.0 && pose_delivered_) path_t0_s_ = t;
    path_t = path_t0_s_ < 0.0 ? 0.0 : t - path_t0_s_;
  }
  *sp = path_.At(path_t);
  // The estimator predicts with the wrench of the currents that flow (the current monitor),
  // not of the last command; without a monitor the controller takes its command as applied.
  const control::CoilVector* measured = nullptr;
  if (config_.predict_with_measured_currents && dev_.currents != nullptr && dev_.currents->Currents(utime, utime, &measured_A_) &&
      measured_A_.size() == static_cast<Eigen::Index>(model_rig_.num_coils()) &&
      measured_A_.allFinite()) {
    measured_cv_ = measured_A_;
    measured = &measured_cv_;
  }
  const control::ControlOutput& out = controller_->Step(t, *sp, measured);
  *out_p = &out;
  // The innovations of the poses the estimator accepted since the last cycle (it keeps the
  // newest few dozen; a cycle adds at most its pending poses).
  const estimate::RigidBodyEstimator& est = controller_->estimator();
  if (est.nis_count() < nis_seen_) nis_seen_ = 0;  // a new filter
  for (; nis_seen_ < est.nis_count(); ++nis_seen_) {
    const double v = est.nis(nis_seen_);
    if (std::isfinite(v)) res->nis.push_back(v);
  }
  res->nis_dof = estimate::RigidBodyEstimator::kNisDof;
  if (out.state != control::ControllerState::kIdle) {
    if (have_last_command_) {
      res->current_step_A.push_back((out.currents_A - last_command_A_).cwiseAbs().maxCoeff());
    }
    last_command_A_ = out.currents_A;
    have_last_command_ = true;
    dev_.coils->Command(out.currents_A, utime);
    if (dev_.outbox != nullptr && dev_.publish_commands) {
      dev_.outbox->Commanded(out.currents_A, utime, out.feasible);
    }
  }
  ++res->control_cycles;
  if (!out.feasible) ++res->infeasible_cycles;
  res->last_state = control::ToString(out.state);
  *have_truth = dev_.truth != nullptr && dev_.truth->TruthAt(utime, truth);
  if (*have_truth) ++res->truth_cycles;
  const bool idle = out.state == control::ControllerState::kIdle;
  if (!*have_truth && idle) return "";
  const MagnetPose& pose = *have_truth ? *truth : out.estimate;
  const double pos_err = (pose.position_m - sp->position_m).norm();
  const double ang_err = AngleBetween(pose.direction, sp->direction);
  *err_m = pos_err;
  if (t >= config_.score_after_s) {
    res->tracking_m.Add(pos_err);
    res->orientation_rad.Add(ang_err);
  }
  if (dev_.currents != nullptr) {
    Eigen::VectorXd c;
    if (dev_.currents->Currents(utime, utime, &c) && c.size() > 0) {
      res->max_abs_current_A = std::max(res->max_abs_current_A, c.cwiseAbs().maxCoeff());
    }
  }
  std::string failure;
  if (!pose.position_m.allFinite() || pose.position_m.z() < floor_z_m_) {
    failure = "the magnet fell onto the coils";
  } else if (pos_err > config_.envelope_m) {
    failure = "left the position envelope around the setpoint";
  } else if (ang_err > config_.envelope_rad) {
    failure = "tilted beyond the orientation envelope";
  }
  if (!failure.empty() && out.state == control::ControllerState::kWatchdog) {
    failure += " (watchdog: " + std::string(out.reason) + ")";
  }
  return failure;
}

void Runtime::Finish(RunResult* res) const {
  res->tracking_m.Finish();
  res->orientation_rad.Finish();
  for (auto& [name, st] : res->localizers) {
    st.position_m.Finish();
    st.direction_rad.Finish();
  }
  res->truth_scored = res->truth_cycles > 0;
  if (!controller_) return;  // monitor mode: nothing was controlled
  res->watchdog_trips = controller_->watchdog_trips();
  if (res->watchdog_trips > 0 && res->stable) {
    res->stable = false;
    res->failure = "watchdog tripped";
  }
  // A controller that never left idle never levitated anything: a world that holds the magnet
  // at its start until the first command would otherwise score a perfect, "stable" run.
  if (res->stable && !have_last_command_ && res->control_cycles > 0) {
    res->stable = false;
    res->failure = fmt::format(
        "never levitated: the controller stayed idle for the whole run ({} poses reached it, "
        "none usable)",
        res->poses_to_controller);
  }
  res->control_rate_hz = res->sim_time_s > 0.0
                             ? static_cast<double>(res->control_cycles) / res->sim_time_s
                             : 0.0;
  if (dev_.coils != nullptr) res->driver_faults = dev_.coils->faults();
  const control::LqrDesign& d = controller_->design();
  if (d.ok) {
    res->lqr.designed = true;
    res->lqr.hover_feasible = d.hover_feasible;
    res->lqr.hover_max_current_A =
        d.hover_currents_A.size() > 0 ? d.hover_currents_A.cwiseAbs().maxCoeff() : 0.0;
    res->lqr.open_loop_max_real_per_s =
        d.open_loop_eigenvalues.size() > 0 ? d.open_loop_eigenvalues.real().maxCoeff() : 0.0;
    res->lqr.closed_loop_max_magnitude = d.max_closed_loop_magnitude;
    res->lqr.hover_field_along_axis_T = d.field_along_axis_T;
  }
}

// ---- Lockstep --------------------------------------------------------------------------------

RunResult Runtime::RunLockstep(devices::Environment* env, devices::SimClock* clock,
                               const CycleHook& hook, bool record_cycle_times) {
  if (env == nullptr || clock == nullptr || clock != dev_.clock) {
    throw std::invalid_argument("lockstep: needs the environment and the runtime's SimClock");
  }
  const auto wall0 = std::chrono::steady_clock::now();
  RunResult res;
  if (!config_.monitor_only) {  // no commands in monitor mode
    res.current_step_A.reserve(static_cast<std::size_t>(
        std::min(1e6, config_.duration_s * config_.controller.rate_hz + 16.0)));
  }
  have_last_command_ = false;
  res.scheduler = "lockstep";
  epoch_us_ = env->utime();
  const std::int64_t dt_us = env->step_us();
  const double dt = 1e-6 * static_cast<double>(dt_us);
  const long total_steps = std::lround(config_.duration_s / dt);
  const long ctrl_steps = StepsPer(1.0 / config_.controller.rate_hz, dt);
  if (dev_.tracker != nullptr) res.localizers["optotrak"];
  for (const auto& s : stages_) res.localizers[s->name];
  if (record_cycle_times) {
    res.cycle_compute_s.reserve(static_cast<std::size_t>(total_steps / ctrl_steps + 1));
    res.control_compute_s.reserve(static_cast<std::size_t>(total_steps / ctrl_steps + 1));
  }
  std::map<std::string, localize::PoseEstimate> latest;
  sensors::SensorFrame frame;
  Eigen::VectorXd frame_currents, latest_currents;
  bool have_frame = false, have_frame_truth = false;
  // A frame arrived since the last cycle's snapshot (frames complete on plant steps, not only
  // on control cycles: the HMC5983's 6 ms window never ends on one).
  bool new_frame = false;
  MagnetPose frame_truth;
  long saturated = 0, axes = 0;
  double localize_compute_s = 0.0;
  localize::PoseEstimate e;
  control::Setpoint sp;
  const control::ControlOutput* out = nullptr;
  MagnetPose truth;
  const bool monitor = config_.monitor_only;
  if (monitor) res.scheduler = "lockstep-monitor";
  for (long n = 0; monitor || n <= total_steps; ++n) {
    // Monitor mode: the environment's own time line (a replay jumps from event to event).
    const std::int64_t utime =
        monitor ? env->utime() : epoch_us_ + static_cast<std::int64_t>(n) * dt_us;
    const double t =
        monitor ? 1e-6 * static_cast<double>(utime - epoch_us_) : static_cast<double>(n) * dt;
    if (monitor && t > config_.duration_s) break;
    clock->Set(utime);
    env->Sample();
    if (dev_.tracker != nullptr) {
      while (dev_.tracker->Read(&e, 0.0)) {
        Score(&res.localizers["optotrak"], e);
        latest["optotrak"] = e;
        if (dev_.outbox != nullptr && dev_.publish_tracker) dev_.outbox->Pose("optotrak", e);
        if (control_is_tracker_) {
          if (Deliver(e)) ++res.poses_to_controller;
        }
      }
    }
    if (calibrated_sensors_ != nullptr && !stages_.empty() &&
        calibrated_sensors_->Read(&frame, 0.0) == sensors::ReadStatus::kOk) {
      ++res.frames;
      axes += frame.num_axes();
      saturated += frame.num_axes() - frame.num_valid();
      have_frame = new_frame = true;
      have_frame_truth =
          dev_.truth != nullptr && dev_.truth->TruthAt(frame.utime_sample, &frame_truth);
      if (dev_.outbox != nullptr) dev_.outbox->Frame(frame, dev_.frame_source);
      for (std::size_t k = 0; k < stages_.size(); ++k) {
        LocalizerStage& st = *stages_[k];
        const localize::PoseEstimate est = Solve(&st, frame, k == 0 ? &frame_currents : nullptr);
        if (k == 0 && dev_.currents != nullptr &&
            dev_.currents->Currents(utime, utime, &latest_currents) &&
            latest_currents.size() == frame_currents.size()) {
          res.window_vs_latest_A.push_back(
              (frame_currents - latest_currents).cwiseAbs().maxCoeff());
        }
        Score(&res.localizers[st.name], est);
        latest[st.name] = est;
        if (dev_.outbox != nullptr) dev_.outbox->Pose(st.name, est);
        if (st.in_loop) {
          if (Deliver(est)) ++res.poses_to_controller;
          localize_compute_s += est.solve_time_s;
        }
      }
    }
    if (monitor) {
      if (hook && new_frame) {
        CycleSnapshot snap;
        snap.t_s = t;
        snap.latest = &latest;
        snap.frame = &frame;
        snap.frame_currents_A = &frame_currents;
        snap.frame_truth = have_frame_truth ? &frame_truth : nullptr;
        snap.new_frame = true;
        snap.deadlines = &res.deadlines;
        if (!hook(snap)) {
          res.sim_time_s = t;
          break;
        }
      }
    } else if (n % ctrl_steps == 0) {
      bool have_truth = false;
      double err = 0.0;
      const std::string failure =
          ControlCycle(t, utime, &res, &sp, &out, &truth, &have_truth, &err);
      if (record_cycle_times) {
        res.cycle_compute_s.push_back(out->compute_time_s + localize_compute_s);
        res.control_compute_s.push_back(out->compute_time_s);
      }
      localize_compute_s = 0.0;
      if (!failure.empty()) {
        res.stable = false;
        res.failure = failure;
        res.fell_at_s = t;
        res.sim_time_s = t;
        break;
      }
      if (hook) {
        CycleSnapshot snap;
        snap.t_s = t;
        snap.setpoint = &sp;
        snap.control = out;
        snap.truth = have_truth ? &truth : nullptr;
        snap.tracking_error_m = err;
        snap.latest = &latest;
        snap.frame = have_frame ? &frame : nullptr;
        snap.frame_currents_A = have_frame ? &frame_currents : nullptr;
        snap.frame_truth = have_frame && have_frame_truth ? &frame_truth : nullptr;
        snap.new_frame = new_frame;
        new_frame = false;
        snap.deadlines = &res.deadlines;
        if (!hook(snap)) {
          res.sim_time_s = t;
          break;
        }
      }
    }
    env->Integrate();
    res.sim_time_s = t;
  }
  res.saturated_axis_fraction =
      axes > 0 ? static_cast<double>(saturated) / static_cast<double>(axes) : 0.0;
  Finish(&res);
  res.deadlines.cycles = res.control_cycles;
  res.deadlines.measured_rate_hz = res.control_rate_hz;
  res.wall_time_s = SecondsSince(wall0);
  res.realtime_factor = res.wall_time_s > 0.0 ? res.sim_time_s / res.wall_time_s : 0.0;
  return res;
}

// ---- Real time -------------------------------------------------------------------------------

struct Runtime::Shared {
  std::atomic<bool> stop{false};
  // Newest calibrated frame.
  std::mutex frame_mutex;
  std::condition_variable frame_cv;
  sensors::SensorFrame frame;
  std::uint64_t frame_seq = 0;
  // Newest in-loop estimate.
  std::mutex pose_mutex;
  localize::PoseEstimate pose;
  std::uint64_t pose_seq = 0;
  // Scheduling report.
  std::mutex report_mutex;
  RealtimeReport rt;
  void Fifo(const RealtimeOptions& o, int priority) {
    if (!o.enabled) return;
    std::string why;
    const bool ok = SetThreadFifo(priority, &why);
    std::lock_guard<std::mutex> lock(report_mutex);
    if (!ok) {
      rt.fifo = false;
      if (rt.warning.empty()) rt.warning = why;
    }
  }
};

RunResult Runtime::RunRealtime(devices::Environment* env, std::atomic<bool>* stop_ext,
                               const CycleHook& hook) {
  if (config_.monitor_only) {
    throw std::invalid_argument("realtime: monitor mode (monitor_only) runs in lockstep only");
  }
  const auto wall0 = std::chrono::steady_clock::now();
  devices::Clock& clock = *dev_.clock;
  RunResult res;
  res.current_step_A.reserve(static_cast<std::size_t>(
      std::min(1e6, config_.duration_s * config_.controller.rate_hz + 16.0)));
  // Poses come at up to the sensors' 1 kHz (or the tracker's rate): no growth in the loop.
  res.nis.reserve(static_cast<std::size_t>(std::min(1e6, config_.duration_s * 2000.0 + 64.0)));
  have_last_command_ = false;
  res.scheduler = "realtime";
  Shared sh;
  const RealtimeOptions& rto = config_.realtime;
  sh.rt.requested = rto.enabled;
  sh.rt.fifo = rto.enabled;
  sh.rt.priority = rto.enabled ? rto.priority : 0;
  if (rto.enabled && rto.lock_memory) {
    std::string why;
    sh.rt.memory_locked = LockMemory(&why);
    if (!sh.rt.memory_locked) sh.rt.warning = why;
  }
  if (dev_.tracker != nullptr) res.localizers["optotrak"];
  // The threads start first and wait for `go`: with locked memory each new thread's stack is
  // faulted in at creation, which takes a while. The run's clock starts after that.
  std::atomic<bool> go{false};
  auto wait_go = [&go] {
    while (!go.load()) std::this_thread::sleep_for(std::chrono::microseconds(200));
  };
  for (const auto& s : stages_) res.localizers[s->name];
  auto should_stop = [&] {
    return sh.stop.load() || (stop_ext != nullptr && stop_ext->load());
  };

  // Environment: paced to the clock, never ahead of it.
  std::thread env_thread;
  if (env != nullptr) {
    env_thread = std::thread([&] {
      sh.Fifo(rto, rto.priority - 5);
      wait_go();
      const std::int64_t max_lag = std::llround(rto.environment_max_lag_s * 1e6);
      while (!should_stop()) {
        const std::int64_t now = clock.NowMicros();
        const std::int64_t lag = now - env->utime();
        if (lag > max_lag) {
          env->Resync(now);
          ++res.environment_slips;
          res.environment_slipped_s += 1e-6 * static_cast<double>(lag);
        }
        while (!should_stop() && env->utime() <= now) {
          env->Sample();
          env->Integrate();
        }
        clock.SleepUntilMicros(now + 250);
      }
    });
  }

  // Sensor thread: frames -> calibration -> newest-frame slot.
  long frames = 0, saturated = 0, axes = 0, sensor_faults = 0;
  std::thread sensor_thread;
  if (calibrated_sensors_ != nullptr && !stages_.empty()) {
    sensor_thread = std::thread([&] {
      sh.Fifo(rto, rto.priority - 15);
      wait_go();
      sensors::SensorFrame f;
      while (!should_stop()) {
        const sensors::ReadStatus st = calibrated_sensors_->Read(&f, 0.05);
        if (st == sensors::ReadStatus::kEnd) break;
        if (st == sensors::ReadStatus::kFault) ++sensor_faults;
        if (st != sensors::ReadStatus::kOk) continue;
        ++frames;
        axes += f.num_axes();
        saturated += f.num_axes() - f.num_valid();
        if (dev_.outbox != nullptr) dev_.outbox->Frame(f, dev_.frame_source);
        {
          std::lock_guard<std::mutex> lock(sh.frame_mutex);
          sh.frame = f;
          ++sh.frame_seq;
        }
        sh.frame_cv.notify_all();
      }
    });
  }

  // Localizer threads: the newest frame only.
  std::vector<std::thread> loc_threads;
  for (auto& stage_ptr : stages_) {
    LocalizerStage* stage = stage_ptr.get();
    loc_threads.emplace_back([&, stage] {
      sh.Fifo(rto, rto.priority - 20);
      wait_go();
      std::uint64_t seen = 0;
      sensors::SensorFrame f;
      while (!should_stop()) {
        {
          std::unique_lock<std::mutex> lock(sh.frame_mutex);
          sh.frame_cv.wait_for(lock, std::chrono::milliseconds(50),
                               [&] { return sh.frame_seq != seen || should_stop(); });
          if (sh.frame_seq == seen) continue;
          seen = sh.frame_seq;
          f = sh.frame;
        }
        const localize::PoseEstimate est = Solve(stage, f, nullptr);
        Score(&stage->stats, est);
        if (dev_.outbox != nullptr) dev_.outbox->Pose(stage->name, est);
        if (stage->in_loop) {
          std::lock_guard<std::mutex> lock(sh.pose_mutex);
          if (sh.pose_seq == 0 || est.utime_sample > sh.pose.utime_sample) {
            sh.pose = est;
            ++sh.pose_seq;
          }
        }
      }
    });
  }

  // Controller thread: periodic, newest pose, no catch-up, deadline accounting.
  LatenessHistogram hist;
  std::thread ctrl_thread([&] {
    sh.Fifo(rto, rto.priority);
    wait_go();
    const std::int64_t period_us =
        std::max<std::int64_t>(1, std::llround(1e6 / config_.controller.rate_hz));
    const double late_s = rto.late_fraction * 1e-6 * static_cast<double>(period_us);
    res.deadlines.late_threshold_s = late_s;
    std::int64_t next = epoch_us_;
    std::uint64_t pose_seen = 0;
    std::int64_t last_tracker_sample = INT64_MIN;
    double last_status = -1e9, last_hook = -1e9;
    control::ControllerState last_state = control::ControllerState::kIdle;
    LocalizerStats& opt_stats = res.localizers["optotrak"];
    control::Setpoint sp;
    const control::ControlOutput* out = nullptr;
    MagnetPose truth;
    localize::PoseEstimate e, newest;
    double t = 0.0;
    while (!should_stop()) {
      clock.SleepUntilMicros(next);
      const std::int64_t now = clock.NowMicros();
      std::int64_t lateness = now - next;
      if (lateness >= period_us) {
        const std::int64_t missed = lateness / period_us;
        res.deadlines.skipped_cycles += static_cast<long>(missed);
        next += missed * period_us;
        lateness = now - next;
      }
      const double late = 1e-6 * static_cast<double>(lateness);
      hist.Add(late);
      res.deadlines.worst_lateness_s = std::max(res.deadlines.worst_lateness_s, late);
      if (late > late_s) ++res.deadlines.late_cycles;
      t = 1e-6 * static_cast<double>(now - epoch_us_);
      if (t >= config_.duration_s) break;
      // Newest tracker pose.
      bool have_tracker = false;
      if (dev_.tracker != nullptr) {
        // Bounded: a tracker flooding the bus cannot hold the control cycle in this loop; what
        // is left waits for the next cycle (only the newest pose is delivered anyway).
        constexpr int kMaxPosesPerCycle = 32;
        for (int k = 0; k < kMaxPosesPerCycle && dev_.tracker->Read(&e, 0.0); ++k) {
          Score(&opt_stats, e);
          if (dev_.outbox != nullptr && dev_.publish_tracker) dev_.outbox->Pose("optotrak", e);
          if (e.utime_sample > last_tracker_sample) {
            newest = e;
            have_tracker = true;
          }
        }
      }
      if (control_is_tracker_) {
        if (have_tracker) {
          last_tracker_sample = newest.utime_sample;
          if (Deliver(newest)) ++res.poses_to_controller;
        }
      } else {
        bool fresh = false;
        {
          std::lock_guard<std::mutex> lock(sh.pose_mutex);
          if (sh.pose_seq != pose_seen) {
            pose_seen = sh.pose_seq;
            e = sh.pose;
            fresh = true;
          }
        }
        if (fresh) {
          if (Deliver(e)) ++res.poses_to_controller;
        }
      }
      bool have_truth = false;
      double err = 0.0;
      const std::string failure = ControlCycle(t, now, &res, &sp, &out, &truth, &have_truth, &err);
      ++res.deadlines.cycles;
      const bool failed = !failure.empty();
      if (failed) {
        res.stable = false;
        res.failure = failure;
        res.fell_at_s = t;
      }
      // The last cycle of a failed run always publishes its status: a watchdog that tripped
      // in the cycle the magnet fell is on MAGLOC_STATUS, and so is why the run stopped.
      if (dev_.outbox != nullptr &&
          (failed || out->state != last_state || t - last_status >= 1.0 / config_.status_rate_hz)) {
        last_status = t;
        last_state = out->state;
        Outbox::Status s;
        s.utime = now;
        s.state = control::ToString(out->state);
        s.message = out->reason[0] != '\0' || !failed ? std::string(out->reason) : failure;
        s.localizer = config_.control_source;
        s.setpoint = sp;
        s.tracking_error_m = (out->estimate.position_m - sp.position_m).norm();
        s.residual = out->residual;
        s.cycle_time_s = out->compute_time_s;
        s.watchdog_trips = controller_->watchdog_trips();
        s.deadlines = res.deadlines;
        s.deadlines.measured_rate_hz = t > 0.0 ? static_cast<double>(res.deadlines.cycles) / t : 0.0;
        dev_.outbox->PublishStatus(s);
      }
      if (failed) break;
      if (hook && t - last_hook >= 0.1) {
        last_hook = t;
        res.deadlines.measured_rate_hz =
            t > 0.0 ? static_cast<double>(res.deadlines.cycles) / t : 0.0;
        CycleSnapshot snap;
        snap.t_s = t;
        snap.setpoint = &sp;
        snap.control = out;
        snap.truth = have_truth ? &truth : nullptr;
        snap.tracking_error_m = err;
        snap.deadlines = &res.deadlines;
        if (!hook(snap)) break;
      }
      next += period_us;
    }
    res.sim_time_s = std::min(t, config_.duration_s);
    sh.stop = true;
  });

  // The run starts now, after the set-up; an environment whose time line started earlier
  // jumps to it (the magnet is still in its launch fixture: nothing has commanded the coils).
  epoch_us_ = clock.NowMicros();
  if (env != nullptr) env->Resync(epoch_us_);
  go = true;
  ctrl_thread.join();
  sh.stop = true;
  sh.frame_cv.notify_all();
  if (sensor_thread.joinable()) sensor_thread.join();
  for (auto& th : loc_threads) th.join();
  if (env_thread.joinable()) env_thread.join();
  if (sh.rt.memory_locked) UnlockMemory();

  for (const auto& s : stages_) res.localizers[s->name] = s->stats;
  if (dev_.tracker == nullptr) res.localizers.erase("optotrak");
  res.frames = frames;
  res.saturated_axis_fraction =
      axes > 0 ? static_cast<double>(saturated) / static_cast<double>(axes) : 0.0;
  Finish(&res);
  res.deadlines.p99_lateness_s = hist.Quantile(0.99);
  res.deadlines.measured_rate_hz =
      res.sim_time_s > 0.0 ? static_cast<double>(res.deadlines.cycles) / res.sim_time_s : 0.0;
  res.realtime = sh.rt;
  res.wall_time_s = SecondsSince(wall0);
  res.realtime_factor = res.wall_time_s > 0.0 ? res.sim_time_s / res.wall_time_s : 0.0;
  return res;
}

}  // namespace magloc::runtime
