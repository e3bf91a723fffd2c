#include "magloc/app/stop_signals.h"

namespace magloc::app {

namespace {
std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};
void OnStopSignal(int sig) {
  g_signal.store(sig);
  g_stop.store(true);
}
}  // namespace

std::atomic<bool>& StopSignals::Flag() { return g_stop; }
int StopSignals::LastSignal() { return g_signal.load(); }

StopSignals::StopSignals() {
  g_stop.store(false);
  g_signal.store(0);
  struct sigaction sa {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  sigaction(SIGINT, &sa, &old_int_);
  sigaction(SIGTERM, &sa, &old_term_);
}

StopSignals::~StopSignals() {
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
}

}  // namespace magloc::app
