// Zero on every exit: how a run that drove coils leaves them.
//
//   RampToZero      ramps the commands from the last one to zero over `ramp_s` (at the control
//                   period), then keeps commanding zero until the current monitor reads every
//                   coil below `zero_tolerance_A` in a sample taken after zero was commanded,
//                   or `timeout_s` has passed (not confirmed: the caller exits 1).
//   SafeStopDriver  a control::CoilDriver in front of the real one that remembers the last
//                   command; Stop() runs RampToZero once from it, and its destructor does so if
//                   nobody did (an exception, an early return), so every way out of a command
//                   that owns one zeroes the coils.
// Both run on any devices::Clock (tests: devices::SimClock).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "magloc/control/coil_driver.h"
#include "magloc/devices/devices.h"

namespace magloc::runtime {

struct SafeStopOptions {
  double ramp_s = 0.05;            ///< Last command -> zero, linearly.
  double zero_tolerance_A = 0.01;  ///< |I| of every coil below this: confirmed.
  double timeout_s = 1.0;          ///< From the start of the ramp.
  double period_s = 0.00125;       ///< Command period (the control rate, 800 Hz).
  /// The newest sample time the monitor holds (microseconds; e.g.
  /// LcmCurrentMonitor::newest_utime). With it, only a sample taken after zero was commanded
  /// confirms; without it, any reading does (a monitor that holds its newest value).
  std::function<std::int64_t()> newest_sample_utime;
  std::string Validate() const;
};

struct SafeStopResult {
  bool ran = false;
  bool monitored = false;            ///< A current monitor was read.
  bool confirmed_zero = false;       ///< The monitor read every coil below the tolerance.
  double max_abs_measured_A = -1.0;  ///< Largest |I| at the last reading (-1: none).
  double took_s = 0.0;               ///< Start of the ramp -> confirmed (or gave up).
  long commands = 0;
  std::string message;  ///< One line: what the coils did.
};

SafeStopResult RampToZero(control::CoilDriver& coils, devices::CurrentMonitor* monitor,
                          devices::Clock& clock, const control::CoilVector& last_command_A,
                          const SafeStopOptions& options);

class SafeStopDriver final : public control::CoilDriver {
 public:
  /// `inner`, `clock` required; `monitor` may be null (zero commanded, not confirmed). All
  /// must outlive this.
  SafeStopDriver(control::CoilDriver* inner, devices::CurrentMonitor* monitor,
                 devices::Clock* clock, SafeStopOptions options = {});
  ~SafeStopDriver() override;
  SafeStopDriver(const SafeStopDriver&) = delete;
  SafeStopDriver& operator=(const SafeStopDriver&) = delete;

  int num_coils() const override { return inner_->num_coils(); }
  /// Forwards and remembers; ignored once Stop() has begun.
  void Command(const control::CoilVector& currents_A, std::int64_t utime) override;
  const control::DriverFaults& faults() const override { return inner_->faults(); }
  /// Ramps to zero once (later calls return the first result). Call from one thread, when no
  /// other thread commands any more.
  const SafeStopResult& Stop();
  bool stopped() const { return stopping_.load(); }
  const SafeStopResult& result() const { return result_; }

 private:
  control::CoilDriver* inner_;
  devices::CurrentMonitor* monitor_;
  devices::Clock* clock_;
  SafeStopOptions options_;
  control::CoilVector last_;
  std::atomic<bool> stopping_{false};
  SafeStopResult result_;
};

}  // namespace magloc::runtime
