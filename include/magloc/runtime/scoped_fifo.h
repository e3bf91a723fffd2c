// ScopedThreadFifo: the calling thread runs SCHED_FIFO at a priority for the scope's life, then
// returns to the policy it had. Threads created meanwhile inherit the policy (glibc's default
// PTHREAD_INHERIT_SCHED). That is how the LCM devices' hidden reader threads get real-time
// priority: liblcm's udpm provider starts one reader thread per lcm_t when the first channel is
// subscribed, from the calling thread, and magloc cannot reach it afterwards. Construct the LCM
// devices a real-time loop reads from (current monitor, tracker, truth, a bridge's command
// subscription) inside one of these, or their readers stay SCHED_OTHER and, on a machine whose
// cores the FIFO threads fill, deliver the bus's messages milliseconds late.
//
// Same rules as SetThreadFifo (realtime.h): never in a sanitizer build; where the process is not
// permitted, inactive with the reason in why().
#pragma once

#include <sched.h>

#include <string>

namespace magloc::runtime {

class ScopedThreadFifo {
 public:
  /// priority <= 0: does nothing (a --no-realtime run).
  explicit ScopedThreadFifo(int priority);
  ~ScopedThreadFifo();
  ScopedThreadFifo(const ScopedThreadFifo&) = delete;
  ScopedThreadFifo& operator=(const ScopedThreadFifo&) = delete;

  /// True while the calling thread runs SCHED_FIFO by this scope.
  bool active() const { return active_; }
  /// Why it is not active ("" when it is, or when not asked).
  const std::string& why() const { return why_; }

 private:
  bool active_ = false;
  int old_policy_ = SCHED_OTHER;
  sched_param old_param_{};
  std::string why_;
};

}  // namespace magloc::runtime
