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

#include "magloc/bus/recording.h"
#include "magloc/control/coil_model_error.h"
#include "magloc/control/levitation_controller.h"
#include "magloc/control/plant.h"
#include "magloc/control/setpoint_path.h"
#include "magloc/control/tracker.h"
#include "magloc/core/rig.h"
#include "magloc/localize/localizer.h"
#include "magloc/runtime/runtime.h"
#include "magloc/sensors/sensor_model.h"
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
  /// The lab's coil model (identified coils, calib::IdentifyCoils): the controller's A(pose)
  /// and the localizers' G come from it. Empty = the rig's nominal coils. The plant's coils
  /// are always the nominal ones perturbed by coil_error.
  std::vector<CoilSpec> model_coils;
  /// The coil model the lab uses, as the run's JSON names it ("nominal coils", "identified
  /// coils (in-place coil test)", ...).
  std::string coil_model_label = "nominal coils";
  /// The lab's stated relative error of that model, which the localizers' residual gate allows
  /// for: its expectation for the physical model (or a model file), the in-place coil test's own
  /// residual for an identified or empirical one. Never the world's coil_error (no lab knows it).
  double coil_model_uncertainty = 0.02;
  /// Sensor timing of the world's array (window: a reading averages its conversion window).
  sensors::SensorTiming sensor_timing = sensors::SensorTiming::kWindow;
  /// Eddy-current lag of the coil field at the sensors in the world (s), and the lab's model
  /// of it in the runtime (s); the app takes both from the rig unless told otherwise.
  double eddy_tau_s = 0.0;
  double eddy_model_tau_s = 0.0;
  /// Amplifier zero offset and PWM ripple the world's sensors see.
  sensors::AmplifierErrorModel amplifier_errors = world::WorldConfig::DefaultAmplifierErrors();
  /// The localizers subtract the latest measured currents instead of the window's.
  bool localizer_latest_currents = false;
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

/// A lockstep levitation run recorded as the lab would, into `writer`: for every new frame, at
/// its sample time, the currents the localizers got for it (MAGLOC_CURRENTS), the truth at it
/// (MAGLOC_TRUTH), each pose source's latest estimate (MAGLOC_POSE_<SOURCE>; the Optotrak's as
/// a tracker pose) and the raw frame (MAGLOC_FRAME_RAW, source "sim levitate") after
/// `frame_errors` (the injected sensor errors; may be null). `progress(t_s)` every cycle.
struct RecordedLevitation {
  runtime::RunResult run;
  std::int64_t frames = 0;
};
/// @throws std::invalid_argument for a bad config.
RecordedLevitation RecordLevitation(const Rig& rig, const LevitationSimConfig& cfg,
                                    const LocalizerFactory& factory,
                                    const std::function<void(sensors::SensorFrame*)>& frame_errors,
                                    bus::LogWriter* writer,
                                    const std::function<void(double t_s)>& progress = nullptr);

}  // namespace magloc::sim
