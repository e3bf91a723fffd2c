// A simulated calibration session recorded as the lab would record it (`magloc record --source
// sim`, thesis section 4.2.1): the magnet moved along a session path (Optotrak, Velmex, maglev)
// over the array, the HMC5983 frames (with injected sensor errors, optionally calibrated), the
// tracker's poses, the coil currents when the coils are on, and optionally the live estimates of
// the runtime's localizer (its options for the HMC5983) on every frame.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include <Eigen/Core>

#include "magloc/bus/recording.h"
#include "magloc/calib/calibration.h"
#include "magloc/calib/sim_session.h"
#include "magloc/core/coil_model_error.h"
#include "magloc/core/rig.h"

namespace magloc::sim {

/// Smooth, seeded coil currents for a "maglev" session: each coil a sum of two slow sinusoids
/// (0.1-0.6 Hz, random phases) with peak `amplitude_A`. Deterministic in `seed`.
std::function<Eigen::VectorXd(double t_s)> WanderingCurrents(int num_coils, double amplitude_A,
                                                             std::uint64_t seed);

struct SessionRecordingConfig {
  calib::SessionOptions session;  ///< Path, duration, rate, seed, noise.
  /// Coils on: slowly wandering currents (WanderingCurrents) through the real coils, which
  /// differ from the rig's nominal ones by `coil_error` (seeded with session.seed).
  bool wander_currents = false;
  double current_amplitude_A = 0.2;
  CoilModelError coil_error = ParseCoilModelError("realistic");
  /// The sensors' true errors: drawn with this seed (calib::DrawSensorErrors); 0 = ideal.
  std::uint64_t sensor_errors_seed = 0;
  /// Live estimates by this localizer (localize::LocalizerKindByName); "" = none.
  std::string localizer;
  /// "" when usable, else "--flag: what is wrong".
  std::string Validate() const;
};

struct SessionRecording {
  long frames = 0;
  long events = 0;                   ///< Events written to the log.
  std::string tracker;               ///< "optotrak" or "velmex": the truth channel's name.
  calib::ArrayCalibration injected;  ///< The sensors' true errors (identity when seed 0).
  /// Live estimates (with a localizer): fits that converged, and of those the ones the
  /// runtime's gates accepted.
  long converged = 0, accepted = 0;
};

/// Simulates the session and writes it to `writer` (frames calibrated by `calibration` when
/// given, as the runtime would record them). @throws std::invalid_argument for a bad config
/// (or a calibration that is not the rig's size).
SessionRecording RecordSession(const Rig& rig, const SessionRecordingConfig& config,
                               const calib::ArrayCalibration* calibration, bus::LogWriter* writer);

}  // namespace magloc::sim
