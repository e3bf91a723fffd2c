#include "magloc/sim/run_report.h"

#include <algorithm>
#include <cmath>

#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"

namespace magloc::sim {

using nlohmann::json;

namespace {

// With nothing scored (count 0) the figures are null, never a 0 computed over nothing.
json StatsJson(const runtime::ErrorStats& s, double scale) {
  if (s.count == 0) return json{{"rms", nullptr}, {"max", nullptr}, {"count", 0}};
  return json{{"rms", s.rms * scale}, {"max", s.max * scale}, {"count", s.count}};
}

}  // namespace

StepQuantiles Quantiles(std::vector<double> v) {
  StepQuantiles q;
  if (v.empty()) return q;
  std::sort(v.begin(), v.end());
  auto at = [&v](double f) {
    return v[static_cast<std::size_t>(f * static_cast<double>(v.size() - 1))];
  };
  q.p50 = at(0.5);
  q.p95 = at(0.95);
  q.max = v.back();
  return q;
}

json NisJson(const runtime::RunResult& r) {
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

json RunReportJson(const LevitationSimConfig& c, const runtime::RunResult& r) {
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
  j["infeasible_cycle_fraction"] = r.control_cycles > 0 ? static_cast<double>(r.infeasible_cycles) /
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

}  // namespace magloc::sim
