#include "magloc/runtime/realtime.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

namespace magloc::runtime {

bool SetThreadFifo(int priority, std::string* why) {
  if (kSanitizerBuild) {
    if (why != nullptr) *why = "SCHED_FIFO: not taken in a sanitizer build (runtime/realtime.h)";
    return false;
  }
  const int lo = sched_get_priority_min(SCHED_FIFO), hi = sched_get_priority_max(SCHED_FIFO);
  sched_param p{};
  p.sched_priority = std::clamp(priority, lo, hi);
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p);
  if (rc != 0) {
    if (why != nullptr) {
      *why = std::string("SCHED_FIFO: ") + std::strerror(rc) +
             " (needs root or CAP_SYS_NICE, or an RLIMIT_RTPRIO above 0)";
    }
    return false;
  }
  return true;
}

bool LockMemory(std::string* why) {
  if (kSanitizerBuild) {
    if (why != nullptr) *why = "mlockall: not taken in a sanitizer build (runtime/realtime.h)";
    return false;
  }
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    if (why != nullptr) {
      *why = std::string("mlockall: ") + std::strerror(errno) +
             " (needs root or CAP_IPC_LOCK, or a larger RLIMIT_MEMLOCK)";
    }
    return false;
  }
  return true;
}

void UnlockMemory() { munlockall(); }

void LatenessHistogram::Add(double lateness_s) {
  const double b = std::max(0.0, lateness_s) / kBin_s;
  const int i = b >= kBins - 1 ? kBins - 1 : static_cast<int>(b);
  ++bins_[static_cast<std::size_t>(i)];
  ++count_;
}

double LatenessHistogram::Quantile(double q) const {
  if (count_ == 0) return 0.0;
  const double target = std::clamp(q, 0.0, 1.0) * static_cast<double>(count_);
  double acc = 0.0;
  for (int i = 0; i < kBins; ++i) {
    acc += bins_[static_cast<std::size_t>(i)];
    if (acc >= target) return (i + 1) * kBin_s;
  }
  return kBins * kBin_s;
}

}  // namespace magloc::runtime
