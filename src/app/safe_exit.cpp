#include "safe_exit.h"

#include <algorithm>
#include <csignal>

#include <fmt/format.h>

#include "magloc/app/stop_signals.h"
#include "magloc/devices/devices.h"

namespace magloc::app {

runtime::SafeStopOptions SafeStopDefaults() { return runtime::SafeStopOptions{}; }

std::string ApplyExitRule(runtime::RunResult* r, const runtime::SafeStopResult* zero) {
  std::string by = "duration";
  if (!r->stable) {
    by = "failure";
  } else if (StopSignals::Flag().load()) {
    by = "signal";
    const int sig = StopSignals::LastSignal();
    r->stable = false;
    r->failure = fmt::format("stopped by {} at {:.2f} s", sig == SIGINT ? "SIGINT" : "SIGTERM",
                             r->sim_time_s);
  }
  if (zero != nullptr && zero->monitored && !zero->confirmed_zero) {
    r->stable = false;
    r->failure += r->failure.empty() ? "" : "; ";
    r->failure += zero->message;
  }
  return by;
}

void PublishFinalStatus(runtime::Outbox* outbox, const std::string& stopped_by,
                        const runtime::RunResult& r, const runtime::SafeStopResult* zero,
                        const std::string& localizer) {
  if (outbox == nullptr) return;
  const bool zero_failed = zero != nullptr && zero->monitored && !zero->confirmed_zero;
  runtime::Outbox::Status s;
  devices::WallClock clock;
  s.utime = clock.NowMicros();
  s.state = stopped_by == "failure" || zero_failed ? "fault" : "stopped";
  std::string why = stopped_by == "duration" ? "end of the run" : r.failure;
  if (zero != nullptr) why += "; " + zero->message;
  s.message = why;
  s.localizer = localizer;
  s.watchdog_trips = r.watchdog_trips;
  s.deadlines = r.deadlines;
  outbox->PublishStatus(s);
}

nlohmann::json SafeStopJson(const runtime::SafeStopResult& z) {
  return {{"confirmed_zero", z.confirmed_zero},
          {"monitored", z.monitored},
          {"max_abs_measured_A", z.max_abs_measured_A},
          {"took_s", z.took_s},
          {"commands", z.commands},
          {"message", z.message}};
}

double MeasuredCurrentLimit(const Rig& rig) {
  double m = 0.0;
  for (const CoilSpec& c : rig.coils) m = std::max(m, c.current_limit_A);
  return 1.25 * m;
}

}  // namespace magloc::app
