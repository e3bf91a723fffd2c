// World: the simulated rig behind the device interfaces. It owns the plant (the magnet as a
// rigid body over the REAL coils: the model's coils perturbed by `coil_error` with `seed`), the
// amplifiers (R-L coils behind current-mode amplifiers, with the command latency), the
// simulated Optotrak, an IMU (truth plus noise, for the given-orientation localizer) and the
// simulated magnetometer array, and it exposes them only as devices:
//
//   sensor_array()     sensors::SensorArray   frames, one per frame schedule tick
//   coil_driver()      control::CoilDriver    current commands -> amplifiers
//   tracker()          control::Tracker       Optotrak poses at its rate (until a dropout)
//   current_monitor()  devices::CurrentMonitor  the currents actually flowing, with history
//   imu()              devices::DirectionSource the direction at each frame's sample time
//   truth()            devices::TruthSource     the true pose, with history (scoring only)
//
// Nothing here knows the controller or the localizers. The world is a devices::Environment:
// a scheduler calls Sample() then Integrate() once per plant step (lockstep), or paces the same
// calls to the wall clock in a thread (real time). Readers on other threads block in Read()
// until the world has produced a sample (a condition variable), so the same devices serve both.
//
// Time line of one step at t = epoch + n dt (integer microseconds):
//   Sample():    the currents flowing now enter the current history (the monitor's and the
//                sensor model's); an Optotrak sample every 1/rate (n % steps == 0), visible
//                until the dropout; a conversion starts when the frame schedule is due and the
//                array is not busy, and a frame becomes readable when its conversion is complete
//                (sensors::SensorModel: the field averaged over the conversion window — the
//                magnet from the world's pose history, the coils from the current history
//                through the eddy lag, amplifier zero offsets and PWM ripple, Earth's field —
//                stamped at the window's centre; with timing "instant", a sample at the
//                trigger, readable at once); the IMU draws its reading at the frame's time.
//   Integrate(): the amplifiers advance the coil currents with the commands due by t, and the
//                plant integrates over dt once released (the magnet rests in its launch fixture
//                until the first current command arrives).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "magloc/control/coil_driver.h"
#include "magloc/control/coil_model_error.h"
#include "magloc/control/plant.h"
#include "magloc/control/tracker.h"
#include "magloc/core/rig.h"
#include "magloc/devices/devices.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/current_history.h"
#include "magloc/sensors/sensor_model.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::world {

struct FrameSchedule {
  /// A frame every period (s); 0 = the sensor's rate (spec.rate_Hz).
  double period_s = 0.0;
  /// With a first sample time > 0 (alternation: settle into each window), frames come at
  /// first_s + k period_s; otherwise on the plant steps that are multiples of the period.
  double first_s = 0.0;
};

struct WorldConfig {
  std::string sensor = "hmc5983";  ///< hmc5983 | future | ideal (sensors::SensorSpecByName).
  bool sensors_enabled = true;     ///< False: no magnetometer frames at all.
  FrameSchedule frames;
  control::CoilModelError coil_error = control::ParseCoilModelError("realistic");
  std::uint64_t seed = 1;
  double plant_dt_s = 125e-6;
  physics::CoilModelKind plant_field = physics::CoilModelKind::kTable;
  control::PlantConfig plant;
  control::AmplifierConfig amplifier;
  control::OptotrakConfig optotrak;
  /// Window (a reading averages its conversion window) or instant (a sample at the trigger).
  sensors::SensorTiming sensor_timing = sensors::SensorTiming::kWindow;
  /// Eddy-current lag of the coil field at the sensors (s, first order; 0 = none).
  double eddy_tau_s = 0.0;
  /// Amplifier errors the sensors see (the current monitor does not report them).
  sensors::AmplifierErrorModel amplifier_errors = DefaultAmplifierErrors();
  static sensors::AmplifierErrorModel DefaultAmplifierErrors() {
    sensors::AmplifierErrorModel a;
    a.zero_offset_sigma_A = 2e-3;
    a.ripple_A = 10e-3;
    a.ripple_hz = 20e3;
    return a;
  }
  double imu_noise_rad = 2e-3;  ///< 1 sigma of the IMU direction (rad).
  control::PlantState initial;  ///< Where the magnet starts (the launch fixture).
  /// The magnet in the plant: kFree rests in its launch fixture until the first coil command,
  /// then flies; kHeld stays in the fixture whatever the coils do (the coil test with the
  /// magnet); kAbsent is not there (the coil test without it: no field, no Optotrak pose). A
  /// world with its own sensors (sensors_enabled) needs the magnet present.
  enum class Magnet { kFree, kHeld, kAbsent } magnet = Magnet::kFree;
  /// History kept for the current monitor and the truth (s).
  double history_s = 0.5;
  /// @return "" if valid, else "key: what is wrong".
  std::string Validate() const;
};

/// What the world saw during a run (the truth side of the result).
struct WorldReport {
  double max_abs_current_A = 0.0;
  long frames = 0;
  long saturated_axes = 0, total_axes = 0;
  long masked_axes = 0;    ///< Beyond the rated range (the ADC still read a number).
  long overflow_axes = 0;  ///< At the ADC overflow code.
  long overload_events = 0;  ///< Chips driven beyond their rated range.
  long commands = 0;
};

class World final : public devices::Environment {
 public:
  /// `model_rig` is the lab's model (nominal coils); the plant's coils are derived from it.
  /// @throws std::invalid_argument for an invalid config.
  World(const Rig& model_rig, const WorldConfig& config);
  ~World() override;
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  // devices::Environment
  std::int64_t step_us() const override { return dt_us_; }
  std::int64_t utime() const override;
  void Sample() override;
  void Integrate() override;
  void Resync(std::int64_t utime) override;

  /// Shifts the world's time base: step n is at epoch + n dt (call before the first step).
  void set_epoch_us(std::int64_t epoch) { epoch_us_ = epoch; }

  sensors::SensorArray& sensor_array();
  control::CoilDriver& coil_driver();
  control::Tracker& tracker();
  devices::CurrentMonitor& current_monitor();
  devices::DirectionSource& imu();
  devices::TruthSource& truth();

  /// Called (on the stepping thread, world not locked) for each Optotrak sample and each frame:
  /// for a bus bridge that publishes them. Set before the first step.
  struct Taps {
    std::function<void(std::int64_t utime, const control::PlantState& truth)> on_truth;
    std::function<void(std::int64_t utime, const control::CoilVector& currents_A)> on_currents;
    /// on_currents at every plant step (the whole history the world's current monitor keeps,
    /// so a recording can reproduce the localizers' window means), not once per frame.
    bool currents_every_step = false;
  };
  void set_taps(Taps taps) { taps_ = std::move(taps); }

  /// Ends blocking reads (they return kEnd / false); for shutting down a threaded run.
  void Close();

  /// The plant's coils (the truth; for in-place calibration sessions and tests).
  const Rig& plant_rig() const { return plant_rig_; }
  const sensors::SensorSpec& spec() const { return spec_; }
  /// Snapshot of the state (locks).
  control::PlantState state() const;
  control::CoilVector currents_A() const;
  WorldReport report() const;
  /// The lab's offset calibration of the sensor board (T, 3S, on the sensors' axes): what the
  /// array reads with the amplifiers on at a 0 A command and no magnet, less the background
  /// (Earth's field, which the runtime's calibration stage removes): the field of the
  /// amplifiers' zero offsets. Empty without sensors.
  Eigen::VectorXd ZeroCurrentOffsets() const;
  /// The field (T) the board's sensor `s` sees now on its ideal axes: magnet (cylinder) +
  /// coils x currents + background (for the virtual board's chips).
  Eigen::Vector3d FieldAtSensor(int s) const;
  /// The same at `utime` (shared time base) from the world's history: currents and magnet
  /// position interpolated linearly between plant steps, the direction of the step before;
  /// held beyond the history's ends (a time after the newest step is the newest state).
  Eigen::Vector3d FieldAtSensorAt(int s, std::int64_t utime) const;
  /// The mean over [t0_utime, t1_utime] of that field at every sensor (3S, T): G times the
  /// exact mean of the currents (linear between plant steps), the magnet's field by Simpson's
  /// rule (window start, middle, end), plus the background. Out is resized.
  void MeanFieldAtSensors(std::int64_t t0_utime, std::int64_t t1_utime,
                          Eigen::VectorXd* field_T) const;

 private:
  class ArrayDevice;
  class DriverDevice;
  class TrackerDevice;
  class MonitorDevice;
  class ImuDevice;
  class TruthDevice;
  struct Stamped {
    std::int64_t utime = 0;
    control::CoilVector currents_A;
    MagnetPose pose;
  };
  const Stamped* Find(std::int64_t utime) const;  // locked
  /// Currents and pose at `utime`, interpolated between steps (locked; history not empty).
  void StateAt(std::int64_t utime, Eigen::VectorXd* currents_A, MagnetPose* pose) const;
  /// The magnet's field at `point` (zero when it is absent; needs no lock).
  Eigen::Vector3d MagnetFieldAt(const MagnetPose& pose, const Eigen::Vector3d& point) const;

  Rig model_rig_, plant_rig_;
  WorldConfig config_;
  sensors::SensorSpec spec_;
  std::shared_ptr<const physics::CoilArrayField> plant_coils_;
  Eigen::MatrixXd plant_gain_;
  std::unique_ptr<control::MagnetPlant> plant_;
  std::unique_ptr<control::SimulatedCoilDriver> amps_;
  std::unique_ptr<control::SimulatedOptotrak> optotrak_;
  std::unique_ptr<sensors::SensorModel> array_;
  std::unique_ptr<sensors::CurrentHistory> measured_;  ///< What the current monitor reports.
  bool converting_ = false;
  std::int64_t conversion_start_us_ = 0;
  void CompleteConversion(std::int64_t t_us);  // locked
  std::mt19937_64 imu_rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};

  std::int64_t dt_us_ = 125, epoch_us_ = 0;
  long n_ = 0;
  long opt_steps_ = 1, sensor_steps_ = 1;
  std::int64_t next_alt_us_ = 0, alt_period_us_ = 1;  ///< From the start of the run.
  bool released_ = false;
  bool closed_ = false;
  Taps taps_;
  WorldReport report_;

  // Mailboxes (single slot: the newest sample wins) and histories, under mutex_.
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool frame_ready_ = false;
  sensors::SensorFrame frame_;
  bool pose_ready_ = false;
  localize::PoseEstimate pose_;
  std::vector<Stamped> history_;  ///< Ring, one entry per step.
  std::size_t history_head_ = 0, history_count_ = 0;
  std::vector<std::pair<std::int64_t, Eigen::Vector3d>> imu_ring_;
  std::size_t imu_head_ = 0;

  std::unique_ptr<ArrayDevice> array_dev_;
  std::unique_ptr<DriverDevice> driver_dev_;
  std::unique_ptr<TrackerDevice> tracker_dev_;
  std::unique_ptr<MonitorDevice> monitor_dev_;
  std::unique_ptr<ImuDevice> imu_dev_;
  std::unique_ptr<TruthDevice> truth_dev_;
};

}  // namespace magloc::world
