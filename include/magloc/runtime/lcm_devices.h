// The bus side of the runtime's devices (LCM, any provider URL; see bus/channels.h):
//   LcmCoilDriver     control::CoilDriver: publishes the limit-checked commands on
//                     MAGLOC_CURRENTS for the amplifier bridge (or `magloc virtual-board --plant`)
//   LcmTracker        control::Tracker: the newest pose on MAGLOC_POSE_OPTOTRAK (the Optotrak
//                     bridge)
//   LcmCurrentMonitor devices::CurrentMonitor: the amplifiers' MAGLOC_CURRENTS_MEASURED, kept as
//                     a time-stamped history
//   LcmTruthSource    devices::TruthSource: MAGLOC_TRUTH (a simulated world), with history
//   LcmOutbox         runtime::Outbox: publishes frames, poses, commands and MAGLOC_STATUS from
//                     its own thread (the stages only enqueue), dropping the oldest when behind
// Each owns its own lcm::LCM instance (one per thread of use) and takes it in its calls.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "magloc/bus/channels.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/control/coil_driver.h"
#include "magloc/control/tracker.h"
#include "magloc/devices/devices.h"
#include "magloc/lcmt_controller_status.hpp"
#include "magloc/runtime/runtime.h"
#include "magloc/sensors/current_history.h"

namespace magloc::runtime {

class LcmCoilDriver final : public control::CoilDriver {
 public:
  /// Opens its own bus on `url`. Limits from the rig. @throws bus::BusError.
  LcmCoilDriver(const std::string& url, const Rig& rig,
                std::string channel = bus::channels::kCurrents);
  int num_coils() const override { return static_cast<int>(limits_.size()); }
  void Command(const control::CoilVector& currents_A, std::int64_t utime) override;
  const control::DriverFaults& faults() const override { return faults_; }
  /// Feasibility flag carried by the next message.
  void set_feasible(bool f) { feasible_ = f; }
  long published() const { return published_; }

 private:
  bus::LcmBus bus_;
  std::string channel_;
  control::CoilVector limits_, work_;
  control::DriverFaults faults_;
  bool feasible_ = true;
  long published_ = 0;
};

class LcmTracker final : public control::Tracker {
 public:
  explicit LcmTracker(const std::string& url,
                      std::string channel = bus::channels::PoseChannel("optotrak"));
  /// The newest pose received since the last Read (older ones are dropped).
  bool Read(localize::PoseEstimate* out, double timeout_s) override;
  std::string Describe() const override { return "lcm " + channel_; }
  long received() const { return received_; }

 private:
  bus::LcmBus bus_;
  std::string channel_;
  bool has_ = false;
  localize::PoseEstimate latest_;
  long received_ = 0;
};

/// MAGLOC_CURRENTS_MEASURED as a CurrentMonitor. The samples go into a sensors::CurrentHistory
/// (linear between samples, held beyond the ends), so Currents(t0, t1) is the exact mean of
/// that model over the window, whatever the bridge's rate. A window (from < to; an instant
/// never waits) that ends after the newest sample waits up to `max_wait_s` for the sample that
/// covers it (the bridge publishes a sample 1-2 ms after it flowed; without the wait the window's
/// end is the held newest value, which the coil subtraction of a fast sensor cannot afford); when
/// the bridge has been silent for 50 ms it does not wait.
class LcmCurrentMonitor final : public devices::CurrentMonitor {
 public:
  /// `history_s` at up to `max_rate_hz` samples a second.
  explicit LcmCurrentMonitor(const std::string& url, int num_coils, double history_s = 0.5,
                             const std::string& channel = bus::channels::kCurrentsMeasured,
                             double max_wait_s = 0.004, double max_rate_hz = 8000.0);
  bool Currents(std::int64_t from_utime, std::int64_t to_utime,
                Eigen::VectorXd* currents_A) override;
  long received() const;
  /// Samples rejected: the wrong number of coils, a non-finite value, or a coil beyond
  /// `max_abs_A` (set_max_abs_A; a reading no amplifier can make is a fault, not a current).
  long rejected() const;
  void set_max_abs_A(double max_abs_A);
  /// The newest sample's time (microseconds; INT64_MIN before the first). Thread-safe.
  std::int64_t newest_utime();
  /// Windows that ended after the newest sample: all of them, and those still uncovered after
  /// the wait; the total time waited (s).
  struct WaitCounters {
    long waits = 0, uncovered = 0;
    double waited_s = 0.0;
  };
  WaitCounters wait_counters() const;

 private:
  void PumpLocked();
  mutable std::mutex mutex_;
  bus::LcmBus bus_;
  int num_coils_;
  std::int64_t max_wait_us_;
  sensors::CurrentHistory history_;
  long received_ = 0, rejected_ = 0;
  double max_abs_A_ = std::numeric_limits<double>::infinity();
  WaitCounters waits_;
};

class LcmTruthSource final : public devices::TruthSource {
 public:
  explicit LcmTruthSource(const std::string& url, double history_s = 0.5);
  bool TruthAt(std::int64_t utime, MagnetPose* pose) override;
  long received();

 private:
  void PumpLocked();
  std::mutex mutex_;
  bus::LcmBus bus_;
  std::int64_t history_us_;
  std::deque<std::pair<std::int64_t, MagnetPose>> history_;
  long received_ = 0;
};

/// The MAGLOC_STATUS message of `status`.
void StatusToLcm(const Outbox::Status& status, magloc::lcmt_controller_status* out);

class LcmOutbox final : public Outbox {
 public:
  /// @throws bus::BusError.
  explicit LcmOutbox(const std::string& url, int realtime_priority = 0);
  ~LcmOutbox() override;
  void Frame(const sensors::SensorFrame& calibrated, const std::string& source) override;
  void Pose(const std::string& source, const localize::PoseEstimate& e) override;
  void Commanded(const control::CoilVector& currents_A, std::int64_t utime,
                 bool feasible) override;
  void PublishStatus(const Status& s) override;
  /// Publishes a truth pose (a world bridge) and measured currents.
  void Truth(const MagnetPose& pose, std::int64_t utime);
  void Measured(const control::CoilVector& currents_A, std::int64_t utime);
  /// Publishes what is queued and stops the thread.
  void Close();
  long dropped() const;

 private:
  struct Item {
    std::string channel;
    std::vector<std::uint8_t> bytes;
  };
  template <typename T>
  void Enqueue(const std::string& channel, const T& msg);
  bus::LcmBus bus_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Item> queue_;
  bool closed_ = false;
  long dropped_ = 0;
  std::atomic<long> contended_{0};
  std::thread thread_;
};

}  // namespace magloc::runtime
