// Lockstep levitation simulation: plant, amplifiers, simulated Optotrak, simulated sensor
// array and localizers, and the controller, advanced together on one fixed clock.
// Deterministic for a given config and seed, as fast as the CPU allows (or paced to the wall
// clock by the per-cycle callback, see Observer).
//
// Time line (integer microseconds, plant step dt, 125 us by default so that 800 Hz and 160 Hz
// fall on steps):
//   - every plant step: the amplifiers advance the coil currents, the plant integrates;
//   - at each Optotrak sample (800 Hz): truth + noise -> estimate "optotrak";
//   - at each sensor frame (the sensor's rate, or once per alternation window at window start
//     + settle): SimulatedSensorArray with the PLANT's coils and actual currents + Earth's
//     field -> each magnetic localizer (which gets the amplifiers' measured currents and the
//     MODEL's gain matrix) -> estimates;
//   - the controller follows ONE pose source (OnPose); it runs a cycle at its rate, and its
//     command reaches the amplifiers `latency_s` later.
// The controller and the localizers never see the plant's coils or truth.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "magloc/control/coil_driver.h"
#include "magloc/control/coil_model_error.h"
#include "magloc/control/levitation_controller.h"
#include "magloc/control/plant.h"
#include "magloc/control/setpoint_path.h"
#include "magloc/control/tracker.h"
#include "magloc/core/rig.h"
#include "magloc/localize/localizer.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::control {

/// Builds a magnetic localizer by name ("maglev", "dipole", "given-orientation") for the model
/// rig, the sensor spec it is told about, and the model gain matrix. Supplied by the app layer.
using LocalizerFactory = std::function<std::unique_ptr<localize::Localizer>(
    const std::string& name, const Rig& model_rig, const sensors::SensorSpec& sensor,
    const Eigen::MatrixXd& model_gain_matrix)>;

struct LevitationSimConfig {
  std::string control_source = "optotrak";   ///< Pose source the controller follows.
  std::vector<std::string> magnetic_localizers;  ///< Run alongside (and maybe followed).
  std::string sensor = "hmc5983";            ///< hmc5983 | future | ideal.
  CoilModelError coil_error = ParseCoilModelError("realistic");
  std::uint64_t seed = 1;
  double duration_s = 10.0;
  double plant_dt_s = 125e-6;
  /// Stability envelope: never farther than this from the setpoint, never tilted more.
  double envelope_m = 0.010;
  double envelope_rad = 0.5;
  /// Time (s) from the start that the scores skip (the pick-up transient).
  double score_after_s = 0.5;
  /// Coil-field model kind for the plant and the model (table is fast, exact is the reference).
  physics::CoilModelKind plant_field = physics::CoilModelKind::kTable;
  physics::CoilModelKind model_field = physics::CoilModelKind::kTable;
  ControllerConfig controller;
  AmplifierConfig amplifier;
  PlantConfig plant;
  OptotrakConfig optotrak;
  PathConfig path;
  /// 1-sigma noise of the IMU direction given to the given-orientation localizer (rad).
  double imu_noise_rad = 2e-3;
};

struct ErrorStats {
  double rms = 0.0, max = 0.0;
  long count = 0;
  double sum_sq = 0.0;
  void Add(double e);
  void Finish();
};

struct LocalizerStats {
  ErrorStats position_m;
  ErrorStats direction_rad;
  long estimates = 0, good = 0;
  double solve_time_s = 0.0;  ///< Total wall time in Solve().
  std::map<std::string, long> rejected;  ///< Status/reason -> count, for estimates not good.
};

/// What one cycle looks like to an observer (for live status lines, LCM publishing, pacing).
struct CycleSnapshot {
  double t_s = 0.0;
  const PlantState* truth = nullptr;
  const Setpoint* setpoint = nullptr;
  const ControlOutput* control = nullptr;
  const CoilVector* actual_currents_A = nullptr;
  /// Latest estimate of each pose source (name -> estimate), updated as they arrive.
  const std::map<std::string, localize::PoseEstimate>* latest = nullptr;
  /// Latest sensor frame (null before the first).
  const sensors::SensorFrame* frame = nullptr;
  bool new_frame = false;
};

struct LevitationResult {
  bool stable = true;
  std::string failure;  ///< Why not stable ("" when stable).
  double fell_at_s = -1.0;
  ErrorStats tracking_m, orientation_rad;
  std::map<std::string, LocalizerStats> localizers;  ///< Includes "optotrak".
  double saturated_axis_fraction = 0.0;
  long frames = 0;
  double control_rate_hz = 0.0;
  double max_abs_current_A = 0.0;
  int watchdog_trips = 0;
  long infeasible_cycles = 0;
  long control_cycles = 0;
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;   ///< Whole run, setup included.
  double setup_time_s = 0.0;  ///< Loading tables, building G and the localizers.
  double realtime_factor = 0.0;  ///< Simulated seconds per wall second of the loop.
  DriverFaults driver_faults;
  std::vector<double> cycle_compute_s;  ///< Localize + PD + allocate, per control cycle.
  /// Largest per-coil change of the commanded current between consecutive cycles (A).
  std::vector<double> current_step_A;
};

/// Returns false from the callback to stop the run early.
using CycleObserver = std::function<bool(const CycleSnapshot&)>;

/// Runs one lockstep simulation. `model_rig` is the lab's model (nominal coils); the plant's
/// coils are derived from it with config.coil_error and config.seed.
/// @throws std::invalid_argument for a bad config (unknown sensor/localizer, ...).
LevitationResult RunLevitation(const Rig& model_rig, const LevitationSimConfig& config,
                               const LocalizerFactory& factory,
                               const CycleObserver& observer = nullptr,
                               bool record_cycle_times = false);

}  // namespace magloc::control
