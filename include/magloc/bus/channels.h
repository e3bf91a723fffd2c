// The LCM channels of magloc. All messages on a channel have the same type; every utime is in
// microseconds (publish time), utime_sample the time of the underlying measurement. In the
// simulation both are microseconds since the run started; on hardware, since the epoch.
//
//   Channel                    Type                     Publisher -> subscribers
//   MAGLOC_FRAME               lcmt_sensor_frame        sensor array (calibrated frame; the
//                                                       simulated array in `sim`) -> magnetic
//                                                       localizers, viewer, recorder
//   MAGLOC_FRAME_RAW           lcmt_sensor_frame        hardware array before calibration
//   MAGLOC_CURRENTS            lcmt_coil_currents       controller (LcmCoilDriver): currents
//                                                       commanded, within limits -> amplifiers
//                                                       (the plant sim, or a hardware bridge)
//   MAGLOC_CURRENTS_MEASURED   lcmt_coil_currents       amplifiers/plant: currents actually
//                                                       flowing, published just before each
//                                                       frame they apply to -> maglev localizer
//   MAGLOC_POSE_<NAME>         lcmt_magnet_pose         one per pose source: MAGLOC_POSE_MAGLEV,
//                                                       _DIPOLE, _GIVEN_ORIENTATION (localizer
//                                                       threads), _OPTOTRAK (the tracker, or an
//                                                       NDI bridge on hardware) -> controller
//                                                       (follows one), viewer, recorder
//   MAGLOC_TRUTH               lcmt_magnet_pose         plant simulation's true pose (sim only)
//   MAGLOC_STATUS              lcmt_controller_status   controller, 50 Hz and on every state
//                                                       change: state, why, errors, rates
//
// The default provider is udpm://239.255.76.67:7667?ttl=0 (multicast that never leaves the
// host). Each thread of the pipeline opens its own lcm::LCM on the URL, so the provider must be
// shared between instances (udpm, or file:// for logs); memq:// is per instance and suits only
// single-threaded tests.
#pragma once

#include <string>

namespace magloc::bus::channels {

inline constexpr const char* kFrame = "MAGLOC_FRAME";
inline constexpr const char* kFrameRaw = "MAGLOC_FRAME_RAW";
inline constexpr const char* kCurrents = "MAGLOC_CURRENTS";
inline constexpr const char* kCurrentsMeasured = "MAGLOC_CURRENTS_MEASURED";
inline constexpr const char* kTruth = "MAGLOC_TRUTH";
inline constexpr const char* kStatus = "MAGLOC_STATUS";
inline constexpr const char* kPosePrefix = "MAGLOC_POSE_";

/// MAGLOC_POSE_<NAME>: "given-orientation" -> MAGLOC_POSE_GIVEN_ORIENTATION.
inline std::string PoseChannel(const std::string& source) {
  std::string c = kPosePrefix;
  for (char ch : source) {
    c += ch == '-' ? '_' : (ch >= 'a' && ch <= 'z') ? static_cast<char>(ch - 'a' + 'A') : ch;
  }
  return c;
}

}  // namespace magloc::bus::channels
