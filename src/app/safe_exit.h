// How a command that drove the coils leaves (zero on every exit; README, "Every way out"):
// the run's last MAGLOC_STATUS ("stopped" or "fault", with the reason), the rule for a
// signalled run (not "stable", "stopped_by": "signal", exit 1) and the JSON of the coils' ramp
// to zero (runtime/safe_stop.h).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "magloc/core/rig.h"
#include "magloc/runtime/runtime.h"
#include "magloc/runtime/safe_stop.h"

namespace magloc::app {

/// The options every command's stop uses (SafeStopOptions' defaults).
runtime::SafeStopOptions SafeStopDefaults();

/// What ended a run: "signal" (SIGINT/SIGTERM), "failure" (r.stable false before the stop) or
/// "duration". A signalled run is made not stable ("stopped by SIGTERM at 3.2 s"); coils that
/// were not confirmed at zero make any run not stable (the command exits 1).
/// `zero` may be null (coils simulated in process: nothing to zero).
std::string ApplyExitRule(runtime::RunResult* r, const runtime::SafeStopResult* zero);

/// The last MAGLOC_STATUS of a run: "stopped" (the duration, a signal) or "fault" (a failure,
/// coils not confirmed at zero), message "<why>; <what the coils did>".
void PublishFinalStatus(runtime::Outbox* outbox, const std::string& stopped_by,
                        const runtime::RunResult& r, const runtime::SafeStopResult* zero,
                        const std::string& localizer);

nlohmann::json SafeStopJson(const runtime::SafeStopResult& z);

/// The largest |current| a MAGLOC_CURRENTS_MEASURED sample may carry: 1.25x the largest coil
/// limit (an amplifier's overshoot); beyond it the current monitor rejects the sample.
double MeasuredCurrentLimit(const Rig& rig);

}  // namespace magloc::app
