// The amplifier bridge's contract (README, "The amplifier bridge"), as a pure class driven by
// the caller's clock: what the process between MAGLOC_CURRENTS and the amplifiers does with a
// command, whoever sent it.
//
//   * A command is applied when it arrives, never queued by the sender's clock; its utime only
//     decides whether it is taken: older than max_age_s, stamped more than max_future_s ahead
//     of the bridge's clock, or older than the last one taken -> rejected.
//   * Rejected too: the wrong number of coils, a non-finite value, a coil beyond its limit
//     (never clamped: a command out of range is not the controller's).
//   * Armed by a command of all zeros (|I| <= arm_tolerance_A); until then, and after a trip,
//     every other command is rejected ("disarmed"). A trip is latched until re-armed.
//   * Watchdog: armed, not at zero, and no valid command for watchdog_s -> trip, ramp to zero
//     over ramp_s (an armed bridge at zero stays armed through silence: a controller arms it,
//     then may be idle until its first pose).
//   * Slew: the output moves toward the command at most slew_A_per_s.
//   * Thermal (I^2 t): each coil's I^2 through a first-order filter (thermal_tau_s) beyond
//     thermal_rms_A^2, or their sum beyond total_rms_A2 -> trip.
// The unsafe_* switches exist for bridge-check's negative tests only.
#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "magloc/control/coil_driver.h"

namespace magloc::runtime {

/// The bridge's own status channel (type lcmt_bridge_status).
inline constexpr const char* kBridgeStatusChannel = "MAGLOC_BRIDGE_STATUS";

struct AmplifierBridgeConfig {
  control::CoilVector limits_A;  ///< Per coil |I| limit; required.
  double watchdog_s = 0.05;
  double ramp_s = 0.05;          ///< A trip's ramp from the output to zero.
  double slew_A_per_s = 2000.0;  ///< 0: none.
  double max_age_s = 0.05;       ///< A command older than this on arrival is stale.
  double max_future_s = 0.01;    ///< Stamped further ahead of the bridge's clock: rejected.
  double arm_tolerance_A = 0.01;
  double thermal_rms_A = 4.0;   ///< Per coil, continuous (the rig's coils: their limit).
  double total_rms_A2 = 150.0;  ///< Sum over the coils of the filtered I^2 (A^2).
  double thermal_tau_s = 5.0;
  bool unsafe_no_watchdog = false;
  bool unsafe_no_clamp = false;  ///< Beyond-limit commands applied as given.
  std::string Validate() const;
};

struct AmplifierBridgeCounters {
  long accepted = 0, arms = 0;
  long rejected_size = 0, rejected_non_finite = 0, rejected_limit = 0;
  long rejected_stale = 0, rejected_future = 0, rejected_disarmed = 0;
  long watchdog_trips = 0, thermal_trips = 0;
  long rejected() const {
    return rejected_size + rejected_non_finite + rejected_limit + rejected_stale + rejected_future +
           rejected_disarmed;
  }
};

class AmplifierBridge {
 public:
  enum class Verdict { kAccepted, kArmed, kSize, kNonFinite, kLimit, kStale, kFuture, kDisarmed };
  /// @throws std::invalid_argument for a bad config.
  explicit AmplifierBridge(AmplifierBridgeConfig config);

  /// A command that arrived at `now_us` (bridge clock), stamped `sender_utime`.
  Verdict OnCommand(const Eigen::VectorXd& currents_A, std::int64_t sender_utime,
                    std::int64_t now_us);
  /// Advances to `now_us` (watchdog, slew, ramp, thermal); the currents to apply now.
  const control::CoilVector& Tick(std::int64_t now_us);

  /// The bridge is going away: ramp to zero (as a trip, not counted) and stay disarmed; the
  /// caller ticks until output_A() is zero and the coils read zero.
  void Shutdown(std::string reason);
  bool armed() const { return armed_; }
  /// "disarmed" (never armed), "armed", "tripped", "stopped" (Shutdown).
  const char* state() const;
  /// Why not armed ("" when armed).
  const std::string& reason() const { return reason_; }
  const control::CoilVector& output_A() const { return out_; }
  const AmplifierBridgeCounters& counters() const { return counters_; }
  /// Largest filtered I^2 over its limit (per coil or total), 0..: 1 trips.
  double thermal_fraction() const;
  /// The largest filtered I^2 of one coil and of the sum seen so far (A^2).
  double peak_coil_A2() const { return peak_coil_A2_; }
  double peak_total_A2() const { return peak_total_A2_; }
  const AmplifierBridgeConfig& config() const { return config_; }
  static const char* ToString(Verdict v);

 private:
  void Trip(std::string reason, std::int64_t now_us);
  AmplifierBridgeConfig config_;
  control::CoilVector target_, out_, heat_A2_, ramp_rate_;
  bool armed_ = false, ever_armed_ = false, ramping_ = false, shut_down_ = false;
  std::string reason_ = "not armed yet (a command of all zeros arms it)";
  std::int64_t last_valid_us_ = 0, last_sender_utime_ = INT64_MIN, last_tick_us_ = INT64_MIN;
  AmplifierBridgeCounters counters_;
  double peak_coil_A2_ = 0.0, peak_total_A2_ = 0.0;
};

}  // namespace magloc::runtime
