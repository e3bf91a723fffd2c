// magloc bench control: control-cycle compute and lockstep speed, as JSON.
#include <algorithm>
#include <iostream>
#include <memory>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

namespace magloc::app {

using nlohmann::json;

namespace {

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1.0 - f) + v[i + 1] * f : v[i];
}

}  // namespace

void RegisterBenchControl(CLI::App& bench) {
  CLI::App* cmd = bench.add_subcommand(
      "control",
      "Control-cycle compute (localize + estimator + LQR + allocate) and lockstep speed");
  auto rig_path = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  auto duration = std::make_shared<double>(10.0);
  AddRigOption(cmd, rig_path.get());
  AddJsonOption(cmd, json_out.get());
  cmd->add_option("--duration", *duration, "Simulated seconds of each run")
      ->check(PositiveNumber(86400.0));
  cmd->footer(
      "cycle_us: per control cycle, the magnetic localizer's solve (maglev, future sensor, no\n"
      "coil-model error, in the loop) + the controller, p50/p99 over the run; control_us: the\n"
      "controller alone (estimator + LQR + allocation, the default Kalman design).\n"
      "realtime_factor: lockstep speed of the Done-when run (Optotrak in the loop, realistic\n"
      "coil-model error, circle), simulated seconds per wall second.\n"
      "Example:\n  magloc bench control --json");
  cmd->callback([=] {
    const Rig rig = LoadRigOrDefault(*rig_path);
    LevitationOptions a;
    a.localizer = "maglev";
    a.alongside = "none";
    a.sensor = "future";
    a.coil_model_error = "none";
    a.lockstep = true;
    a.duration_s = *duration;
    const LevitationSimConfig ca = ConfigFromOptions(rig, a, 1);
    const LevitationResult ra =
        RunSimulated(rig, ca, MakeLocalizerFactory(0.0), Scheduler::kLockstep, nullptr, nullptr,
                     /*record_cycle_times=*/true);
    std::vector<double> us;
    us.reserve(ra.cycle_compute_s.size());
    for (double s : ra.cycle_compute_s) us.push_back(s * 1e6);
    std::vector<double> ctrl_us;
    ctrl_us.reserve(ra.control_compute_s.size());
    for (double s : ra.control_compute_s) ctrl_us.push_back(s * 1e6);
    LevitationOptions b;
    b.alongside = "none";
    b.lockstep = true;
    b.duration_s = *duration;
    const LevitationSimConfig cb = ConfigFromOptions(rig, b, 1);
    const LevitationResult rb =
        RunSimulated(rig, cb, MakeLocalizerFactory(0.02), Scheduler::kLockstep);
    const json j = {
        {"cycle_us",
         {{"p50", Percentile(us, 0.5)},
          {"p99", Percentile(us, 0.99)},
          {"max", us.empty() ? 0.0 : *std::max_element(us.begin(), us.end())},
          {"cycles", us.size()}}},
        {"control_us",
         {{"p50", Percentile(ctrl_us, 0.5)},
          {"p99", Percentile(ctrl_us, 0.99)},
          {"max", ctrl_us.empty() ? 0.0 : *std::max_element(ctrl_us.begin(), ctrl_us.end())}}},
        {"estimator", control::ToString(ca.controller.estimator)},
        {"realtime_factor", rb.realtime_factor},
        {"cycle_run_stable", ra.stable},
        {"realtime_run_stable", rb.stable}};
    if (*json_out) {
      std::cout << j.dump(2) << "\n";
    } else {
      fmt::print(
          "control cycle (maglev solve + estimator + LQR + allocate): p50 {:.1f} us, p99 "
          "{:.1f} us over {} cycles\ncontrol alone ({}): p50 {:.1f} us, p99 {:.1f} us\n"
          "lockstep (Optotrak, realistic, circle): {:.1f}x real time\n",
          Percentile(us, 0.5), Percentile(us, 0.99), us.size(),
          control::ToString(ca.controller.estimator), Percentile(ctrl_us, 0.5),
          Percentile(ctrl_us, 0.99), rb.realtime_factor);
    }
  });
}

}  // namespace magloc::app
