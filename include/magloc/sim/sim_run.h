// A simulated levitation run: the world (world::World) behind the device interfaces, the
// magnetic localizers and the runtime wired together, from one config validated in one place.
// `magloc sim levitate`, `sim study`, `bench control`, `demo` and the closed-loop tests run
// through here.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "magloc/control/coil_model_error.h"
#include "magloc/control/levitation_controller.h"
#include "magloc/control/plant.h"
#include "magloc/control/setpoint_path.h"
#include "magloc/control/tracker.h"
#include "magloc/core/rig.h"
#include "magloc/localize/localizer.h"
#include "magloc/runtime/runtime.h"
#include "magloc/sensors/sensor_spec.h"
#include "magloc/world/world.h"

namespace magloc::sim {

/// Builds a magnetic localizer by name ("maglev", "dipole", "given-orientation") for the model
/// rig, the sensor spec it is told about, and the model gain matrix.
using LocalizerFactory = std::function<std::unique_ptr<localize::Localizer>(
    const std::string& name, const Rig& model_rig, const sensors::SensorSpec& sensor,
    const Eigen::MatrixXd& model_gain_matrix)>;

/// A simulated levitation run: what the runtime is told (ToRuntime) and how the world is built
/// (ToWorld), from one set of fields, validated in one place (Validate).
struct LevitationSimConfig {
  std::string control_source = "optotrak";   ///< Pose source the controller follows.
  std::vector<std::string> magnetic_localizers;  ///< Run alongside (and maybe followed).
  std::string sensor = "hmc5983";            ///< hmc5983 | future | ideal.
  control::CoilModelError coil_error = control::ParseCoilModelError("realistic");
  std::uint64_t seed = 1;
  double duration_s = 10.0;
  double plant_dt_s = 125e-6;
  double envelope_m = 0.010;
  double envelope_rad = 0.5;
  double score_after_s = 0.5;
  physics::CoilModelKind plant_field = physics::CoilModelKind::kTable;
  physics::CoilModelKind model_field = physics::CoilModelKind::kTable;
  control::ControllerConfig controller;
  control::AmplifierConfig amplifier;
  control::PlantConfig plant;
  control::OptotrakConfig optotrak;
  control::PathConfig path;
  double imu_noise_rad = 2e-3;
  bool tracker_enabled = true;  ///< False: no Optotrak in the world (`--tracker none`).
  runtime::RealtimeOptions realtime;

  /// The magnetic localizers to build: the followed one first (when it is magnetic).
  std::vector<std::string> LocalizerNames() const;
  runtime::RuntimeConfig ToRuntime() const;
  world::WorldConfig ToWorld() const;
  /// "" if valid, else "key: what is wrong".
  std::string Validate() const;
};

enum class Scheduler { kLockstep, kRealtime };

/// Builds the world, the localizers and the runtime over the world's devices, and runs it:
/// lockstep (hook per cycle; pacing is the hook's business) or real time (world paced in a
/// thread; `outbox` gets everything; `world_taps` may publish the world's truth and measured
/// currents, see world::World::Taps).
/// @throws std::invalid_argument for a bad config.
runtime::RunResult RunSimulated(const Rig& rig, const LevitationSimConfig& cfg,
                                const LocalizerFactory& factory, Scheduler scheduler,
                                const runtime::CycleHook& hook = nullptr,
                                runtime::Outbox* outbox = nullptr,
                                bool record_cycle_times = false,
                                std::atomic<bool>* stop = nullptr,
                                world::World::Taps world_taps = {});

}  // namespace magloc::sim
