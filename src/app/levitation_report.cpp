// The summary of a levitation run (its JSON is sim::RunReportJson), whichever scheduler.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sim/run_report.h"

namespace magloc::app {

nlohmann::json ResultJson(const LevitationSimConfig& c, const LevitationResult& r) {
  return sim::RunReportJson(c, r);
}

std::string DeadlineLine(const LevitationResult& r) {
  const runtime::DeadlineStats& d = r.deadlines;
  const std::string slips =
      r.environment_slips > 0
          ? fmt::format("; the simulator stalled {} times ({:.1f} ms, resynchronized)",
                        r.environment_slips, r.environment_slipped_s * 1e3)
          : std::string();
  return fmt::format(
      "deadlines: {} cycles at {:.1f} Hz (clock), {} late (> {:.2f} ms), {} skipped, worst "
      "{:.2f} ms, p99 {:.2f} ms; {}{}",
      d.cycles, d.measured_rate_hz, d.late_cycles, d.late_threshold_s * 1e3, d.skipped_cycles,
      d.worst_lateness_s * 1e3, d.p99_lateness_s * 1e3,
      !r.realtime.requested ? std::string("real-time scheduling off")
      : r.realtime.fifo && r.realtime.memory_locked
          ? fmt::format("SCHED_FIFO {} and memory locked", r.realtime.priority)
          : "NOT real-time: " + r.realtime.warning,
      slips);
}

void PrintSummary(const LevitationSimConfig& c, const LevitationResult& r) {
  fmt::print("levitation: {} along '{}' for {:.1f} s, controller on {}, sensor {}, coil model "
             "error {}{}\n",
             r.stable ? "STABLE" : "FAILED", control::ToString(c.path.kind), r.sim_time_s,
             c.control_source, c.sensor, c.coil_error.label,
             c.controller.alternation.enabled ? ", alternation on" : "");
  if (!r.stable && r.fell_at_s >= 0.0) {
    fmt::print("  failure: {} at t = {:.3f} s\n", r.failure, r.fell_at_s);
  } else if (!r.stable) {
    fmt::print("  failure: {}\n", r.failure);
  }
  if (c.controller.alternation.enabled) {
    const control::AlternationConfig& a = c.controller.alternation;
    fmt::print(
        "  alternation: quiet {:.2f} ms every {:.2f} ms (duty {:.2f}), sensors triggered "
        "{:.2f} ms in, conversion {:.2f} ms\n",
        a.window_s * 1e3, a.period_s * 1e3, a.duty(), a.settle_s * 1e3,
        sensors::SensorSpecByName(c.sensor).conversion_window_s * 1e3);
  }
  fmt::print("  tracking error  rms {:.3f} mm, max {:.3f} mm; orientation rms {:.4f} rad\n",
             r.tracking_m.rms * 1e3, r.tracking_m.max * 1e3, r.orientation_rad.rms);
  for (const auto& [name, st] : r.localizers) {
    if (st.position_m.count == 0) {
      fmt::print("  {:<18} localization: no estimate scored against the truth, good {}/{}\n", name,
                 st.good, st.estimates);
    } else {
      fmt::print("  {:<18} localization rms {:.3f} mm, max {:.3f} mm over {} scored, good {}/{}\n",
                 name, st.position_m.rms * 1e3, st.position_m.max * 1e3, st.position_m.count,
                 st.good, st.estimates);
    }
    for (const auto& [why, count] : st.rejected) fmt::print("      rejected {:>6}  {}\n", count, why);
  }
  fmt::print("  saturated axes {:.1f}%, control {:.0f} Hz, max |I| {:.2f} A, watchdog trips {}, "
             "{:.1f}x real time\n",
             100.0 * r.saturated_axis_fraction, r.control_rate_hz, r.max_abs_current_A,
             r.watchdog_trips, r.realtime_factor);
  if (!r.current_step_A.empty()) {
    const sim::StepQuantiles step = sim::Quantiles(r.current_step_A);
    fmt::print(
        "  estimator {}, {} allocation rows; current step per cycle p50 {:.3f} A, p95 "
        "{:.3f} A, max {:.3f} A\n",
        control::ToString(c.controller.estimator), sim::AllocationRows(c), step.p50, step.p95,
        step.max);
  }
  if (!r.nis.empty()) {
    const nlohmann::json nis = sim::NisJson(r);
    fmt::print(
        "  estimator NIS ({} dof, {} accepted poses): mean {:.2f}, median {:.2f}, p95 "
        "{:.2f}\n",
        r.nis_dof, r.nis.size(), nis["mean"].get<double>(), nis["median"].get<double>(),
        nis["p95"].get<double>());
  }
  if (r.frames > 0) {
    fmt::print(
        "  sensor timing {}, eddy lag {:.2f} ms (modelled {:.2f} ms); masked {:.1f}% "
        "(rated range), overflow {:.1f}% (ADC); window vs latest current p95 {:.3f} A\n",
        sensors::ToString(c.sensor_timing), c.eddy_tau_s * 1e3, c.eddy_model_tau_s * 1e3,
        100.0 * r.masked_axis_fraction, 100.0 * r.overflow_axis_fraction,
        sim::Quantiles(r.window_vs_latest_A).p95);
  }
  if (r.lqr.designed) {
    fmt::print("  LQR at the last setpoint: hover currents up to {:.2f} A ({}), fastest "
               "open-loop mode {:+.1f} /s, closed-loop |z| max {:.3f}\n",
               r.lqr.hover_max_current_A, r.lqr.hover_feasible ? "feasible" : "NOT feasible",
               r.lqr.open_loop_max_real_per_s, r.lqr.closed_loop_max_magnitude);
  }
  if (r.scheduler == "realtime") fmt::print("  {}\n", DeadlineLine(r));
}

}  // namespace magloc::app
