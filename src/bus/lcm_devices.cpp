#include "magloc/bus/lcm_devices.h"

#include <chrono>

#include "magloc/bus/recording.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"

namespace magloc::bus {

LcmCoilDriver::LcmCoilDriver(LcmBus* bus, const Rig& rig, std::string channel)
    : bus_(bus), channel_(std::move(channel)) {
  limits_.resize(rig.num_coils());
  for (int i = 0; i < rig.num_coils(); ++i) {
    limits_[i] = rig.coils[static_cast<std::size_t>(i)].current_limit_A;
  }
  work_.setZero(rig.num_coils());
}

void LcmCoilDriver::Command(const control::CoilVector& currents_A, std::int64_t utime) {
  work_ = currents_A;
  if (work_.size() != limits_.size()) work_.setZero(limits_.size());
  control::SanitizeCurrents(limits_, &work_, &faults_);
  magloc::lcmt_coil_currents msg;
  CurrentsToLcm(Eigen::VectorXd(work_), utime, feasible_, &msg);
  bus_->Publish(channel_, msg);
  ++published_;
}

LcmTracker::LcmTracker(LcmBus* bus, std::string channel) : bus_(bus), channel_(std::move(channel)) {
  bus_->Subscribe<magloc::lcmt_magnet_pose>(channel_, [this](const magloc::lcmt_magnet_pose& m) {
    latest_ = EstimateFromLcm(m);
    has_ = true;
  });
}

bool LcmTracker::Read(localize::PoseEstimate* out, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!has_) {
    const double left =
        std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0.0) return false;
    bus_->Handle(left);
  }
  *out = latest_;
  has_ = false;
  return true;
}

}  // namespace magloc::bus
