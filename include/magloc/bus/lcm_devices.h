// The LCM implementations of the control module's device interfaces:
//   LcmCoilDriver - a CoilDriver that publishes the (limit-checked) commands on MAGLOC_CURRENTS
//                   for the amplifiers (a hardware bridge, or the plant simulation);
//   LcmTracker    - a Tracker that reads poses from a channel (MAGLOC_POSE_OPTOTRAK, as an NDI
//                   bridge would publish them).
#pragma once

#include <memory>
#include <string>

#include "magloc/bus/channels.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/control/coil_driver.h"
#include "magloc/control/tracker.h"

namespace magloc::bus {

class LcmCoilDriver final : public control::CoilDriver {
 public:
  /// `bus` must outlive the driver. Limits from the rig.
  LcmCoilDriver(LcmBus* bus, const Rig& rig, std::string channel = channels::kCurrents);
  int num_coils() const override { return static_cast<int>(limits_.size()); }
  void Command(const control::CoilVector& currents_A, std::int64_t utime) override;
  const control::DriverFaults& faults() const override { return faults_; }
  /// Feasibility flag carried by the next message.
  void set_feasible(bool f) { feasible_ = f; }
  long published() const { return published_; }

 private:
  LcmBus* bus_;
  std::string channel_;
  control::CoilVector limits_, work_;
  control::DriverFaults faults_;
  bool feasible_ = true;
  long published_ = 0;
};

class LcmTracker final : public control::Tracker {
 public:
  LcmTracker(LcmBus* bus, std::string channel = channels::PoseChannel("optotrak"));
  bool Read(localize::PoseEstimate* out, double timeout_s) override;
  std::string Describe() const override { return "lcm " + channel_; }

 private:
  LcmBus* bus_;
  std::string channel_;
  bool has_ = false;
  localize::PoseEstimate latest_;
};

}  // namespace magloc::bus
