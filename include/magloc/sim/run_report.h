// The one result layout of a levitation run, whichever scheduler ran it: the document that
// `magloc sim levitate --json`, `demo --json`, `levitate --json`, the study's cells and Python's
// magloc.sim.levitate return.
#pragma once

#include <vector>

#include <nlohmann/json.hpp>

#include "magloc/runtime/runtime.h"
#include "magloc/sim/sim_run.h"

namespace magloc::sim {

/// The run's report: stability, tracking, each localizer's figures, currents, estimator,
/// LQR, deadlines (real time) and faults.
nlohmann::json RunReportJson(const LevitationSimConfig& c, const runtime::RunResult& r);

/// p50 / p95 / max of a sample (the lower of the two nearest ranks; all 0 when empty).
struct StepQuantiles {
  double p50 = 0.0, p95 = 0.0, max = 0.0;
};
StepQuantiles Quantiles(std::vector<double> v);

/// The estimator's normalized innovation squared (RunResult::nis): {dof, count, mean, median,
/// p95}, the figures null without accepted poses. Mean dof when the estimator's stated
/// measurement noise is right, dof / k^2 when it is k-fold too large.
nlohmann::json NisJson(const runtime::RunResult& r);

/// The allocation's rows: 6 when a field along the magnet axis is asked for, else 5.
int AllocationRows(const LevitationSimConfig& c);

}  // namespace magloc::sim
