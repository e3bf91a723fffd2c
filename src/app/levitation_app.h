// Shared pieces of the levitation subcommands (sim levitate, sim study, bench control, demo).
#pragma once

#include <atomic>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "magloc/app/cli.h"
#include "magloc/hw/virtual_board.h"
#include "magloc/runtime/lcm_devices.h"
#include "magloc/runtime/runtime.h"
#include "magloc/sim/sim_run.h"

namespace magloc::app {

using sim::LevitationSimConfig;
using sim::LocalizerFactory;
using sim::RunSimulated;
using sim::Scheduler;
using LevitationResult = runtime::RunResult;

/// Flags shared by the levitation subcommands (defaults are `magloc sim levitate`'s).
struct LevitationOptions {
  std::string localizer = "optotrak";
  std::string alongside = "maglev";
  std::string sensor = "hmc5983";
  std::string coil_model_error = "realistic";
  bool alternation = false;
  /// Alternation timing (ms); NaN = derived from the sensor's conversion window and the
  /// amplifier (sim/alternation_timing.h).
  double alt_period_ms = std::numeric_limits<double>::quiet_NaN();
  double alt_window_ms = std::numeric_limits<double>::quiet_NaN();
  double alt_settle_ms = std::numeric_limits<double>::quiet_NaN();
  std::string path = "circle";
  double duration_s = 10.0;
  bool lockstep = false;
  double rate_hz = 800.0;
  double latency_ms = 0.5;
  double position_hz = 12.0;
  double direction_hz = 40.0;
  double integral_hz = 0.0;
  double field_along_axis_mT = std::numeric_limits<double>::quiet_NaN();
  std::string estimator = "kalman";  ///< kalman | alpha-beta.
  /// Kalman: localizer sigmas times this. A localizer's covariance knows nothing of the coil-
  /// model error, nor a real-time loop's timing jitter; at 1 the filter passes the pose noise
  /// into the currents (Optotrak circle: current step p95 0.99 A; at 4 about 0.3-0.45 A for
  /// the same tracking within a few um) and loses the magnet in real time on a shared machine.
  double measurement_inflation = 4.0;
  double current_change_weight = 4.0;  ///< Kalman: allocation change penalty rho.
  int allocation_rows = 0;           ///< 5 | 6; 0 = 6 if a field along the axis is given, else 5.
  double supply_V = 48.0;
  double height_mm = 40.0;  ///< Path centre height above the coil tops.
  bool exact_field = false;
  /// The lab's coil model: "physical" (the rig's nominal coils), "calibrated[:FRAMES]" (run the
  /// coil test of section 4.2.2 on the simulated plant first, FRAMES frames per step, and
  /// identify the coils: localizers and controller use them), "empirical[:FRAMES]" (the same
  /// test's empirical G, localizers only), or a file (coil-test --save-model / --save-coils).
  std::string coil_model = "physical";
  /// "window" (a reading averages its conversion window) | "instant".
  std::string sensor_timing = "window";
  /// Eddy-current lag of the coil field at the sensors (ms); NaN = the rig's sensor_board value.
  double eddy_ms = std::numeric_limits<double>::quiet_NaN();
  /// The localizers' model of that lag (ms); NaN = the rig's value.
  double eddy_model_ms = std::numeric_limits<double>::quiet_NaN();
  /// Amplifier PWM ripple amplitude (mA, per coil x U(0.5, 1.5), 20 kHz) and zero offset (mA,
  /// 1 sigma per coil), as the sensors see them.
  double amp_ripple_mA = 10.0;
  double amp_offset_mA = 2.0;
  /// "window" (G x the measured currents averaged over the frame's window) | "latest".
  std::string localizer_currents = "window";
  /// Real-time runs: no SCHED_FIFO / mlockall attempt (plain threads).
  bool no_realtime = false;
};

/// Resolves o.coil_model: sets cfg->model_coils (identified coils: "calibrated", or a coils
/// file) and returns the gain matrix the localizers get instead of the model coils' (an
/// empirical G: "empirical" or a G file), or null. The in-place coil test prints one line
/// unless `quiet`.
std::shared_ptr<const Eigen::MatrixXd> ResolveCoilModel(const Rig& rig, const LevitationOptions& o,
                                                        LevitationSimConfig* cfg, bool quiet);

void AddLevitationOptions(CLI::App* cmd, LevitationOptions* o);
/// --alt-period-ms, --alt-window-ms, --alt-settle-ms (NaN defaults: derived).
void AddAlternationTimingOptions(CLI::App* cmd, LevitationOptions* o);
LevitationSimConfig BuildSimConfig(const Rig& rig, const LevitationOptions& o,
                                            std::uint64_t seed);
/// `gain_override`: the localizers subtract this G instead of the model rig's (null: model).
LocalizerFactory MakeLocalizerFactory(
    double coil_model_error_fraction,
    std::shared_ptr<const Eigen::MatrixXd> gain_override = nullptr);
/// The one JSON layout of a run (sim levitate, demo, levitate): the historical keys of
/// `sim levitate --json` plus "scheduler", "deadlines" and "realtime".
nlohmann::json ResultJson(const LevitationSimConfig& c, const LevitationResult& r);
void PrintSummary(const LevitationSimConfig& c, const LevitationResult& r);
/// One line of deadline figures ("deadlines: 8000 cycles, 3 late (> 0.62 ms), ...").
std::string DeadlineLine(const LevitationResult& r);
/// Runs the lockstep sim, paced to the wall clock unless o.lockstep; optional status line.
/// `outbox`/`taps` (optional): publish the run on the bus (frames, poses, commands, truth and
/// measured currents), e.g. for a recorder.
LevitationResult RunWithPacing(const Rig& rig, const LevitationSimConfig& cfg,
                               const LevitationOptions& o, bool status_line,
                               runtime::Outbox* outbox = nullptr,
                               world::World::Taps taps = {});

/// `magloc virtual-board --plant`: the simulated rig behind the virtual board (both bridges of
/// the bus contract for the simulated world).
struct PlantBoardFlags {
  bool enabled = false;
  std::string lcm_url = kDefaultLcmUrl;
  std::string path = "circle";   ///< Where the magnet starts: the start of this path...
  double height_mm = 40.0;       ///< ...at this height above the coil tops (as `levitate`).
  std::string coil_model_error = "realistic";
  double latency_ms = 0.5;
  double supply_V = 48.0;
  double measured_rate_hz = 1000.0;  ///< MAGLOC_CURRENTS_MEASURED rate (at most the plant's).
  std::string magnet = "free";       ///< free | held | absent (world::WorldConfig::magnet).
  /// The amplifier bridge's contract (runtime::AmplifierBridge): watchdog, trip ramp, slew,
  /// command age limits, I^2 t limits; the unsafe switches are bridge-check's negative tests.
  double watchdog_ms = 50.0, ramp_ms = 50.0, slew_A_per_s = 2000.0;
  double max_age_ms = 50.0, max_future_ms = 10.0;
  double thermal_rms_A = 4.0, total_rms_A2 = 150.0, thermal_tau_s = 5.0;
  bool unsafe_no_watchdog = false, unsafe_no_clamp = false;
};
struct PlantBoardResult {
  long commands = 0, bad_commands = 0, steps = 0;
  std::uint32_t frames = 0;
  bool realtime = false;
  std::string warning;
  /// Times the plant loop found itself more than 5 ms behind the clock and resynchronized
  /// (the magnet's time line jumps; nothing is integrated twice), the time skipped, and the
  /// worst lag seen before catching up.
  long slips = 0;
  double slipped_s = 0.0;
  double worst_lag_s = 0.0;
  /// The bridge: rejected commands, trips; on the way out, the coils' ramp to zero.
  long rejected = 0, watchdog_trips = 0, thermal_trips = 0;
  bool zero_confirmed = false;
  double zero_took_s = 0.0, zero_max_A = 0.0;
  double peak_coil_rms_A = 0.0, peak_total_A2 = 0.0;  ///< The I^2 t filters' peaks.
};
/// Runs the plant, its bus bridge and the virtual board on `link` until `stop`: takes
/// MAGLOC_CURRENTS, integrates the magnet and the coils, feeds the 16 chips the field at their
/// positions, publishes MAGLOC_CURRENTS_MEASURED (flags.measured_rate_hz), MAGLOC_POSE_OPTOTRAK and
/// MAGLOC_TRUTH (800 Hz).
PlantBoardResult RunPlantBoard(const Rig& rig, const PlantBoardFlags& flags,
                               hw::VirtualBoardOptions board_options, std::uint64_t seed,
                               const std::string& link, const std::atomic<bool>& stop);

}  // namespace magloc::app
