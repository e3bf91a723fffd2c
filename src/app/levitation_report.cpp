// The one result layout of a levitation run (JSON and summary), whichever scheduler.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"

namespace magloc::app {

using nlohmann::json;

namespace {

// With nothing scored (count 0) the figures are null, never a 0 computed over nothing.
json StatsJson(const runtime::ErrorStats& s, double scale) {
  if (s.count == 0) return json{{"rms", nullptr}, {"max", nullptr}, {"count", 0}};
  return json{{"rms", s.rms * scale}, {"max", s.max * scale}, {"count", s.count}};
}

struct StepQuantiles {
  double p50 = 0.0, p95 = 0.0, max = 0.0;
};

StepQuantiles Quantiles(std::vector<double> v) {
  StepQuantiles q;
  if (v.empty()) return q;
  std::sort(v.begin(), v.end());
  auto at = [&v](double f) { return v[static_cast<std::size_t>(f * static_cast<double>(v.size() - 1))]; };
  q.p50 = at(0.5);
  q.p95 = at(0.95);
  q.max = v.back();
  return q;
}

// The estimator's normalized innovation squared: mean dof when its stated measurement noise is
// right, dof / k^2 when it is k-fold too large (null figures without accepted poses).
json NisJson(const LevitationResult& r) {
  if (r.nis.empty()) {
    return json{
        {"dof", r.nis_dof}, {"count", 0}, {"mean", nullptr}, {"median", nullptr}, {"p95", nullptr}};
  }
  double sum = 0.0;
  for (double v : r.nis) sum += v;
  const StepQuantiles q = Quantiles(r.nis);
  return json{{"dof", r.nis_dof},
              {"count", r.nis.size()},
              {"mean", sum / static_cast<double>(r.nis.size())},
              {"median", q.p50},
              {"p95", q.p95}};
}

int AllocationRows(const LevitationSimConfig& c) {
  return std::isnan(c.controller.field_along_axis_T) ? 5 : 6;
}

}  // namespace

json ResultJson(const LevitationSimConfig& c, const LevitationResult& r) {
  json loc = json::object();
  json dir = json::object();
  for (const auto& [name, st] : r.localizers) {
    loc[name] = StatsJson(st.position_m, 1e3);
    loc[name]["good_fraction"] =
        st.estimates > 0 ? static_cast<double>(st.good) / static_cast<double>(st.estimates) : 0.0;
    loc[name]["estimates"] = st.estimates;
    loc[name]["rejected"] = st.rejected;
    dir[name] = StatsJson(st.direction_rad, 1.0);
  }
  json j;
  j["stable"] = r.stable;
  j["failure"] = r.failure;
  j["tracking_error_mm"] = StatsJson(r.tracking_m, 1e3);
  j["orientation_error_rad"] = StatsJson(r.orientation_rad, 1.0);
  j["localization_error_mm"] = loc;
  j["localization_direction_error_rad"] = dir;
  j["saturated_axis_fraction"] = r.saturated_axis_fraction;
  j["masked_axis_fraction"] = r.masked_axis_fraction;
  j["overflow_axis_fraction"] = r.overflow_axis_fraction;
  j["overload_events"] = r.overload_events;
  const StepQuantiles wl = Quantiles(r.window_vs_latest_A);
  j["window_vs_latest_current_A"] = {{"p50", wl.p50}, {"p95", wl.p95}, {"max", wl.max}};
  j["control_rate_hz"] = r.control_rate_hz;
  j["max_abs_current_A"] = r.max_abs_current_A;
  j["watchdog_trips"] = r.watchdog_trips;
  j["realtime_factor"] = r.realtime_factor;
  j["infeasible_cycle_fraction"] =
      r.control_cycles > 0 ? static_cast<double>(r.infeasible_cycles) /
                                 static_cast<double>(r.control_cycles)
                           : 0.0;
  j["sim_time_s"] = r.sim_time_s;
  j["frames"] = r.frames;
  const StepQuantiles step = Quantiles(r.current_step_A);
  j["current_step_A"] = {{"p50", step.p50}, {"p95", step.p95}, {"max", step.max}};
  j["estimator"] = {{"kind", control::ToString(c.controller.estimator)},
                    {"measurement_inflation", c.controller.estimator_config.measurement_inflation},
                    {"nis", NisJson(r)}};
  j["allocation_rows"] = AllocationRows(c);
  if (r.lqr.designed) {
    j["lqr"] = {{"hover_feasible", r.lqr.hover_feasible},
                {"hover_max_current_A", r.lqr.hover_max_current_A},
                {"open_loop_max_real_per_s", r.lqr.open_loop_max_real_per_s},
                {"closed_loop_max_magnitude", r.lqr.closed_loop_max_magnitude},
                {"hover_field_along_axis_mT", r.lqr.hover_field_along_axis_T * 1e3},
                {"duty", c.controller.alternation.duty()}};
  }
  j["config"] = {{"localizer", c.control_source},
                 {"sensor", c.sensor},
                 {"coil_model_error", c.coil_error.label},
                 {"alternation", c.controller.alternation.enabled},
                 {"alternation_ms", c.controller.alternation.enabled
                                        ? json{{"period", c.controller.alternation.period_s * 1e3},
                                               {"window", c.controller.alternation.window_s * 1e3},
                                               {"settle", c.controller.alternation.settle_s * 1e3}}
                                        : json(nullptr)},
                 {"estimator", control::ToString(c.controller.estimator)},
                 {"allocation_rows", AllocationRows(c)},
                 {"path", control::ToString(c.path.kind)},
                 {"sensor_timing", sensors::ToString(c.sensor_timing)},
                 {"eddy_tau_ms", c.eddy_tau_s * 1e3},
                 {"eddy_model_tau_ms", c.eddy_model_tau_s * 1e3},
                 {"amp_ripple_mA", c.amplifier_errors.ripple_A * 1e3},
                 {"amp_offset_mA", c.amplifier_errors.zero_offset_sigma_A * 1e3},
                 {"localizer_currents", c.localizer_latest_currents ? "latest" : "window"},
                 {"coil_model", c.coil_model_label},
                 {"coil_model_uncertainty", c.coil_model_uncertainty},
                 {"duration_s", c.duration_s},
                 {"seed", c.seed}};
  j["scheduler"] = r.scheduler;
  j["truth_scored"] = r.truth_scored;
  j["control_cycles"] = r.control_cycles;
  j["poses_to_controller"] = r.poses_to_controller;
  j["fell_at_s"] = r.fell_at_s;
  j["deadlines"] = {{"cycles", r.deadlines.cycles},
                    {"late_cycles", r.deadlines.late_cycles},
                    {"skipped_cycles", r.deadlines.skipped_cycles},
                    {"worst_lateness_ms", r.deadlines.worst_lateness_s * 1e3},
                    {"p99_lateness_ms", r.deadlines.p99_lateness_s * 1e3},
                    {"late_threshold_ms", r.deadlines.late_threshold_s * 1e3},
                    {"measured_rate_hz", r.deadlines.measured_rate_hz}};
  j["realtime"] = {{"requested", r.realtime.requested},
                   {"sched_fifo", r.realtime.fifo},
                   {"priority", r.realtime.priority},
                   {"memory_locked", r.realtime.memory_locked},
                   {"warning", r.realtime.warning}};
  j["environment"] = {{"slips", r.environment_slips},
                      {"slipped_ms", r.environment_slipped_s * 1e3}};
  j["driver_faults"] = {{"non_finite", r.driver_faults.non_finite},
                        {"clamped", r.driver_faults.clamped}};
  return j;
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
    const StepQuantiles step = Quantiles(r.current_step_A);
    fmt::print("  estimator {}, {} allocation rows; current step per cycle p50 {:.3f} A, p95 "
               "{:.3f} A, max {:.3f} A\n",
               control::ToString(c.controller.estimator), AllocationRows(c), step.p50, step.p95,
               step.max);
  }
  if (!r.nis.empty()) {
    const json nis = NisJson(r);
    fmt::print(
        "  estimator NIS ({} dof, {} accepted poses): mean {:.2f}, median {:.2f}, p95 "
        "{:.2f}\n",
        r.nis_dof, r.nis.size(), nis["mean"].get<double>(), nis["median"].get<double>(),
        nis["p95"].get<double>());
  }
  if (r.frames > 0) {
    fmt::print("  sensor timing {}, eddy lag {:.2f} ms (modelled {:.2f} ms); masked {:.1f}% "
               "(rated range), overflow {:.1f}% (ADC); window vs latest current p95 {:.3f} A\n",
               sensors::ToString(c.sensor_timing), c.eddy_tau_s * 1e3, c.eddy_model_tau_s * 1e3,
               100.0 * r.masked_axis_fraction, 100.0 * r.overflow_axis_fraction,
               Quantiles(r.window_vs_latest_A).p95);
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
