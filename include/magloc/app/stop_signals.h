// SIGINT/SIGTERM as a clean stop. While a StopSignals is alive, the two signals set Flag()
// instead of killing the process; long runs poll it and end as if their duration were over
// (outputs committed, devices released, results printed). The previous handlers are restored
// when it goes.
#pragma once

#include <atomic>
#include <csignal>

namespace magloc::app {

class StopSignals {
 public:
  StopSignals();  ///< Clears Flag() and installs the handlers.
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  /// True once SIGINT or SIGTERM arrived while a StopSignals was alive.
  static std::atomic<bool>& Flag();
  /// The signal that set Flag() (SIGINT, SIGTERM), 0 when none did.
  static int LastSignal();

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

}  // namespace magloc::app
