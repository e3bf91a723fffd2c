#include "magloc/runtime/scoped_fifo.h"

#include <pthread.h>

#include "magloc/runtime/realtime.h"

namespace magloc::runtime {

ScopedThreadFifo::ScopedThreadFifo(int priority) {
  if (priority <= 0) return;
  if (pthread_getschedparam(pthread_self(), &old_policy_, &old_param_) != 0) {
    why_ = "pthread_getschedparam failed";
    return;
  }
  active_ = SetThreadFifo(priority, &why_);
}

ScopedThreadFifo::~ScopedThreadFifo() {
  if (active_) pthread_setschedparam(pthread_self(), old_policy_, &old_param_);
}

}  // namespace magloc::runtime
