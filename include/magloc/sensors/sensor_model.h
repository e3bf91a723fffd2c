// SensorModel: the simulated sensor array with honest timing — a pure device model.
//
// In:  the coil currents as they actually flow (PushCurrents, every plant step: the plant's
//      currents, not the commands), and, when a frame is read, the magnet's trajectory as a
//      callback pose_at(utime).
// Out: Read(t_start) writes the frame whose conversion began at t_start:
//
//   b = A_s (1/w) int_{t0}^{t0+w} [B_magnet(pose(t)) + B_bg] dt          magnet + background
//     + G_plant (1/w) int_{t0}^{t0+w} I_eddy(t) dt                        coils, lagged
//     + G_plant (1/w) int_{t0}^{t0+w} (I0 + r(t)) dt                      amplifier errors
//     + c_chip                                                            overload offsets
//
// then the SensorSpec/NoiseModel errors (noise floor, quantization, ADC overflow, rated-range
// masking; ApplyReadingErrors). w = spec.conversion_window_s. Pieces:
//   - I_eddy: the currents through a first-order lag, tau = eddy_tau_s (eddy currents in the
//     copper spools and the plate under the sensors delay the coil field there); 0 = none.
//     The coil integral is exact for currents linear between pushes: integrating
//     tau dI_eddy/dt = I - I_eddy over the window, (1/w) int I_eddy = (1/w) int I
//     - tau (I_eddy(t0 + w) - I_eddy(t0)) / w, with int I from the pushed currents and I_eddy
//     at the window's ends from the lag (exact at the pushes; the window's ends are on them
//     in the world, which pushes every plant step). (Averaging I_eddy linearly between
//     pushes, as before, is off by up to ~1e-2 A when the currents swing amps per cycle: the
//     lag's curvature over a 125 us step.)
//   - the magnet term by Simpson's rule on the window (3 poses: start, middle, end);
//   - amplifier errors per coil (seeded): a zero offset I0 ~ N(0, zero_offset_sigma_A) (current
//     that flows at a 0 A command and that the amplifier's current feedback does not report),
//     and PWM ripple r(t) = a_i sin(2 pi f t + phi_i), a_i ~ ripple_A U(0.5, 1.5), phi_i ~
//     U(0, 2 pi), averaged over the window in closed form (and attenuated by the eddy lag);
//   - c_chip: spec.overload_offset_sigma_T (sensor_spec.h): a chip whose true field exceeded the
//     rated range on any axis during a frame gets a fresh offset N(0, sigma) per axis from its
//     next frame on, until its next set/reset (every spec.set_reset_period_s; 0 = never).
// Timing: kWindow -> frame.utime_sample = t_start + w/2 (the centroid of the average) and
// frame.window_us = w; the frame is ready at t_start + w (ReadyAt). kInstant -> the old model:
// everything sampled at t_start, window 0, ready at once.
//
// Deterministic for a seed; no clock. Read allocates nothing after the first call.
#pragma once

#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/sensors/current_history.h"
#include "magloc/sensors/sensor_array.h"
#include "magloc/sensors/sensor_spec.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::sensors {

enum class SensorTiming { kWindow, kInstant };
/// "window" | "instant". @throws std::invalid_argument naming both.
SensorTiming SensorTimingByName(const std::string& name);
const char* ToString(SensorTiming t);

/// How the amplifiers' currents differ from what they report (defaults: none).
struct AmplifierErrorModel {
  double zero_offset_sigma_A = 0.0;  ///< 1 sigma of the per-coil zero offset (A).
  double ripple_A = 0.0;             ///< Nominal PWM ripple amplitude (A); 0 = none.
  double ripple_hz = 20e3;           ///< PWM frequency (Hz).
  /// "" or "field: what is wrong".
  std::string Validate() const;
};

/// One seeded draw of AmplifierErrorModel for N coils.
struct AmplifierErrors {
  Eigen::VectorXd offset_A, ripple_A, phase_rad;
  double ripple_hz = 20e3;
  static AmplifierErrors Draw(const AmplifierErrorModel& model, int num_coils,
                              std::uint64_t seed);
  /// Mean error current over [t0, t1] (s) per coil, ripple through a first-order lag of tau_s
  /// (steady-state gain and phase). t1 == t0 gives the instantaneous value.
  void Mean(double t0_s, double t1_s, double tau_s, Eigen::VectorXd* out) const;
};

struct SensorModelOptions {
  SensorSpec spec = IdealSensor();
  NoiseModel noise;
  TruthModel truth = TruthModel::kCylinder;
  SensorTiming timing = SensorTiming::kWindow;
  double eddy_tau_s = 0.0;
  AmplifierErrorModel amplifier;
  std::uint64_t seed = 1;
  /// Samples kept in the current history (at one per 125 us plant step, 512 = 64 ms).
  int history_capacity = 512;
  /// "" or "field: what is wrong" (spec.Validate, eddy tau >= 0, amplifier, capacity).
  std::string Validate() const;
};

/// The magnet's pose at a time (microseconds).
using PoseAt = std::function<MagnetPose(std::int64_t utime)>;

class SensorModel {
 public:
  /// `plant_rig`: the real sensors, coils and magnet; `plant_G` the real coils' gain matrix
  /// (3S x N, T/A; empty for no coils). @throws std::invalid_argument for a bad option (the
  /// message of Validate) or sizes that do not match.
  SensorModel(const Rig& plant_rig, const Eigen::MatrixXd& plant_G, SensorModelOptions options);

  /// The actual currents at `utime` (A), in time order. Ignored when there are no coils.
  void PushCurrents(std::int64_t utime, const Eigen::Ref<const Eigen::VectorXd>& currents_A);
  /// Utime at which the frame triggered at `t_start_us` is complete.
  std::int64_t ReadyAt(std::int64_t t_start_us) const;
  /// Writes the frame triggered at `t_start_us`. Precondition: currents pushed up to
  /// ReadyAt(t_start_us) (else the last ones are held) and pose_at valid over the window; an
  /// empty pose_at means no magnet.
  void Read(std::int64_t t_start_us, const PoseAt& pose_at, SensorFrame* frame);

  int num_sensors() const { return static_cast<int>(sites_.size()); }
  const SensorModelOptions& options() const { return options_; }
  const AmplifierErrors& amplifier_errors() const { return amp_; }
  /// Noise-free readings of the last Read (T, 3S), and its coil part.
  const Eigen::VectorXd& true_readings() const { return truth_; }
  const Eigen::VectorXd& coil_readings() const { return coil_; }
  const ReadingCounts& counts() const { return counts_; }
  long overload_events() const { return overload_events_; }
  long frames() const { return sequence_; }

 private:
  /// A_s (B_magnet(pose) at each sensor) into out (3S).
  void MagnetReadings(const MagnetPose& pose, Eigen::VectorXd* out) const;

  std::vector<SensorSite> sites_;
  MagnetSpec magnet_;
  Eigen::MatrixXd G_;
  SensorModelOptions options_;
  AmplifierErrors amp_;
  CurrentHistory raw_;     // the currents as pushed
  CurrentHistory lagged_;  // currents after the eddy lag (exact at the pushes)
  FirstOrderLag lag_;
  std::mt19937_64 rng_;
  Eigen::VectorXd truth_, coil_, magnet_part_, background_, mean_I_, err_I_, scratch_;
  std::vector<Eigen::Vector3d> chip_offset_T_;
  std::vector<std::int64_t> last_set_reset_us_;
  // Overload: the peak |B| per axis since the last frame's end (exposed_to_us_).
  Eigen::VectorXd peak_, instant_;
  std::int64_t exposed_to_us_ = INT64_MIN;
  ReadingCounts counts_;
  long overload_events_ = 0;
  std::uint32_t sequence_ = 0;
};

/// The currents a localizer should subtract for `frame`: the mean of `history` over the frame's
/// window [utime_sample - window_us/2, utime_sample + window_us/2] (the sample itself when the
/// window is 0). False when the history is empty. out->size() must be history.num_coils().
bool FrameWindowCurrents(const CurrentHistory& history, const SensorFrame& frame,
                         Eigen::VectorXd* out);

}  // namespace magloc::sensors
