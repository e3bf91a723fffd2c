// Real-time scheduling for the threaded runtime: SCHED_FIFO threads and locked memory where the
// process is permitted (root, or CAP_SYS_NICE / CAP_IPC_LOCK, or an RLIMIT_RTPRIO above 0),
// and a one-line warning where it is not. The kernel's RT throttling (sched_rt_runtime_us)
// still leaves the rest of the machine 5% of each CPU, so a runaway loop cannot lock it up.
#pragma once

#include <array>
#include <cstdint>
#include <string>

namespace magloc::runtime {

struct RealtimeOptions {
  bool enabled = true;     ///< Try SCHED_FIFO and mlockall (false: plain threads, no warning).
  int priority = 80;       ///< Controller thread; the others run a few levels below.
  bool lock_memory = true; ///< mlockall(MCL_CURRENT | MCL_FUTURE).
  /// A control cycle is late when it starts more than this fraction of a period after its
  /// deadline.
  double late_fraction = 0.5;
  /// A simulated environment more than this behind the clock was itself not running (the
  /// machine stalled the simulator): it is resynchronized rather than integrated through the
  /// stall, and the slip is counted (s).
  double environment_max_lag_s = 0.003;
};

struct RealtimeReport {
  bool requested = false;
  bool fifo = false;           ///< Every runtime thread got SCHED_FIFO.
  bool memory_locked = false;
  int priority = 0;            ///< The controller thread's FIFO priority (0: none).
  std::string warning;         ///< One line when something requested was not permitted.
};

/// True in an AddressSanitizer or ThreadSanitizer build. Such a build never takes real-time
/// priority or locks memory: the sanitizer runtimes guard their own state with spin locks, and
/// a SCHED_FIFO thread spinning on a lock that a SCHED_OTHER thread holds runs on while the
/// holder gets only the kernel's RT-throttling remainder (5% of a CPU by default), so a 1.5 s
/// run took 40 minutes; and mlockall would pin the shadow memory.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kSanitizerBuild = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kSanitizerBuild = true;
#else
constexpr bool kSanitizerBuild = false;
#endif
#else
constexpr bool kSanitizerBuild = false;
#endif

/// Makes the calling thread SCHED_FIFO at `priority` (clamped to the system's range). False
/// with the reason ("sched_setscheduler: Operation not permitted ...", or a sanitizer build).
bool SetThreadFifo(int priority, std::string* why);
/// mlockall(MCL_CURRENT | MCL_FUTURE). False with the reason.
bool LockMemory(std::string* why);
/// Undoes LockMemory (munlockall), for tests.
void UnlockMemory();

/// Lateness of control cycles in 10 us bins up to 50 ms (the last bin holds the rest): p99
/// without storing every sample, and without allocation.
class LatenessHistogram {
 public:
  void Add(double lateness_s);
  double Quantile(double q) const;
  long count() const { return count_; }

 private:
  static constexpr int kBins = 5000;
  static constexpr double kBin_s = 10e-6;
  std::array<std::uint32_t, kBins> bins_{};
  long count_ = 0;
};

}  // namespace magloc::runtime
