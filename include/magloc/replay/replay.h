// Replay of a recorded log (`magloc replay`): the runtime in monitor mode over the replay
// devices of runtime/replay_devices.h, with the scoring of the replayed estimates against the
// log's reference pose and their comparison with the estimates the log recorded live.
//
//   in:  a log read once (bus::Recording for the frames, runtime::ReplayStreams for the rest),
//        the rig, a ReplayConfig (validated), and ReplayIo: the array calibration, the coil
//        model (a gain matrix for the model rig), the localizer factory, where the replayed
//        messages go (an LCM instance, a log writer; both optional), progress and warnings
//   out: ReplayResult (the runtime's RunResult plus the figures `magloc replay` prints)
//
// The frames are the log's, or (simulated_sensors, Table 3-5 #16) regenerated from the
// recorded reference pose and currents at each frame's time. A paced replay (not `fast`)
// sleeps until each frame's time divided by `speed`; a fast one does not sleep.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "magloc/bus/recording.h"
#include "magloc/calib/array_fit.h"
#include "magloc/calib/calibration.h"
#include "magloc/core/rig.h"
#include "magloc/localize/localizer.h"
#include "magloc/runtime/replay_devices.h"
#include "magloc/runtime/runtime.h"
#include "magloc/sensors/sensor_spec.h"

namespace lcm {
class LCM;
}

namespace magloc::replay {

/// The settings of a replay; Validate() checks them before a log is read.
struct ReplayConfig {
  std::string log_name;            ///< The log's path, for messages and the frame source.
  std::string algo = "auto";       ///< auto (maglev when the log has currents, else dipole) |
                                   ///< dipole | maglev | given-orientation.
  std::string sensor = "auto";     ///< Noise model: auto (the log's simulated sensor, else
                                   ///< hmc5983) | hmc5983 | future | ideal.
  bool simulated_sensors = false;  ///< Regenerate the readings from the reference pose.
  double simulated_noise_T = 0.0;  ///< Noise of the regenerated readings, 1 sigma per axis.
  std::uint64_t seed = 1;          ///< Of that noise.
  /// Conversion window of the log's frames (ms); NaN = the simulated sensor's window for
  /// frames of the runtime's simulated world ("sim NAME"), else 0 (instant).
  double window_ms = std::numeric_limits<double>::quiet_NaN();
  /// The localizer's model of the eddy lag (ms); NaN = the rig's.
  double eddy_model_ms = std::numeric_limits<double>::quiet_NaN();
  bool fast = false;   ///< No pacing.
  double speed = 1.0;  ///< Paced: replay seconds per recorded second.
  /// Solve only the frames the live localizer solved (runtime::FramesSolvedLive over the log's
  /// estimates of `algo`): a busy real-time localizer skips frames, and a warm-started solve
  /// depends on the frame before it.
  bool as_live = false;
  /// "" when usable, else the first problem (named after the `magloc replay` flag).
  std::string Validate() const;
};

/// A localizer for `algo` on the model rig, with the sensor's noise model and the model's coil
/// gain matrix (empty when no coil model is needed); the signature of sim::LocalizerFactory.
using LocalizerFactory = std::function<std::unique_ptr<localize::Localizer>(
    const std::string& algo, const Rig& model_rig, const sensors::SensorSpec& sensor,
    const Eigen::MatrixXd& gain)>;

/// What the caller brings and where the replayed messages go.
struct ReplayIo {
  /// Applied to every frame and to the model rig (null: none; ignored with simulated sensors).
  const calib::ArrayCalibration* calibration = nullptr;
  /// The coil model: the gain matrix (3S x N) of `model_rig`. Called only when a localizer
  /// subtracts the coil field or simulated sensors add it.
  std::function<Eigen::MatrixXd(const Rig& model_rig)> gain;
  LocalizerFactory localizer;
  /// Frames, reference poses and estimates are published here / written here (both optional).
  lcm::LCM* lcm = nullptr;
  bus::LogWriter* out = nullptr;
  std::function<void(long frames_done, long frames_total)> progress;
  std::function<void(const std::string&)> warning;  ///< One line, no newline.
};

/// The replayed estimates against the ones the log recorded live on the same channel, matched
/// by sample time.
struct LiveComparison {
  std::string channel;
  long live_estimates = 0, replayed_estimates = 0, matched = 0, status_differs = 0;
  double max_position_difference_m = 0.0;
  double max_direction_difference_rad = 0.0;
};

struct ReplayResult {
  std::string algo;               ///< Resolved (never "auto").
  std::string sensor;             ///< The noise model's sensor (never "auto").
  std::int64_t window_us = 0;     ///< The frames' conversion window as replayed.
  std::string currents_channel;   ///< ReplaySession::currents_channel().
  std::string reference_channel;  ///< "" when the log has no reference pose.
  runtime::RunResult run;
  long frames = 0;        ///< Frames replayed.
  long live_skipped = 0;  ///< as_live: frames left out (the live localizer skipped them).
  long converged = 0;     ///< Good estimates of `algo`.
  long cold_starts = 0;   ///< Estimates of `algo` with status kColdStart.
  double wall_s = 0.0;
  double solve_rate_hz = 0.0;  ///< Frames per second of solve time.
  bool scored = false;         ///< Against the reference pose (`error` is set).
  calib::ErrorSummary error;
  std::optional<LiveComparison> live;  ///< When the log holds live estimates of `algo`.
};

/// Replays `recording` (its frames) and `streams` (the rest of the same log) on `rig`.
/// @throws std::invalid_argument for a log this configuration cannot replay (paced with a clock
/// that jumps, given-orientation without orientations, as_live without live estimates) or a bad
/// set-up; std::runtime_error when no frame has a reference pose to simulate readings from or
/// (as_live) the sample time of a live estimate.
ReplayResult RunReplay(const bus::Recording& recording, const runtime::ReplayStreams& streams,
                       const Rig& rig, const ReplayConfig& config, const ReplayIo& io);

/// The largest gap between frames a paced replay accepts (s); also the longest it sleeps.
inline constexpr double kMaxPacedFrameGap_s = 60.0;

}  // namespace magloc::replay
