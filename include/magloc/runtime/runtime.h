// Runtime: the one closed loop of magloc, wired once over the device interfaces and run by one
// of two schedulers.
//
// Stages (each a plain single-threaded step; the schedulers decide when and on which thread):
//   1. sensor source   sensors::SensorArray::Read -> a raw frame (hardware, simulated, replay)
//   2. calibration     every frame is read through one calib::CalibratedSensorArray: the
//                      array calibration (Devices::calibration) when there is one, then the
//                      offsets - the devices' own (Devices::calibration: the amplifiers'
//                      zero-current field) and Earth's field as the model believes it
//                      (config.controller.background_field_T, on each sensor's axes) -
//                      removed from every valid axis (calib/calibrated_sensor_array.h)
//   3. localizers      each Localizer solves the calibrated frame with the coil currents
//                      the sensors saw: the measured currents (devices::CurrentMonitor)
//                      averaged over the frame's conversion window [utime_sample - window/2,
//                      utime_sample + window/2] (at utime_sample for an instant frame), seen
//                      through the lab's model of the eddy lag when one is configured; and, for
//                      the given-orientation localizer, the direction at that time
//                      (devices::DirectionSource, else the setpoint direction) -> estimates
//   4. pose sources    the tracker (control::Tracker, the Optotrak) -> estimates
//   5. control         the controller follows ONE pose source (config.control_source):
//                      LevitationController::OnPose with its estimates (time-stamped at their
//                      sample), ::Step at the control rate (estimator, control law, allocator
//                      inside), then the coil driver (control::CoilDriver::Command) unless idle
//   6. monitor         at every control cycle (both schedulers, one rate): tracking error and
//                      the stability envelope, against the truth when a devices::TruthSource
//                      is given (simulation), else against the controller's own estimate
// Every estimate is scored against the truth at its sample time when there is one.
//
// Monitor mode (RuntimeConfig::monitor_only; lockstep only): stages 1-4 and the scores, no
// controller and no coil driver: the open loop of a replay (runtime/replay_devices.h), whose
// environment sets the clock to each recorded event in turn.
//
// Time: the clock gives microseconds of the shared time base; the run starts at the clock's
// time `epoch` and the controller sees seconds since then (estimates' utime_sample are
// re-based the same way). Devices stamp samples in the shared time base.
//
// Schedulers:
//   RunLockstep   one thread, a devices::SimClock and a devices::Environment (the simulated
//                 world) advanced together, plant step by plant step: Sample(), then every
//                 pending tracker pose and frame, then the control cycle when due, then
//                 Integrate(). Deterministic for a given seed; as fast as the CPU allows (an
//                 on_cycle hook may pace it).
//   RunRealtime   threads on a devices::WallClock: the environment (if any, paced to the
//                 clock), the sensor thread (frames -> calibration -> a newest-frame slot),
//                 one thread per localizer (newest frame only; a backlog is dropped), and the
//                 controller thread: periodic at the control rate, each cycle takes the newest
//                 tracker pose and the newest in-loop estimate, never runs catch-up cycles
//                 (missed deadlines are skipped and counted), and accounts its lateness. With
//                 permission (root or CAP_SYS_NICE) the threads run SCHED_FIFO and memory is
//                 locked (mlockall); otherwise one warning line. Everything the stages produce
//                 goes to the Outbox (the bus: MAGLOC_FRAME, MAGLOC_POSE_*, MAGLOC_CURRENTS,
//                 MAGLOC_STATUS) off the control thread.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "magloc/calib/calibrated_sensor_array.h"
#include "magloc/control/coil_driver.h"
#include "magloc/control/levitation_controller.h"
#include "magloc/control/setpoint_path.h"
#include "magloc/control/tracker.h"
#include "magloc/core/rig.h"
#include "magloc/devices/devices.h"
#include "magloc/localize/localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/runtime/realtime.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::runtime {

struct RuntimeConfig {
  /// Pose source the controller follows: "optotrak" (the tracker) or a localizer's name.
  std::string control_source = "optotrak";
  double duration_s = 10.0;
  /// Stability envelope: never farther than this from the setpoint, never tilted more.
  double envelope_m = 0.010;
  double envelope_rad = 0.5;
  /// Time (s) from the start that the scores skip (the pick-up transient).
  double score_after_s = 0.5;
  /// Calibration stage: subtract the modelled background field (controller.background_field_T).
  bool subtract_background = true;
  /// Open loop: sensor source, calibration, localizers, pose sources and their scores only; no
  /// controller is built or stepped and Devices::coils may be null (control_source is unused).
  /// Lockstep only; the step times are the environment's (env->utime() after each Integrate(),
  /// which may jump), and the run ends when the time passes duration_s.
  bool monitor_only = false;
  control::ControllerConfig controller;
  control::PathConfig path;
  /// The setpoint path's clock starts at the first control cycle with a pose (not at the start
  /// of the run): for a rig whose pose sources come up some time after the runtime does.
  bool path_starts_at_first_pose = false;
  /// The currents the localizers subtract G times: the measured currents averaged over each
  /// frame's window (what the sensors saw), or, for comparison, the latest measured currents
  /// when the frame is solved.
  bool localizer_latest_currents = false;
  /// The lab's model of the eddy-current lag of the coil field at the sensors (s, first order;
  /// 0 = none): the localizers subtract G times the measured currents through this lag.
  double eddy_model_tau_s = 0.0;
  /// The estimator predicts with the current monitor's newest currents (true) or with the
  /// controller's own commands through its actuation-delay model (false). Over the bus the
  /// amplifier bridge's MAGLOC_CURRENTS_MEASURED arrive 1-2 ms after they flowed; during the
  /// start-up ramp such stale currents mislead the prediction of the unstable tilt (hardware
  /// loop on the virtual board: 1 of 3 runs held 5 s with them, 3 of 4 without).
  bool predict_with_measured_currents = true;
  /// MAGLOC_STATUS rate (real time).
  double status_rate_hz = 50.0;
  RealtimeOptions realtime;
  /// @return "" if valid, else "key: what is wrong".
  std::string Validate() const;
};

struct ErrorStats {
  double rms = 0.0, max = 0.0, mean = 0.0;
  /// Quantiles from a log-spaced histogram (kBinsPerDecade bins a decade from kLowest): within
  /// half a bin (about 2.3%) of the exact ones; errors below kLowest count in the first bin.
  double median = 0.0, p95 = 0.0;
  long count = 0;
  double sum = 0.0, sum_sq = 0.0;
  static constexpr int kBinsPerDecade = 50;
  static constexpr int kDecades = 12;
  static constexpr double kLowest = 1e-12;
  std::array<std::uint32_t, kBinsPerDecade * kDecades> bins{};
  void Add(double e);
  void Finish();
  double Quantile(double q) const;
};

struct LocalizerStats {
  ErrorStats position_m;
  ErrorStats direction_rad;
  long estimates = 0, good = 0;
  double solve_time_s = 0.0;  ///< Total time in Solve().
  std::map<std::string, long> rejected;  ///< Status/reason -> count, for estimates not good.
};

/// Deadline accounting of the control cycles (real time; zero in lockstep but the rate).
struct DeadlineStats {
  long cycles = 0;          ///< Control cycles run.
  long late_cycles = 0;     ///< Cycles that started more than late_threshold_s after deadline.
  long skipped_cycles = 0;  ///< Deadlines missed entirely (never run, never caught up).
  double worst_lateness_s = 0.0;
  double p99_lateness_s = 0.0;
  double late_threshold_s = 0.0;
  double measured_rate_hz = 0.0;  ///< Cycles per second of the clock.
};

/// The one result of a run, whichever scheduler.
struct RunResult {
  std::string scheduler;   ///< "lockstep" | "realtime".
  bool stable = true;
  std::string failure;     ///< Why not stable ("" when stable).
  double fell_at_s = -1.0;
  bool truth_scored = false;  ///< Tracking/envelope against the truth (else the estimate).
  long truth_cycles = 0;      ///< Control cycles that had the truth.
  ErrorStats tracking_m, orientation_rad;
  std::map<std::string, LocalizerStats> localizers;  ///< Includes "optotrak" with a tracker.
  double saturated_axis_fraction = 0.0;
  long frames = 0;
  double control_rate_hz = 0.0;
  double max_abs_current_A = 0.0;  ///< Measured (current monitor) at the control cycles.
  int watchdog_trips = 0;
  long infeasible_cycles = 0;
  long control_cycles = 0;
  long poses_to_controller = 0;
  double sim_time_s = 0.0;       ///< Run time reached (s).
  double wall_time_s = 0.0;      ///< Whole run.
  double realtime_factor = 0.0;  ///< Run seconds per wall second.
  control::DriverFaults driver_faults;
  std::string last_state;
  DeadlineStats deadlines;
  RealtimeReport realtime;
  /// Real time with a simulated environment: times its thread found itself more than
  /// realtime.environment_max_lag_s behind the clock and resynchronized, and the time skipped.
  long environment_slips = 0;
  double environment_slipped_s = 0.0;
  std::vector<double> cycle_compute_s;  ///< Localize + control, per cycle (if recorded).
  std::vector<double> control_compute_s;  ///< Control alone (estimator + LQR + allocation).
  /// The LQR in use at the end of the run (Kalman design; designed == false otherwise): the
  /// physics that decides a fall.
  struct LqrFigures {
    bool designed = false;
    bool hover_feasible = false;
    double hover_max_current_A = 0.0;       ///< Largest hover current (limit: the allocator's).
    double open_loop_max_real_per_s = 0.0;  ///< Fastest open-loop mode, currents frozen (1/s).
    double closed_loop_max_magnitude = 0.0; ///< Discrete, per period (< 1: stable).
    /// u . (B_coils + B_earth) at hover (T): what the 6th row got of its target.
    double hover_field_along_axis_T = 0.0;
  } lqr;
  /// Largest per-coil change of the commanded current between consecutive cycles (A).
  std::vector<double> current_step_A;
  /// Per frame solved (lockstep), the largest per-coil difference between the currents the
  /// first localizer subtracted (the window's) and the latest measured currents (A): what
  /// subtracting the latest current instead would get wrong.
  std::vector<double> window_vs_latest_A;
  /// Filled by a simulated environment (its sensor model), else 0: fractions of all axes
  /// masked beyond the rated range / at the ADC overflow code; chips driven past the range.
  double masked_axis_fraction = 0.0, overflow_axis_fraction = 0.0;
  long overload_events = 0;
  /// The estimator's normalized innovation squared of each pose it accepted (Kalman design;
  /// empty for alpha-beta), `nis_dof` degrees of freedom: mean nis_dof when the stated
  /// measurement noise is right, less when it is inflated.
  std::vector<double> nis;
  int nis_dof = 0;
};

/// What one control cycle looks like to a hook (status lines, pacing, recording).
struct CycleSnapshot {
  double t_s = 0.0;  ///< Run time.
  const control::Setpoint* setpoint = nullptr;
  const control::ControlOutput* control = nullptr;
  /// The truth now (null without a truth source).
  const MagnetPose* truth = nullptr;
  double tracking_error_m = 0.0;
  /// Latest estimate of each pose source; the latest calibrated frame (null before the first)
  /// and the currents the localizers got for it.
  const std::map<std::string, localize::PoseEstimate>* latest = nullptr;
  const sensors::SensorFrame* frame = nullptr;
  const Eigen::VectorXd* frame_currents_A = nullptr;
  /// The truth at that frame's sample time (null without a truth source).
  const MagnetPose* frame_truth = nullptr;
  /// A frame arrived since the previous snapshot (lockstep; only the latest is in `frame`).
  bool new_frame = false;
  const DeadlineStats* deadlines = nullptr;
};
/// Returns false to stop the run. Lockstep: every cycle. Real time: about 10 Hz, from the
/// controller thread (keep it short; `latest`, `frame` are null there). Monitor mode: after
/// every step that read a frame, with `setpoint` and `control` null.
using CycleHook = std::function<bool(const CycleSnapshot&)>;

/// Where the stages' products go besides the loop (the bus). Called from several threads:
/// implementations must be thread-safe and must not block.
class Outbox {
 public:
  virtual ~Outbox() = default;
  virtual void Frame(const sensors::SensorFrame& calibrated, const std::string& source) = 0;
  virtual void Pose(const std::string& source, const localize::PoseEstimate& e) = 0;
  virtual void Commanded(const control::CoilVector& currents_A, std::int64_t utime,
                         bool feasible) = 0;
  struct Status {
    std::int64_t utime = 0;
    std::string state, message, localizer;
    control::Setpoint setpoint;
    double tracking_error_m = 0.0, residual = 0.0, cycle_time_s = 0.0;
    int watchdog_trips = 0;
    DeadlineStats deadlines;
  };
  virtual void PublishStatus(const Status& s) = 0;
};

struct Devices {
  devices::Clock* clock = nullptr;               ///< Required (a SimClock for lockstep).
  control::CoilDriver* coils = nullptr;          ///< Required.
  sensors::SensorArray* sensors = nullptr;       ///< Required with magnetic localizers.
  devices::CurrentMonitor* currents = nullptr;   ///< Required by the maglev localizer.
  devices::DirectionSource* imu = nullptr;       ///< Optional (given-orientation).
  control::Tracker* tracker = nullptr;           ///< Optional (the Optotrak).
  devices::TruthSource* truth = nullptr;         ///< Optional (simulation: scores, envelope).
  Outbox* outbox = nullptr;                      ///< Optional.
  /// The lab's calibration of the frames (calib::FrameCalibration: the array calibration and
  /// per-axis offsets such as the amplifiers' zero-current field); the runtime adds the
  /// modelled background (RuntimeConfig::subtract_background) and reads every frame through
  /// one calib::CalibratedSensorArray. Default: none.
  calib::FrameCalibration calibration;
  /// Publish tracker poses to the outbox (false when the tracker itself is on the bus).
  bool publish_tracker = true;
  /// Publish commands to the outbox (false when the coil driver itself is on the bus).
  bool publish_commands = true;
  std::string frame_source = "sim";  ///< Source name carried by published frames.
};

struct NamedLocalizer {
  std::string name;  ///< "maglev", "dipole", "given-orientation".
  std::unique_ptr<localize::Localizer> localizer;
};

class Runtime {
 public:
  /// Validates everything once. `model_coils` is the coil model the controller allocates with.
  /// @throws std::invalid_argument "key: what is wrong" for a bad config or missing device.
  Runtime(const Rig& model_rig, std::shared_ptr<const physics::CoilArrayField> model_coils,
          const RuntimeConfig& config, Devices devices, std::vector<NamedLocalizer> localizers);
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  /// Lockstep on `clock` (which must be devices.clock) with `env` advanced step by step.
  RunResult RunLockstep(devices::Environment* env, devices::SimClock* clock,
                        const CycleHook& hook = nullptr, bool record_cycle_times = false);
  /// Real time on devices.clock; `env` (may be null) is paced in its own thread. Stops at the
  /// duration, on a failure, when the hook returns false or when `stop` becomes true.
  RunResult RunRealtime(devices::Environment* env, std::atomic<bool>* stop = nullptr,
                        const CycleHook& hook = nullptr);

  const RuntimeConfig& config() const { return config_; }
  /// Precondition: not monitor_only (no controller is built then).
  const control::LevitationController& controller() const { return *controller_; }

 private:
  struct LocalizerStage;
  struct Shared;
  localize::PoseEstimate Solve(LocalizerStage* stage, const sensors::SensorFrame& frame,
                               Eigen::VectorXd* currents);
  /// The currents the localizers subtract for `frame` (see stage 3) into `out`.
  void FrameCurrents(LocalizerStage* stage, const sensors::SensorFrame& frame,
                     Eigen::VectorXd* out);
  void Score(LocalizerStats* stats, const localize::PoseEstimate& e);
  localize::PoseEstimate Rebased(const localize::PoseEstimate& e) const;
  /// OnPose of the controller (the one place estimates enter it).
  /// False when the pose is dropped (sampled before the run started).
  bool Deliver(const localize::PoseEstimate& e);
  /// Control cycle at run time t_s (clock time `utime`): returns a failure ("" if none).
  std::string ControlCycle(double t_s, std::int64_t utime, RunResult* res,
                           control::Setpoint* sp, const control::ControlOutput** out,
                           MagnetPose* truth, bool* have_truth, double* err_m);
  void Finish(RunResult* res) const;

  Rig model_rig_;
  RuntimeConfig config_;
  Devices dev_;
  control::SetpointPath path_;
  std::unique_ptr<control::LevitationController> controller_;
  /// dev_.sensors through the calibration stage (null without a sensor array).
  std::unique_ptr<calib::CalibratedSensorArray> calibrated_sensors_;
  std::vector<std::unique_ptr<LocalizerStage>> stages_;
  std::int64_t epoch_us_ = 0;
  bool pose_delivered_ = false;
  double path_t0_s_ = -1.0;  ///< Run time of the first non-idle cycle (path_starts_at_first_pose).
  double floor_z_m_ = 0.0;
  bool control_is_tracker_ = true;
  Eigen::VectorXd measured_A_;        ///< Current monitor scratch (no allocation per cycle).
  control::CoilVector measured_cv_;
  control::CoilVector last_command_A_;
  bool have_last_command_ = false;
  long poses_before_start_ = 0;  ///< Poses sampled before the run's epoch (dropped).
  long nis_seen_ = 0;            ///< The estimator's NIS values already in the result.
};

}  // namespace magloc::runtime
