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
  double alt_period_ms = 20.0;
  double alt_window_ms = 6.0;
  double alt_settle_ms = 3.0;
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
  /// The coil model the magnetic localizers subtract: "physical" (the rig's nominal model),
  /// "calibrated[:FRAMES]" (run the coil test of section 4.2.2 on the simulated plant first and
  /// use the fitted empirical G, FRAMES frames per step), or a file from coil-test --save-model.
  std::string coil_model = "physical";
  /// Real-time runs: no SCHED_FIFO / mlockall attempt (plain threads).
  bool no_realtime = false;
};

/// The gain matrix the localizers get instead of the physical model's, or null for "physical".
/// "calibrated" prints one line about the in-place coil test unless `quiet`.
std::shared_ptr<const Eigen::MatrixXd> ResolveCoilModel(const Rig& rig, const LevitationOptions& o,
                                                        const LevitationSimConfig& cfg,
                                                        bool quiet);

void AddLevitationOptions(CLI::App* cmd, LevitationOptions* o);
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
};
/// Runs the plant, its bus bridge and the virtual board on `link` until `stop`: takes
/// MAGLOC_CURRENTS, integrates the magnet and the coils, feeds the 16 chips the field at their
/// positions, publishes MAGLOC_CURRENTS_MEASURED (1 kHz), MAGLOC_POSE_OPTOTRAK and MAGLOC_TRUTH
/// (800 Hz).
PlantBoardResult RunPlantBoard(const Rig& rig, const PlantBoardFlags& flags,
                               hw::VirtualBoardOptions board_options, std::uint64_t seed,
                               const std::string& link, const std::atomic<bool>& stop);

}  // namespace magloc::app
