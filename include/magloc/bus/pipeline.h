// The threaded levitation pipeline (thesis 3.8.2, "Summary: threads of operation"), real time,
// every stream over LCM:
//
//   sim thread         plant + amplifiers + simulated Optotrak + simulated sensor array, paced
//                      by the wall clock. Subscribes MAGLOC_CURRENTS (commands -> amplifiers
//                      after the latency); publishes MAGLOC_POSE_OPTOTRAK and MAGLOC_TRUTH at
//                      the Optotrak rate, MAGLOC_CURRENTS_MEASURED then MAGLOC_FRAME at the
//                      sensor rate.
//   localizer threads  one per magnetic localizer: subscribe MAGLOC_FRAME (+ the measured
//                      currents), solve the latest frame, publish MAGLOC_POSE_<NAME>.
//   controller thread  subscribes MAGLOC_POSE_<source> (publisher-subscriber), runs the
//                      LevitationController at its rate on the wall clock, publishes
//                      MAGLOC_CURRENTS through LcmCoilDriver and MAGLOC_STATUS (50 Hz and on
//                      every state change). The watchdog lives here.
// Each thread opens its own lcm::LCM on the URL (see channels.h). The controller and the
// localizers use the model rig only; the sim thread alone holds the plant's (perturbed) coils.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <string>

#include "magloc/control/levitation_sim.h"
#include "magloc/core/rig.h"

namespace magloc::bus {

struct PipelineConfig {
  std::string lcm_url = "udpm://239.255.76.67:7667?ttl=0";
  /// What to simulate; the same fields as the lockstep simulation.
  control::LevitationSimConfig sim;
  double status_rate_hz = 50.0;
};

struct PipelineResult {
  bool stable = true;
  std::string failure;
  control::ErrorStats tracking_m;
  double sim_time_s = 0.0;
  int watchdog_trips = 0;
  long control_cycles = 0;
  long poses_to_controller = 0;   ///< Pose messages the controller received.
  long currents_to_plant = 0;     ///< Current messages the sim thread received.
  long frames_published = 0;
  std::map<std::string, long> estimates_published;  ///< Per magnetic localizer.
  std::map<std::string, long> good_estimates;
  /// Localization error of the good estimates of each pose source against the truth at their
  /// sample time (scored in the sim thread).
  std::map<std::string, control::ErrorStats> localization_m;
  double max_abs_current_A = 0.0;
  std::string last_state;
};

/// Live status for a terminal line (called from the sim thread at ~10 Hz).
using PipelineStatus = std::function<void(double t_s, double error_m, const std::string& state)>;

/// Runs the pipeline for config.sim.duration_s of wall-clock time (or until `stop` is set, or
/// the magnet leaves the envelope). @throws BusError if the LCM provider cannot be opened.
PipelineResult RunPipeline(const Rig& model_rig, const PipelineConfig& config,
                           const control::LocalizerFactory& factory,
                           std::atomic<bool>* stop = nullptr,
                           const PipelineStatus& status = nullptr);

}  // namespace magloc::bus
