// The simulated rig behind the device interfaces (see world.h for the time line).
#include "magloc/world/world.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

#include "magloc/control/allocator.h"
#include "magloc/control/levitation_controller.h"
#include "magloc/physics/dipole.h"

namespace magloc::world {

namespace {

long StepsPer(double period_s, double dt_s) {
  const long n = std::lround(period_s / dt_s);
  return n < 1 ? 1 : n;
}

}  // namespace

std::string WorldConfig::Validate() const {
  if (!(plant_dt_s > 0.0) || plant_dt_s > 1e-3) return "plant_dt_s: must be in (0, 1 ms]";
  if (!(optotrak.rate_hz > 0.0)) return "optotrak.rate_hz: must be positive";
  if (!(imu_noise_rad >= 0.0)) return "imu_noise_rad: must be >= 0";
  if (!(history_s > 0.0)) return "history_s: must be positive";
  if (!(frames.period_s >= 0.0) || !(frames.first_s >= 0.0)) {
    return "frames: period and first sample time must be >= 0";
  }
  if (!std::isfinite(eddy_tau_s) || eddy_tau_s < 0.0 || eddy_tau_s > 0.1) {
    return "eddy_tau_s: must be in [0, 100 ms]";
  }
  if (std::string e = amplifier_errors.Validate(); !e.empty()) return e;
  if (magnet == Magnet::kAbsent && sensors_enabled) {
    return "magnet: absent only for a world that feeds a board's chips (sensors_enabled false)";
  }
  try {
    const sensors::SensorSpec spec = sensors::SensorSpecByName(sensor);
    if (const std::string e = spec.Validate(); !e.empty()) return "sensor: " + e;
    if (sensors_enabled && frames.period_s <= 0.0 && !(spec.rate_Hz > 0.0)) {
      return "frames.period_s: the sensor '" + sensor + "' has no rate; give a frame period";
    }
  } catch (const std::exception& e) {
    return std::string("sensor: ") + e.what();
  }
  return "";
}

// ---- Devices ---------------------------------------------------------------------------------

class World::ArrayDevice final : public sensors::SensorArray {
 public:
  explicit ArrayDevice(World* w) : w_(w) {}
  int num_sensors() const override { return w_->plant_rig_.num_sensors(); }
  sensors::ReadStatus Read(sensors::SensorFrame* frame, double timeout_s) override {
    std::unique_lock<std::mutex> lock(w_->mutex_);
    if (!w_->frame_ready_ && !w_->closed_ && timeout_s > 0.0) {
      w_->cv_.wait_for(lock, std::chrono::duration<double>(timeout_s),
                       [&] { return w_->frame_ready_ || w_->closed_; });
    }
    if (w_->frame_ready_) {
      *frame = w_->frame_;
      w_->frame_ready_ = false;
      return sensors::ReadStatus::kOk;
    }
    return w_->closed_ ? sensors::ReadStatus::kEnd : sensors::ReadStatus::kTimeout;
  }
  std::string Describe() const override {
    return fmt::format("sim {} (world seed {})", w_->config_.sensor, w_->config_.seed);
  }

 private:
  World* w_;
};

class World::DriverDevice final : public control::CoilDriver {
 public:
  explicit DriverDevice(World* w) : w_(w) {}
  int num_coils() const override { return w_->amps_->num_coils(); }
  void Command(const control::CoilVector& currents_A, std::int64_t utime) override {
    std::lock_guard<std::mutex> lock(w_->mutex_);
    w_->amps_->Command(currents_A, utime);
    // Out of the launch fixture once the controller drives the coils (unless it is held).
    w_->released_ = w_->config_.magnet == WorldConfig::Magnet::kFree;
    ++w_->report_.commands;
  }
  const control::DriverFaults& faults() const override { return w_->amps_->faults(); }

 private:
  World* w_;
};

class World::TrackerDevice final : public control::Tracker {
 public:
  explicit TrackerDevice(World* w) : w_(w) {}
  bool Read(localize::PoseEstimate* out, double timeout_s) override {
    std::unique_lock<std::mutex> lock(w_->mutex_);
    if (!w_->pose_ready_ && !w_->closed_ && timeout_s > 0.0) {
      w_->cv_.wait_for(lock, std::chrono::duration<double>(timeout_s),
                       [&] { return w_->pose_ready_ || w_->closed_; });
    }
    if (!w_->pose_ready_) return false;
    *out = w_->pose_;
    w_->pose_ready_ = false;
    return true;
  }
  std::string Describe() const override { return w_->optotrak_->Describe(); }

 private:
  World* w_;
};

class World::MonitorDevice final : public devices::CurrentMonitor {
 public:
  explicit MonitorDevice(World* w) : w_(w) {}
  bool Currents(std::int64_t from_utime, std::int64_t to_utime,
                Eigen::VectorXd* currents_A) override {
    std::lock_guard<std::mutex> lock(w_->mutex_);
    const sensors::CurrentHistory& h = *w_->measured_;
    if (h.empty()) return false;
    currents_A->resize(h.num_coils());
    // The amplifiers' currents are continuous: linear between plant steps, exact means.
    return to_utime <= from_utime ? h.At(to_utime, currents_A)
                                  : h.Average(from_utime, to_utime, currents_A);
  }

 private:
  World* w_;
};

class World::ImuDevice final : public devices::DirectionSource {
 public:
  explicit ImuDevice(World* w) : w_(w) {}
  bool DirectionAt(std::int64_t utime, Eigen::Vector3d* direction) override {
    std::lock_guard<std::mutex> lock(w_->mutex_);
    bool found = false;
    std::int64_t best = 0;
    for (const auto& [t, u] : w_->imu_ring_) {
      if (t <= utime && (!found || t > best) && u.squaredNorm() > 0.0) {
        best = t;
        *direction = u;
        found = true;
      }
    }
    return found;
  }

 private:
  World* w_;
};

class World::TruthDevice final : public devices::TruthSource {
 public:
  explicit TruthDevice(World* w) : w_(w) {}
  bool TruthAt(std::int64_t utime, MagnetPose* pose) override {
    std::lock_guard<std::mutex> lock(w_->mutex_);
    if (w_->history_count_ == 0) return false;
    *pose = w_->Find(utime)->pose;
    return true;
  }

 private:
  World* w_;
};

// ---- World -----------------------------------------------------------------------------------

World::World(const Rig& model_rig, const WorldConfig& config)
    : model_rig_(model_rig), plant_rig_(model_rig), config_(config),
      imu_rng_(config.seed ^ 0x1A1ULL) {
  if (const std::string e = config_.Validate(); !e.empty()) {
    throw std::invalid_argument("world config: " + e);
  }
  spec_ = sensors::SensorSpecByName(config_.sensor);
  plant_rig_.coils = control::PerturbCoils(model_rig.coils, config_.coil_error, config_.seed);
  plant_coils_ = std::make_shared<const physics::CoilArrayField>(
      physics::MakeCoilArray(plant_rig_, config_.plant_field));
  amps_ = std::make_unique<control::SimulatedCoilDriver>(plant_rig_, config_.amplifier);
  plant_ = std::make_unique<control::MagnetPlant>(model_rig.magnet, plant_coils_, config_.plant,
                                                  config_.initial);
  optotrak_ = std::make_unique<control::SimulatedOptotrak>(config_.optotrak, config_.seed);
  const double dt = config_.plant_dt_s;
  dt_us_ = std::llround(dt * 1e6);
  // Also without the array: the virtual board's chips read FieldAtSensor, up to a few thousand
  // times a second.
  plant_gain_ = physics::GainMatrix(plant_rig_, *plant_coils_);
  if (config_.sensors_enabled) {
    sensors::SensorModelOptions so;
    so.spec = spec_;
    so.noise.background_T = config_.plant.background_field_T;
    so.seed = config_.seed + 17;
    so.timing = config_.sensor_timing;
    so.eddy_tau_s = config_.eddy_tau_s;
    so.amplifier = config_.amplifier_errors;
    // The lagged currents over the longest window and then some, and over a frame period (a
    // chip's overload sees the field between its frames).
    const double between_frames =
        config_.frames.period_s > 0.0 ? config_.frames.period_s : spec_.Period_s();
    so.history_capacity =
        static_cast<int>(std::max({64L, 2 * StepsPer(spec_.conversion_window_s + 4e-3, dt),
                                   StepsPer(between_frames, dt) + 8}));
    array_ = std::make_unique<sensors::SensorModel>(plant_rig_, plant_gain_, so);
  }
  opt_steps_ = StepsPer(1.0 / config_.optotrak.rate_hz, dt);
  const double frame_period =
      config_.frames.period_s > 0.0 ? config_.frames.period_s : 1.0 / spec_.rate_Hz;
  sensor_steps_ = config_.sensors_enabled ? StepsPer(frame_period, dt) : 1;
  // The alternation's frame triggers on the controller's microsecond grid (settle + k period,
  // AlternationConfig::InWindow): accumulated doubles could drift off it.
  next_alt_us_ = std::llround(config_.frames.first_s * 1e6);
  alt_period_us_ = std::max<std::int64_t>(1, std::llround(frame_period * 1e6));
  const std::size_t cap =
      static_cast<std::size_t>(std::max(16L, std::lround(config_.history_s / dt)));
  history_.resize(cap);
  measured_ = std::make_unique<sensors::CurrentHistory>(plant_rig_.num_coils(),
                                                        static_cast<int>(cap));
  for (Stamped& s : history_) s.currents_A.setZero(plant_rig_.num_coils());
  imu_ring_.assign(64, {0, Eigen::Vector3d::Zero()});
  array_dev_ = std::make_unique<ArrayDevice>(this);
  driver_dev_ = std::make_unique<DriverDevice>(this);
  tracker_dev_ = std::make_unique<TrackerDevice>(this);
  monitor_dev_ = std::make_unique<MonitorDevice>(this);
  imu_dev_ = std::make_unique<ImuDevice>(this);
  truth_dev_ = std::make_unique<TruthDevice>(this);
}

World::~World() = default;

sensors::SensorArray& World::sensor_array() { return *array_dev_; }
control::CoilDriver& World::coil_driver() { return *driver_dev_; }
control::Tracker& World::tracker() { return *tracker_dev_; }
devices::CurrentMonitor& World::current_monitor() { return *monitor_dev_; }
devices::DirectionSource& World::imu() { return *imu_dev_; }
devices::TruthSource& World::truth() { return *truth_dev_; }

std::int64_t World::utime() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return epoch_us_ + static_cast<std::int64_t>(n_) * dt_us_;
}

const World::Stamped* World::Find(std::int64_t utime) const {
  // The newest entry at or before `utime` (the oldest if `utime` precedes the history).
  const std::size_t cap = history_.size();
  const std::size_t first = (history_head_ + cap - history_count_) % cap;
  std::size_t lo = 0, hi = history_count_;  // Invariant: entries < lo are <= utime.
  while (lo < hi) {
    const std::size_t mid = (lo + hi) / 2;
    if (history_[(first + mid) % cap].utime <= utime) {
      lo = mid + 1;
    } else {
      hi = mid;
    }
  }
  const std::size_t idx = lo == 0 ? 0 : lo - 1;
  return &history_[(first + idx) % cap];
}

void World::Sample() {
  bool tap_truth = false, tap_currents = false;
  std::int64_t tap_utime = 0;
  control::PlantState tap_state;
  control::CoilVector tap_I;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const double t = static_cast<double>(n_) * config_.plant_dt_s;
    const std::int64_t t_us = epoch_us_ + static_cast<std::int64_t>(n_) * dt_us_;
    const control::PlantState& st = plant_->state();
    const MagnetPose truth = st.pose;
    Stamped& h = history_[history_head_];
    h.utime = t_us;
    h.currents_A = amps_->currents_A();
    h.pose = truth;
    history_head_ = (history_head_ + 1) % history_.size();
    history_count_ = std::min(history_count_ + 1, history_.size());
    measured_->Push(t_us, h.currents_A);
    if (array_) array_->PushCurrents(t_us, h.currents_A);

    if (n_ % opt_steps_ == 0) {
      const double drop = config_.optotrak.dropout_after_s;
      if ((drop < 0.0 || t < drop) && config_.magnet != WorldConfig::Magnet::kAbsent) {
        pose_ = optotrak_->Measure(truth, t_us);
        pose_ready_ = true;
      }
      if (taps_.on_truth) {
        tap_truth = true;
        tap_state = st;
      }
    }
    bool due = false;
    if (array_) {
      // A conversion ends before the next one starts (the chips are busy until data ready).
      CompleteConversion(t_us);
      if (config_.frames.first_s > 0.0) {
        if (static_cast<std::int64_t>(n_) * dt_us_ >= next_alt_us_) {
          due = !converting_;
          next_alt_us_ += alt_period_us_;
        }
      } else {
        due = n_ % sensor_steps_ == 0 && !converting_;
      }
    }
    if (due) {
      converting_ = true;
      conversion_start_us_ = t_us;
      CompleteConversion(t_us);  // An instant sample is complete at its trigger.
      if (taps_.on_currents && !taps_.currents_every_step) {
        tap_currents = true;
        tap_I = amps_->currents_A();
      }
    }
    if (taps_.on_currents && taps_.currents_every_step) {
      tap_currents = true;
      tap_I = amps_->currents_A();
    }
    tap_utime = t_us;
  }
  cv_.notify_all();
  // Outside the lock: a tap that blocks must not hold up the devices' readers.
  if (tap_truth) taps_.on_truth(tap_utime, tap_state);
  if (tap_currents) taps_.on_currents(tap_utime, tap_I);
}

void World::CompleteConversion(std::int64_t t_us) {
  if (!converting_ || t_us < array_->ReadyAt(conversion_start_us_)) return;
  converting_ = false;
  array_->Read(conversion_start_us_, [this](std::int64_t u) { return Find(u)->pose; }, &frame_);
  frame_ready_ = true;
  ++report_.frames;
  report_.total_axes += frame_.num_axes();
  report_.saturated_axes += frame_.num_axes() - frame_.num_valid();
  report_.masked_axes = array_->counts().masked;
  report_.overflow_axes = array_->counts().overflow;
  report_.overload_events = array_->overload_events();
  // The IMU reads at the frame's time (the given-orientation localizer asks for it there).
  const MagnetPose at = Find(frame_.utime_sample)->pose;
  Eigen::Vector3d e1, e2;
  control::PerpendicularBasis(at.direction, &e1, &e2);
  const double a = normal_(imu_rng_), b = normal_(imu_rng_);
  imu_ring_[imu_head_] = {frame_.utime_sample,
                          control::RotateDirection(at.direction,
                                                   config_.imu_noise_rad * (a * e1 + b * e2))};
  imu_head_ = (imu_head_ + 1) % imu_ring_.size();
}

Eigen::VectorXd World::ZeroCurrentOffsets() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!array_ || plant_gain_.size() == 0) return Eigen::VectorXd();
  return plant_gain_ * array_->amplifier_errors().offset_A;
}

void World::Integrate() {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::int64_t t_us = epoch_us_ + static_cast<std::int64_t>(n_) * dt_us_;
  amps_->Advance(t_us, config_.plant_dt_s);
  if (released_) plant_->Step(amps_->currents_A(), config_.plant_dt_s);
  report_.max_abs_current_A =
      std::max(report_.max_abs_current_A, amps_->currents_A().cwiseAbs().maxCoeff());
  ++n_;
}

void World::Resync(std::int64_t utime) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::int64_t now = epoch_us_ + static_cast<std::int64_t>(n_) * dt_us_;
  if (utime > now) epoch_us_ += utime - now;
}

void World::Close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
  }
  cv_.notify_all();
}

control::PlantState World::state() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return plant_->state();
}

control::CoilVector World::currents_A() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return amps_->currents_A();
}

WorldReport World::report() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return report_;
}

Eigen::Vector3d World::MagnetFieldAt(const MagnetPose& pose, const Eigen::Vector3d& point) const {
  if (config_.magnet == WorldConfig::Magnet::kAbsent) return Eigen::Vector3d::Zero();
  return physics::CylinderMagnetField(model_rig_.magnet, pose, point);
}

Eigen::Vector3d World::FieldAtSensor(int s) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (s < 0 || s >= plant_rig_.num_sensors()) return Eigen::Vector3d::Zero();
  const SensorSite& site = plant_rig_.sensors[static_cast<std::size_t>(s)];
  const MagnetPose& p = plant_->state().pose;
  Eigen::Vector3d b =
      site.axes * (MagnetFieldAt(p, site.position_m) + config_.plant.background_field_T);
  const control::CoilVector& I = amps_->currents_A();
  if (plant_gain_.size() == 0) {
    // A rig without sensors in its gain matrix: evaluate the coils here.
    for (int i = 0; i < plant_coils_->num_coils(); ++i) {
      if (I[i] == 0.0) continue;
      b += I[i] * (site.axes * plant_coils_->FieldPerAmp(i, site.position_m));
    }
  } else {
    b += plant_gain_.middleRows<3>(3 * s) * Eigen::VectorXd(I);
  }
  return b;
}

void World::StateAt(std::int64_t utime, Eigen::VectorXd* currents_A, MagnetPose* pose) const {
  const Stamped* a = Find(utime);
  const std::size_t cap = history_.size();
  const std::size_t newest = (history_head_ + cap - 1) % cap;
  const auto idx = static_cast<std::size_t>(a - history_.data());
  const Stamped* b = idx == newest ? a : &history_[(idx + 1) % cap];
  double w = 0.0;
  if (b != a && b->utime > a->utime && utime > a->utime) {
    w = std::min(1.0,
                 static_cast<double>(utime - a->utime) / static_cast<double>(b->utime - a->utime));
  }
  const int n = plant_rig_.num_coils();
  currents_A->resize(n);
  for (int i = 0; i < n; ++i)
    (*currents_A)[i] = (1.0 - w) * a->currents_A[i] + w * b->currents_A[i];
  *pose = a->pose;
  pose->position_m = (1.0 - w) * a->pose.position_m + w * b->pose.position_m;
}

Eigen::Vector3d World::FieldAtSensorAt(int s, std::int64_t utime) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (s < 0 || s >= plant_rig_.num_sensors() || history_count_ == 0 ||
      plant_gain_.rows() < 3 * plant_rig_.num_sensors()) {
    return Eigen::Vector3d::Zero();
  }
  Eigen::VectorXd I;
  MagnetPose p;
  StateAt(utime, &I, &p);
  const SensorSite& site = plant_rig_.sensors[static_cast<std::size_t>(s)];
  return site.axes * (MagnetFieldAt(p, site.position_m) + config_.plant.background_field_T) +
         plant_gain_.middleRows<3>(3 * s) * I;
}

void World::MeanFieldAtSensors(std::int64_t t0, std::int64_t t1, Eigen::VectorXd* out) const {
  std::unique_lock<std::mutex> lock(mutex_);
  const int ns = plant_rig_.num_sensors();
  out->setZero(3 * ns);
  if (history_count_ == 0 || plant_gain_.rows() < 3 * ns) return;
  if (t1 < t0) std::swap(t0, t1);
  // Mean current: trapezoids between the window's ends and every step inside it.
  Eigen::VectorXd I0, I1, sum = Eigen::VectorXd::Zero(plant_rig_.num_coils());
  MagnetPose p0, p1, pm;
  StateAt(t0, &I0, &p0);
  StateAt(t1, &I1, &p1);
  Eigen::VectorXd mean_I = I0;
  if (t1 > t0) {
    const std::size_t cap = history_.size();
    const std::size_t first = (history_head_ + cap - history_count_) % cap;
    std::int64_t prev_t = t0;
    Eigen::VectorXd prev_I = I0;
    for (std::size_t k = 0; k < history_count_; ++k) {
      const Stamped& h = history_[(first + k) % cap];
      if (h.utime <= t0) continue;
      if (h.utime >= t1) break;
      Eigen::VectorXd c(plant_rig_.num_coils());
      for (int i = 0; i < c.size(); ++i) c[i] = h.currents_A[i];
      sum += 0.5 * static_cast<double>(h.utime - prev_t) * (prev_I + c);
      prev_t = h.utime;
      prev_I = c;
    }
    sum += 0.5 * static_cast<double>(t1 - prev_t) * (prev_I + I1);
    mean_I = sum / static_cast<double>(t1 - t0);
  }
  Eigen::VectorXd unused;
  StateAt(t0 + (t1 - t0) / 2, &unused, &pm);
  // The field evaluations need no lock (the rig and the gain are fixed): the plant loop must
  // not wait for them.
  lock.unlock();
  *out = plant_gain_ * mean_I;
  for (int s = 0; s < ns; ++s) {
    const SensorSite& site = plant_rig_.sensors[static_cast<std::size_t>(s)];
    const Eigen::Vector3d b =
        (MagnetFieldAt(p0, site.position_m) + 4.0 * MagnetFieldAt(pm, site.position_m) +
         MagnetFieldAt(p1, site.position_m)) /
        6.0;
    out->segment<3>(3 * s) += site.axes * (b + config_.plant.background_field_T);
  }
}

}  // namespace magloc::world
