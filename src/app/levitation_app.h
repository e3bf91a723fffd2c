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
#include "magloc/sim/levitation_setup.h"
#include "magloc/sim/sim_run.h"

namespace magloc::app {

using sim::LevitationSimConfig;
using sim::LocalizerFactory;
using sim::RunSimulated;
using sim::Scheduler;
using LevitationResult = runtime::RunResult;

using sim::LevitationOptions;
using sim::MakeLocalizerFactory;

/// sim::ResolveCoilModel for the CLI: its SetupError as a UsageError (exit 2), the in-place coil
/// test's line on stderr unless `quiet`; returns the localizers' gain override (or null).
std::shared_ptr<const Eigen::MatrixXd> CoilModelFromOptions(const Rig& rig,
                                                            const LevitationOptions& o,
                                                            LevitationSimConfig* cfg, bool quiet);

void AddLevitationOptions(CLI::App* cmd, LevitationOptions* o);
/// --alt-period-ms, --alt-window-ms, --alt-settle-ms (NaN defaults: derived).
void AddAlternationTimingOptions(CLI::App* cmd, LevitationOptions* o);
/// sim::BuildSimConfig for the CLI: its SetupError as a UsageError (exit 2), its warning on
/// stderr.
LevitationSimConfig ConfigFromOptions(const Rig& rig, const LevitationOptions& o,
                                      std::uint64_t seed);
/// The one JSON layout of a run (sim levitate, demo, levitate): the historical keys of
/// `sim levitate --json` plus "scheduler", "deadlines" and "realtime".
nlohmann::json ResultJson(const LevitationSimConfig& c, const LevitationResult& r);
void PrintSummary(const LevitationSimConfig& c, const LevitationResult& r);
/// One line of deadline figures ("deadlines: 8000 cycles, 3 late (> 0.62 ms), ...").
std::string DeadlineLine(const LevitationResult& r);
/// Runs the lockstep sim, paced to the wall clock unless o.lockstep; optional status line.
/// `outbox`/`taps` (optional): publish the run on the bus (frames, poses, commands, truth and
/// measured currents), e.g. for a recorder.
/// `resolved` (optional): the config the run used (the lab's coil model resolved).
LevitationResult RunWithPacing(const Rig& rig, const LevitationSimConfig& cfg,
                               const LevitationOptions& o, bool status_line,
                               runtime::Outbox* outbox = nullptr, world::World::Taps taps = {},
                               LevitationSimConfig* resolved = nullptr);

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
