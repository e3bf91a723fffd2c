// magloc coil-test (thesis section 4.2.2, Tables 4-11 and 4-12, Figure 4-10): the coil test
// simulated on a perturbed plant or analysed from a log; the empirical model and each coil
// identified.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/app/stop_signals.h"
#include "magloc/calib/coil_identification.h"
#include "magloc/calib/coil_test.h"
#include "magloc/core/coil_model_error.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/devices/devices.h"
#include "magloc/hw/hardware_sensor_array.h"
#include "magloc/hw/transport.h"
#include "magloc/runtime/coil_test_drive.h"
#include "magloc/runtime/lcm_devices.h"
#include "magloc/runtime/safe_stop.h"
#include "magloc/sensors/sensor_spec.h"
#include "magloc/sim/in_place_coil_test.h"
#include "recording_app.h"
#include "safe_exit.h"

namespace magloc::app {

namespace {

using nlohmann::json;

// ---------------------------------------------------------------------------------------------
struct CoilTestFlags {
  std::string source, out, rig, save_model, save_coils, coil_model, trace_csv;
  std::vector<std::string> analyze;  ///< One log, or the two runs of a live test.
  int trace_sensor = 6;
  std::string trace_axis = "z";
  double gain_error = 0.03, position_error_mm = 0.5;
  std::string coil_model_error;  ///< Overrides gain/position error when given.
  int frames_per_step = 8;
  std::uint64_t seed = 1;
  bool json = false;
  // The live test (--source serial:PATH|usb).
  std::string run;  ///< without | with (the magnet)
  std::string lcm_url = kDefaultLcmUrl;
  double settle_ms = 30.0, max_A = 0.8, step_A = 0.1, current_tolerance_A = 0.05;
  bool no_current_check = false;
};

/// The live test: one run (without or with the magnet) on the rig, recorded to --out. The
/// coils are driven over the bus (MAGLOC_CURRENTS to the amplifier bridge), the frames come
/// from the board, the magnet's pose from the Optotrak bridge (MAGLOC_POSE_OPTOTRAK).
void RunCoilTestOnRig(const CoilTestFlags& f, const Rig& rig,
                      const std::vector<std::string>& inputs) {
  if (f.run != "without" && f.run != "with") {
    throw UsageError(
        "--run: a live coil test is two runs, each its own log: --run without (the magnet out "
        "of the rig), then --run with (the magnet held still where the Optotrak sees it); "
        "analyse both with --analyze WITHOUT.lcmlog --analyze WITH.lcmlog");
  }
  runtime::CoilTestDriveConfig cfg;
  cfg.max_A = f.max_A;
  cfg.step_A = f.step_A;
  cfg.frames_per_step = f.frames_per_step;
  cfg.settle_s = 1e-3 * f.settle_ms;
  cfg.with_magnet = f.run == "with";
  cfg.current_tolerance_A = f.current_tolerance_A;
  cfg.resend_s = 0.01;  // the bridge's watchdog (50 ms) sees a command every 10 ms or so
  if (const std::string e = cfg.Validate(); !e.empty()) throw UsageError(e);
  // The driver would clip a current beyond a coil's limit, and the log would then carry a
  // current that never flowed.
  for (std::size_t i = 0; i < rig.coils.size(); ++i) {
    if (cfg.max_A > rig.coils[i].current_limit_A) {
      throw UsageError(fmt::format("--max-A: {:g} A is beyond coil {}'s limit of {:g} A", cfg.max_A,
                                   i, rig.coils[i].current_limit_A));
    }
  }
  std::string error;
  std::unique_ptr<hw::Transport> transport = hw::MakeTransport(f.source, &error);
  if (!transport) throw UsageError("--source " + f.source + ": " + error);
  hw::HardwareSensorArray array(std::move(transport), hw::HardwareArrayOptionsFor("hmc5983"));
  if (!array.Connect(&error)) throw RunError("--source " + f.source + ": " + error);
  if (array.num_sensors() != rig.num_sensors()) {
    throw RunError(fmt::format("--source {}: the board has {} sensors, the rig {}", f.source,
                               array.num_sensors(), rig.num_sensors()));
  }
  std::unique_ptr<runtime::LcmCoilDriver> coils;
  std::unique_ptr<runtime::LcmTracker> tracker;
  std::unique_ptr<runtime::LcmCurrentMonitor> monitor;
  try {
    coils = std::make_unique<runtime::LcmCoilDriver>(f.lcm_url, rig);
    if (cfg.with_magnet) tracker = std::make_unique<runtime::LcmTracker>(f.lcm_url);
    if (!f.no_current_check) {
      monitor = std::make_unique<runtime::LcmCurrentMonitor>(f.lcm_url, rig.num_coils());
      monitor->set_max_abs_A(MeasuredCurrentLimit(rig));
    }
  } catch (const bus::BusError& e) {
    throw RunError(std::string("--lcm: ") + e.what());
  }
  io::AtomicOutput out_file(f.out, inputs, "--out");
  devices::WallClock clock;
  StopSignals signals;  // Ctrl-C: zero currents, and what was recorded is kept
  const int total =
      static_cast<int>(calib::CoilTestSequence(rig.num_coils(), cfg.max_A, cfg.step_A).size());
  if (!f.json) {
    fmt::print(stderr,
               "coil-test: the run {} the magnet, {} steps: coils on {} (MAGLOC_CURRENTS), "
               "sensors {}{}{}; Ctrl-C stops (zero currents, the log kept)\n",
               f.run, total, f.lcm_url, f.source,
               monitor ? ", the flowing currents checked on MAGLOC_CURRENTS_MEASURED" : "",
               cfg.with_magnet ? ", the magnet's pose from MAGLOC_POSE_OPTOTRAK" : "");
  }
  // Every way out ramps the coils to zero and reads it back (runtime/safe_stop.h); the
  // bridge is armed first (a command of all zeros).
  runtime::SafeStopOptions stop_options = SafeStopDefaults();
  if (monitor) {
    runtime::LcmCurrentMonitor* m = monitor.get();
    stop_options.newest_sample_utime = [m] { return m->newest_utime(); };
  }
  runtime::SafeStopDriver guarded(coils.get(), monitor.get(), &clock, stop_options);
  for (int k = 0; k < 16; ++k) {
    guarded.Command(control::CoilVector::Zero(rig.num_coils()), clock.NowMicros());
    clock.SleepUntilMicros(clock.NowMicros() + 1250);
  }
  Progress p("coil-test: stepping the coils", total);
  runtime::CoilTestDriveResult r =
      runtime::DriveCoilTest(rig.num_coils(), &guarded, &array, tracker.get(), monitor.get(),
                             &clock, cfg, &StopSignals::Flag(), [&p](int d, int) { p.Update(d); });
  p.Finish();
  const runtime::SafeStopResult& zero = guarded.Stop();
  if (!f.json) fmt::print(stderr, "coil-test: {}\n", zero.message);
  if (zero.monitored && !zero.confirmed_zero) {
    r.completed = false;
    r.stopped_why += (r.stopped_why.empty() ? "" : "; ") + zero.message;
  }
  if (r.samples.empty()) {
    throw RunError(fmt::format("coil-test: {}; nothing recorded, {} untouched",
                               r.stopped_why.empty() ? "no frame" : r.stopped_why, f.out));
  }
  {
    bus::LogWriter writer(out_file.temp_path());
    bus::WriteSamples(r.samples, "coil-test " + f.source, "optotrak", &writer);
    writer.Close();
  }
  out_file.Commit();
  if (f.json) {
    std::cout << json{{"out", f.out},
                      {"run", f.run},
                      {"completed", r.completed},
                      {"stopped", r.stopped_why},
                      {"steps", r.steps_done},
                      {"steps_total", r.steps_total},
                      {"frames", r.samples.size()},
                      {"frames_settling", r.frames_settling},
                      {"sensor_faults", r.sensor_faults},
                      {"safe_stop", SafeStopJson(zero)},
                      {"current_check",
                       monitor ? json{{"frames_off_current", r.frames_off_current},
                                      {"worst_current_error_A", r.worst_current_error_A},
                                      {"tolerance_A", cfg.current_tolerance_A}}
                               : json(nullptr)},
                      {"link", hw::LinkFiguresJson(array)}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << fmt::format(
        "recorded the run {} the magnet to {}: {} of {} steps, {} frames ({} dropped while the "
        "currents settled, {} sensor faults{})\n",
        f.run, f.out, r.steps_done, r.steps_total, r.samples.size(), r.frames_settling,
        r.sensor_faults,
        monitor ? fmt::format(", {} off the step's currents; taken within {:.4f} A of them",
                              r.frames_off_current, r.worst_current_error_A)
                : std::string(", currents not checked"));
  }
  if (!r.completed) {
    throw RunError(fmt::format("coil-test: {} at step {} of {}; the {} frames recorded are in {}",
                               r.stopped_why, r.steps_done + 1, r.steps_total, r.samples.size(),
                               f.out));
  }
  if (!f.json) {
    std::cout << (cfg.with_magnet
                      ? "analyse both runs: magloc coil-test --analyze WITHOUT.lcmlog --analyze "
                        "WITH.lcmlog\n"
                      : "next: the magnet held where the Optotrak sees it, --run with\n");
  }
}

json RelJson(const calib::RelativeError& r) {
  return {{"x", r.per_axis(0)},
          {"y", r.per_axis(1)},
          {"z", r.per_axis(2)},
          {"overall", r.overall},
          {"coil_part_overall", r.coil_part_overall},
          {"samples", r.samples}};
}
json LocJson(const calib::LocalizationDuringTest& l) {
  return {{"steps", l.steps},
          {"failed", l.failed},
          {"rejected", l.rejected},
          {"mean_estimate_mm",
           {kMmPerM * l.mean_estimate_m(0), kMmPerM * l.mean_estimate_m(1),
            kMmPerM * l.mean_estimate_m(2)}},
          {"truth_mm", {kMmPerM * l.truth_m(0), kMmPerM * l.truth_m(1), kMmPerM * l.truth_m(2)}},
          {"mean_position_error_mm", kMmPerM * l.mean_position_error_m},
          {"median_position_error_mm", kMmPerM * l.median_position_error_m}};
}

void PrintAnalysis(const calib::CoilTestAnalysis& A, json* j, double true_err_phys,
                   double true_err_emp) {
  (*j)["steps"] = {{"without_magnet", A.num_steps_without}, {"with_magnet", A.num_steps_with}};
  (*j)["relative_error"] = {{"physical",
                             {{"without_magnet", RelJson(A.physical_without)},
                              {"with_magnet", RelJson(A.physical_with)}}},
                            {"empirical",
                             {{"without_magnet", RelJson(A.empirical_without)},
                              {"with_magnet", RelJson(A.empirical_with)}}}};
  (*j)["localization"] = {{"physical", LocJson(A.localize_physical)},
                          {"empirical", LocJson(A.localize_empirical)}};
  (*j)["limits"] = {
      {"frame_noise_gauss", kGaussPerTesla * A.frame_noise_T},
      {"predicted_gain_sigma_gauss_per_A", kGaussPerTesla * A.predicted_gain_sigma_TpA},
      {"saturated_fraction_single_steps", A.saturated_fraction},
      {"fallback_entries", A.fallback_entries}};
  if (true_err_phys >= 0) {
    (*j)["gain_matrix_error_vs_truth"] = {{"physical", true_err_phys}, {"empirical", true_err_emp}};
  }
}

void PrintAnalysisText(const calib::CoilTestAnalysis& A, double true_err_phys,
                       double true_err_emp) {
  std::cout
      << "Relative error of coil models on the pair steps (Table 4-11), sum|meas-exp|/sum|meas|:\n";
  std::cout << "                        without magnet (x / y / z / all)           with magnet (x "
               "/ y / z / all)\n";
  auto row = [](const char* name, const calib::RelativeError& a, const calib::RelativeError& b) {
    std::cout << fmt::format("{:<22}  {:.2e} {:.2e} {:.2e} {:.2e}   {:.2e} {:.2e} {:.2e} {:.2e}\n",
                             name, a.per_axis(0), a.per_axis(1), a.per_axis(2), a.overall,
                             b.per_axis(0), b.per_axis(1), b.per_axis(2), b.overall);
  };
  row("physical model", A.physical_without, A.physical_with);
  row("empirical model", A.empirical_without, A.empirical_with);
  std::cout << fmt::format(
      "(over {} axis readings of {} steps without the magnet, {} of {} steps "
      "with it)\n",
      A.physical_without.samples, A.num_steps_without, A.physical_with.samples, A.num_steps_with);
  std::cout << fmt::format(
      "relative to the coil field alone: physical {:.2e}, empirical {:.2e} (target 1e-4)\n",
      A.physical_without.coil_part_overall, A.empirical_without.coil_part_overall);
  if (true_err_phys >= 0) {
    std::cout << fmt::format(
        "gain matrix vs the simulated truth (sum|dG|/sum|G|, unsaturated entries): physical "
        "{:.2e}, empirical {:.2e}\n",
        true_err_phys, true_err_emp);
  }
  std::cout << fmt::format(
      "limits: frame noise {:.2e} G rms, predicted gain sigma {:.2e} G/A, {:.1f}% of single-step "
      "axis readings saturated, {} entries fell back to the model\n",
      kGaussPerTesla * A.frame_noise_T, kGaussPerTesla * A.predicted_gain_sigma_TpA,
      100 * A.saturated_fraction, A.fallback_entries);
  std::cout
      << "Average estimate of magnet position during the pair steps (Table 4-12), the runtime's "
         "maglev localizer:\n";
  auto loc = [](const char* name, const calib::LocalizationDuringTest& l) {
    std::cout << fmt::format(
        "{:<16} estimate ({:8.3f}, {:8.3f}, {:8.3f}) mm  truth ({:.3f}, {:.3f}, {:.3f}) mm  "
        "mean error {:.3f} mm, median {:.3f} mm, {} of {} failed, {} outside "
        "the localizer's gates\n",
        name, kMmPerM * l.mean_estimate_m(0), kMmPerM * l.mean_estimate_m(1),
        kMmPerM * l.mean_estimate_m(2), kMmPerM * l.truth_m(0), kMmPerM * l.truth_m(1),
        kMmPerM * l.truth_m(2), kMmPerM * l.mean_position_error_m,
        kMmPerM * l.median_position_error_m, l.failed, l.steps, l.rejected);
  };
  loc("physical model", A.localize_physical);
  loc("empirical model", A.localize_empirical);
}

// An analysis whose empirical model rests on no reading, or that its own validation (the pair
// steps without the magnet) finds absurd, is a failed run: nothing is printed as a figure and
// no model is written. Readings that saturate (currents far above the test's) or a log cut
// before the pair steps give the first; a corrupted log the second.
constexpr double kMaxEmpiricalRelativeError = 0.5;

void RefuseUnusableAnalysis(const calib::CoilTestAnalysis& A, const std::string& log) {
  const auto entries = static_cast<int>(A.empirical_G.size());
  if (entries == 0 || A.fallback_entries >= entries) {
    throw RunError(fmt::format(
        "{}: the empirical coil model rests on 0 readings (every one of its {} entries fell back "
        "to the model: no unsaturated single step without the magnet); no model written",
        log, entries));
  }
  if (A.empirical_without.samples == 0) {
    throw RunError(fmt::format(
        "{}: the empirical coil model cannot be validated: 0 axis readings of pair steps without "
        "the magnet ({} steps without it); no model written",
        log, A.num_steps_without));
  }
  if (!(A.empirical_without.overall <= kMaxEmpiricalRelativeError)) {
    throw RunError(fmt::format(
        "{}: the empirical coil model's relative error on the pair steps without the magnet is "
        "{:.0f} % (over {} axis readings; above {:.0f} %, the readings are not a coil test); no "
        "model written",
        log, 100 * A.empirical_without.overall, A.empirical_without.samples,
        100 * kMaxEmpiricalRelativeError));
  }
}

void RunCoilTest(const CoilTestFlags& f) {
  std::vector<std::string> inputs = f.analyze;
  inputs.push_back(f.coil_model);
  inputs.push_back(f.rig);
  if (!f.save_model.empty()) io::CheckOutputPath(f.save_model, inputs, "--save-model");
  if (!f.trace_csv.empty()) io::CheckOutputPath(f.trace_csv, inputs, "--trace-csv");
  if (!f.out.empty()) io::CheckOutputPath(f.out, inputs, "--out");
  const Rig rig = LoadRigOrDefault(f.rig);
  const bool trace_axis_ok = f.trace_axis == "x" || f.trace_axis == "y" || f.trace_axis == "z";
  if (!f.trace_csv.empty() &&
      (!trace_axis_ok || f.trace_sensor < 0 || f.trace_sensor >= rig.num_sensors())) {
    throw UsageError("--trace-sensor/--trace-axis: expected a sensor index of the rig, x, y or z");
  }
  std::vector<std::string> logs = f.analyze;
  double true_err_phys = -1, true_err_emp = -1;
  Eigen::MatrixXd true_G;
  std::vector<CoilSpec> true_coils;
  const Eigen::MatrixXd model_G = ModelGainMatrix(rig, f.coil_model);
  if (f.analyze.empty()) {
    if (f.source.empty())
      throw UsageError("give --source sim|serial:PATH|usb with --out LOG, or --analyze LOG");
    if (f.out.empty()) throw UsageError("--out LOG is required with --source");
    if (f.source.rfind("serial:", 0) == 0 || f.source.rfind("usb", 0) == 0) {
      RunCoilTestOnRig(f, rig, inputs);
      return;
    }
    if (f.source != "sim") {
      throw UsageError("--source: expected sim, serial:PATH or usb[:BUS.ADDR], got '" + f.source +
                       "'");
    }
    if (!f.run.empty()) throw UsageError("--run: only with --source serial:PATH or usb");
    sim::BoardCoilTestConfig cfg;
    cfg.frames_per_step = f.frames_per_step;
    cfg.seed = f.seed;
    if (!f.coil_model_error.empty()) {
      try {
        cfg.coil_error = ParseCoilModelError(f.coil_model_error);
      } catch (const std::invalid_argument& e) {
        throw UsageError(e.what());
      }
    } else {
      cfg.coil_error.label = "gain/position";
      cfg.coil_error.gain_sigma = f.gain_error;
      cfg.coil_error.centre_sigma_m = f.position_error_mm * kMPerMm;
    }
    if (const std::string e = cfg.Validate(); !e.empty()) throw UsageError(e);
    io::AtomicOutput out_file(f.out, inputs, "--out");
    bus::LogWriter writer(out_file.temp_path());
    Progress p("coil-test: simulating", 2 * 2 * 17 * rig.num_coils());
    sim::BoardCoilTestRun run =
        sim::SimulateBoardCoilTest(rig, cfg, [&](int d, int) { p.Update(d); });
    p.Finish();
    bus::WriteSamples(run.samples, "sim coil-test", "optotrak", &writer);
    const std::size_t frames = run.samples.size();
    writer.Close();
    out_file.Commit();
    true_G = std::move(run.plant_G);
    true_coils = std::move(run.plant_coils);
    if (!f.json)
      std::cout << fmt::format("recorded the coil test ({} frames) to {}\n", frames, f.out);
    logs = {f.out};
  }
  // One log, or the two runs of a live test (the analysis tells them apart by the pose).
  bus::Recording rec;
  for (const std::string& path : logs) {
    bus::Recording one = LoadLog(path, f.json);
    CheckLogForRig(&one, rig, path);
    rec.samples.insert(rec.samples.end(), std::make_move_iterator(one.samples.begin()),
                       std::make_move_iterator(one.samples.end()));
  }
  std::string log = logs.front();
  for (std::size_t k = 1; k < logs.size(); ++k) log += " + " + logs[k];
  Progress pa("coil-test: analysing", 3);
  calib::CoilTestAnalysis A;
  try {
    // The board's sensor (and the simulated test's): the HMC5983.
    A = calib::AnalyzeCoilTest(rig, rec.samples, model_G, sensors::Hmc5983Gain7(),
                               [&](int d, int) { pa.Update(d); });
  } catch (const std::invalid_argument& e) {
    throw RunError(log + ": " + e.what());
  }
  pa.Finish();
  RefuseUnusableAnalysis(A, log);
  if (true_G.size() > 0) {
    true_err_phys = calib::GainMatrixRelativeError(model_G, true_G);
    true_err_emp = calib::GainMatrixRelativeError(A.empirical_G, true_G);
  }
  if (!f.save_model.empty()) {
    calib::SaveCoilModel(A.empirical_G, A.baseline_T, "empirical coil model from " + log,
                         f.save_model);
  }
  // Each coil's gain, centre and tilt from the same data (a physical model of the real coils).
  json ident;
  if (!f.save_coils.empty() || !true_coils.empty()) {
    const calib::CoilIdentification id = calib::IdentifyCoils(WithCoilModel(rig, f.coil_model), A);
    if (!f.save_coils.empty()) {
      try {
        calib::SaveIdentifiedCoils(id, "identified from the coil test " + log, f.save_coils);
      } catch (const std::runtime_error& e) {
        throw RunError(e.what());
      }
    }
    double sg = 0, sc = 0, st = 0;
    for (const auto& c : id.coils) {
      sg += c.sigma(calib::kGain) * c.sigma(calib::kGain);
      sc += c.sigma.segment<3>(calib::kCentreX_mm).squaredNorm();
      st += c.sigma.segment<2>(calib::kTilt1_mrad).squaredNorm();
    }
    const double n = std::max<double>(1.0, static_cast<double>(id.coils.size()));
    ident = {{"failed", id.failed},
             {"predicted_sigma_rms",
              {{"gain", std::sqrt(sg / n)},
               {"centre_mm", std::sqrt(sc / n)},
               {"tilt_mrad", std::sqrt(st / n)}}}};
    if (!true_coils.empty()) {
      const Rig idr = [&] {
        Rig r = rig;
        r.coils = id.Specs();
        return r;
      }();
      const calib::CoilParameterError e = calib::CompareCoils(id, true_coils);
      const calib::CoilParameterError e0 = calib::CompareCoils(rig.coils, true_coils);
      const auto js = [](const calib::CoilParameterError& x) {
        return json{{"gain_rms", x.gain_rms},
                    {"gain_max", x.gain_max},
                    {"centre_rms_mm", kMmPerM * x.centre_rms_m},
                    {"centre_max_mm", kMmPerM * x.centre_max_m},
                    {"tilt_rms_deg", x.tilt_rms_rad * 180 / kPi},
                    {"tilt_max_deg", x.tilt_max_rad * 180 / kPi}};
      };
      ident["error_vs_truth"] = {{"identified", js(e)},
                                 {"nominal", js(e0)},
                                 {"within_3_sigma", e.within_3_sigma},
                                 {"coils", e.coils}};
      ident["gain_matrix_error_vs_truth"] =
          calib::GainMatrixRelativeError(physics::GainMatrix(idr, MakeCoils(idr)), true_G);
    }
  }
  if (!f.trace_csv.empty()) {
    const int axis = f.trace_axis == "x"   ? 0
                     : f.trace_axis == "y" ? 1
                     : f.trace_axis == "z" ? 2
                                           : -1;
    if (axis < 0 || f.trace_sensor < 0 || f.trace_sensor >= rig.num_sensors()) {
      throw UsageError(
          "--trace-sensor/--trace-axis: expected a sensor index of the rig and x, y or z");
    }
    const int col = 3 * f.trace_sensor + axis;
    io::AtomicOutput trace(f.trace_csv, inputs, "--trace-csv");
    std::FILE* out = trace.file();
    std::fprintf(out,
                 "step,magnet,kind,coil_a,current_a_A,valid,measured_gauss,physical_gauss,"
                 "empirical_gauss\n");
    for (int k = 0; k < A.trace_measured.rows(); ++k) {
      const Eigen::VectorXd& I = A.trace_currents[static_cast<std::size_t>(k)];
      int nz = 0, first = -1;
      for (int c = 0; c < I.size(); ++c) {
        if (I(c) != 0.0) {
          ++nz;
          if (first < 0) first = c;
        }
      }
      std::fprintf(out, "%d,%d,%s,%d,%.3f,%d,%.6g,%.6g,%.6g\n", k,
                   A.trace_magnet[static_cast<std::size_t>(k)] ? 1 : 0, nz == 2 ? "pair" : "single",
                   first, first >= 0 ? I(first) : 0.0, A.trace_valid(k, col),
                   kGaussPerTesla * A.trace_measured(k, col),
                   kGaussPerTesla * A.trace_physical(k, col),
                   kGaussPerTesla * A.trace_empirical(k, col));
    }
    trace.Commit();
  }
  if (f.json) {
    json j{{"log", log}};
    PrintAnalysis(A, &j, true_err_phys, true_err_emp);
    if (!f.save_model.empty()) j["saved_model"] = f.save_model;
    if (!ident.is_null()) j["coil_identification"] = ident;
    if (!f.save_coils.empty()) j["saved_coils"] = f.save_coils;
    std::cout << j.dump(2) << "\n";
  } else {
    PrintAnalysisText(A, true_err_phys, true_err_emp);
    if (!f.save_model.empty())
      std::cout << "empirical coil model saved to " << f.save_model << "\n";
    if (!ident.is_null())
      std::cout << "coil identification (gain, centre, tilt per coil): " << ident.dump() << "\n";
    if (!f.save_coils.empty()) std::cout << "identified coils saved to " << f.save_coils << "\n";
  }
}

}  // namespace

void RegisterCoilTest(CLI::App& root) {
  auto f = std::make_shared<CoilTestFlags>();
  CLI::App* cmd =
      root.add_subcommand("coil-test", "Coil calibration test (section 4.2.2, Tables 4-11/4-12)");
  cmd->add_option("--source", f->source,
                  "sim (a perturbed plant), or the rig: serial:PATH | usb[:BUS.ADDR] (the board; "
                  "the coils driven over --lcm, one --run per log)");
  cmd->add_option("--out", f->out, "Record the test to this LCM log");
  cmd->add_option("--analyze", f->analyze,
                  "Analyse a recorded coil test (give it twice for a live test's two runs)");
  cmd->add_option("--run", f->run,
                  "serial/usb: without (the magnet out of the rig) or with (held still where "
                  "the Optotrak sees it)")
      ->check(CLI::IsMember({"without", "with"}));
  AddLcmOption(cmd, &f->lcm_url)
      ->description(
          "serial/usb: LCM URL of the amplifier bridge (MAGLOC_CURRENTS) and the "
          "Optotrak bridge (MAGLOC_POSE_OPTOTRAK)");
  cmd->add_option("--settle-ms", f->settle_ms,
                  "serial/usb: frames sampled sooner than this after a step are dropped (ms)")
      ->capture_default_str()
      ->check(NonNegativeNumber(10000.0));
  cmd->add_option("--current-tolerance-A", f->current_tolerance_A,
                  "serial/usb: a frame is taken once MAGLOC_CURRENTS_MEASURED at its time is the "
                  "step's to within this (A, every coil)")
      ->capture_default_str()
      ->check(PositiveNumber(10.0));
  cmd->add_flag("--no-current-check", f->no_current_check,
                "serial/usb: an amplifier bridge that publishes no MAGLOC_CURRENTS_MEASURED (the "
                "frames are then taken on --settle-ms alone)");
  cmd->add_option("--max-A", f->max_A, "serial/usb: each coil from -max to +max (A)")
      ->capture_default_str()
      ->check(PositiveNumber(10.0));
  cmd->add_option("--step-A", f->step_A, "serial/usb: in steps of (A)")
      ->capture_default_str()
      ->check(PositiveNumber(10.0));
  cmd->add_option("--gain-error", f->gain_error, "sim: coil gain error, 1 sigma (fraction)")
      ->capture_default_str()
      ->check(NonNegativeNumber(1.0));
  cmd->add_option("--coil-model-error", f->coil_model_error,
                  "sim: the coils' errors as in sim levitate (none | realistic | FRACTION); "
                  "overrides --gain-error/--position-error-mm");
  cmd->add_option("--position-error-mm", f->position_error_mm,
                  "sim: coil position error, 1 sigma per axis (mm)")
      ->capture_default_str()
      ->check(NonNegativeNumber(100.0));
  cmd->add_option("--frames-per-step", f->frames_per_step, "Frames recorded after each step")
      ->capture_default_str()
      ->check(WholeNumber(1, 1000));
  cmd->add_option("--save-model", f->save_model, "Save the empirical coil model (YAML)");
  cmd->add_option(
      "--save-coils", f->save_coils,
      "Identify each coil's gain, centre and tilt (Ceres, with covariances) and save them "
      "(YAML; --coil-model of sim levitate, calibrate, localize)");
  cmd->add_option("--coil-model", f->coil_model, "Use this coil model as the 'physical' one");
  cmd->add_option("--trace-csv", f->trace_csv,
                  "Write measured/expected per step of one axis (Figure 4-10)");
  cmd->add_option("--trace-sensor", f->trace_sensor, "Sensor of --trace-csv")
      ->capture_default_str()
      ->check(WholeNumber(0, 100000));
  cmd->add_option("--trace-axis", f->trace_axis, "Axis of --trace-csv: x, y or z")
      ->capture_default_str();
  AddRigOption(cmd, &f->rig);
  AddSeedOption(cmd, &f->seed);
  AddJsonOption(cmd, &f->json);
  cmd->footer(
      "Example:\n  magloc coil-test --source sim --out coil.lcmlog\n  magloc coil-test --analyze "
      "coil.lcmlog "
      "--save-model coils.yaml --json\n"
      "Steps each coil -0.8..+0.8 A by 0.1 A, then adjacent pairs, without and with the magnet.\n"
      "On the rig (the amplifier bridge on the bus; rehearsed on the virtual board):\n"
      "  magloc virtual-board --link /tmp/due --plant --plant-magnet absent &\n"
      "  magloc coil-test --source serial:/tmp/due --run without --out without.lcmlog\n"
      "  magloc virtual-board --link /tmp/due --plant --plant-magnet held &\n"
      "  magloc coil-test --source serial:/tmp/due --run with --out with.lcmlog\n"
      "  magloc coil-test --analyze without.lcmlog --analyze with.lcmlog --save-model g.yaml");
  cmd->callback([f] {
    if (!f->analyze.empty() && !f->source.empty())
      throw UsageError("give either --source or --analyze, not both");
    RunCoilTest(*f);
  });
}

}  // namespace magloc::app
