// magloc calibrate | error (thesis section 4.2.1, Table 3-5 items 9-13): the array calibration
// from a recording, and the localization error against ground truth.
#include <iostream>
#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/calib/array_fit.h"
#include "magloc/calib/calibration.h"
#include "magloc/calib/calibration_run.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "recording_app.h"

namespace magloc::app {

namespace {

using nlohmann::json;

// ---------------------------------------------------------------------------------------------
struct CalibrateFlags {
  std::string data = "optotrak", in, out, rig, injected, coil_model;
  int block = 10, every = 5;
  bool json = false, no_position = false, no_polynomial = false;
};

std::vector<sensors::RecordedSample> WithTruth(const bus::Recording& rec, const std::string& what) {
  std::vector<sensors::RecordedSample> out;
  for (const auto& s : rec.samples) {
    if (s.has_truth) out.push_back(s);
  }
  if (out.empty()) {
    throw UsageError(what +
                     ": the log has no ground-truth poses (MAGLOC_POSE_OPTOTRAK, "
                     "MAGLOC_POSE_VELMEX or MAGLOC_TRUTH)");
  }
  return out;
}

void CheckDataKind(calib::DataKind kind, const bus::Recording& rec, const std::string& path) {
  if (kind == calib::DataKind::kMaglev && !rec.has_currents()) {
    throw UsageError(path + ": --data maglev needs coil currents in the log (MAGLOC_CURRENTS)");
  }
  if (kind == calib::DataKind::kVelmex && rec.truth_channel == "MAGLOC_POSE_OPTOTRAK") {
    std::cerr << "note: " << path
              << " carries Optotrak truth; treating it as Velmex data as asked\n";
  }
}

void RunCalibrate(const CalibrateFlags& f) {
  calib::DataKind kind;
  try {
    kind = calib::DataKindByName(f.data);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--data: ") + e.what());
  }
  if (f.out.empty()) throw UsageError("--out CAL.yaml is required");
  // Every input is read and checked before the fit, and the output only written when the fit
  // is usable: a failed run leaves an existing --out untouched.
  io::CheckOutputPath(f.out, {f.in, f.rig, f.injected, f.coil_model}, "--out");
  // An identified-coils model replaces the rig's coils: G at the (refitted) sensors from it.
  const bool physical_coils = f.coil_model.empty() || IsCoilsFile(f.coil_model);
  const Rig rig = WithCoilModel(LoadRigOrDefault(f.rig), f.coil_model);
  bus::Recording rec = LoadLog(f.in, f.json);
  CheckLogForRig(&rec, rig, f.in);
  CheckDataKind(kind, rec, f.in);
  std::unique_ptr<calib::ArrayCalibration> injected;
  if (!f.injected.empty()) {
    injected = std::make_unique<calib::ArrayCalibration>(LoadCal(f.injected, rig));
  }
  calib::CalibrationRunConfig cfg;
  cfg.kind = kind;
  cfg.block_frames = f.block;
  cfg.every_blocks = f.every;
  cfg.fit_position = !f.no_position;
  cfg.fit_polynomial = !f.no_polynomial;
  if (const std::string e = cfg.Validate(); !e.empty()) throw UsageError(e);
  // The coil model: the rig's (or identified) coils move their field with the calibrated
  // sensor positions; a measured gain matrix (coil-test --save-model) cannot, and is used as is.
  std::unique_ptr<physics::CoilArrayField> coils;
  calib::CoilModelForFit coil_model;
  if (kind == calib::DataKind::kMaglev) {
    coils = std::make_unique<physics::CoilArrayField>(MakeCoils(rig));
    coil_model.coils = coils.get();
    const Eigen::MatrixXd G = ModelGainMatrix(rig, f.coil_model);
    const physics::CoilArrayField* c = coils.get();
    coil_model.gain = [physical_coils, G, c](const Rig& at) {
      return physical_coils ? physics::GainMatrix(at, *c) : G;
    };
  }
  Progress pfit("calibrate: fitting sensors", rig.num_sensors());
  std::unique_ptr<Progress> pval;
  calib::CalibrationRunProgress progress;
  progress.fit = ProgressFn(&pfit);
  progress.validate = [&](int done, int total) {
    if (!pval) {
      pfit.Finish();
      pval = std::make_unique<Progress>("calibrate: held-out validation", total);
    }
    pval->Update(done);
  };
  calib::CalibrationRunResult run;
  try {
    run = calib::RunCalibration(rig, WithTruth(rec, f.in), cfg, coil_model, f.in, progress);
  } catch (const calib::CalibrationRunFailed& e) {
    throw RunError(std::string(e.what()) + "; calibration not written");
  }
  if (pval) pval->Finish();
  calib::ArrayCalibration& cal = run.calibration;
  cal.description = fmt::format("fit from {} ({} data, {} training frames, {} held out)", f.in,
                                f.data, run.training_frames, run.held_out_frames);
  if (run.unfitted_sensors > 0) {
    std::cerr << fmt::format(
        "warning: {} of {} sensors had no valid readings and are left "
        "uncalibrated\n",
        run.unfitted_sensors, run.reports.size());
  }
  try {
    calib::SaveCalibration(cal, f.out);
  } catch (const std::runtime_error& e) {
    throw RunError(e.what());
  }
  const calib::ErrorSummary& before = run.before;
  const calib::ErrorSummary& after = run.after;
  const double rms_before = run.fit_rms_before_T, rms_after = run.fit_rms_after_T;

  json j{{"before", CalibSummaryJson(before)},
         {"after", CalibSummaryJson(after)},
         {"data", f.data},
         {"in", f.in},
         {"out", f.out},
         {"training_frames", run.training_frames},
         {"held_out_frames", run.held_out_frames},
         {"fit_residual_rms_gauss",
          {{"before", kGaussPerTesla * rms_before}, {"after", kGaussPerTesla * rms_after}}}};
  if (injected) {
    const calib::CalibrationComparison c = calib::CompareCalibrations(*injected, cal);
    const auto pair = [](double injected_v, double residual_v) {
      return json{{"injected", injected_v}, {"residual", residual_v}};
    };
    j["recovered_vs_injected_rms"] = {
        {"rotation_deg",
         pair(c.rotation_injected_rad * 180 / kPi, c.rotation_residual_rad * 180 / kPi)},
        {"position_mm", pair(kMmPerM * c.position_injected_m, kMmPerM * c.position_residual_m)},
        {"gain", pair(c.gain_injected, c.gain_residual)},
        {"offset_gauss",
         pair(kGaussPerTesla * c.offset_injected_T, kGaussPerTesla * c.offset_residual_T)}};
  }
  if (f.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << fmt::format("calibrated {} sensors from {} ({} frames, {} held out) -> {}\n",
                             rig.num_sensors(), f.in, run.training_frames, run.held_out_frames,
                             f.out);
    // A figure over no frame is "-", never 0.
    const auto mm = [](const calib::ErrorSummary& e) {
      return e.position_scored > 0 ? fmt::format("{:9.4f}", kMmPerM * e.mean_position_error_m)
                                   : fmt::format("{:>9}", "-");
    };
    const auto rad = [](const calib::ErrorSummary& e) {
      return e.orientation_scored > 0 ? fmt::format("{:9.5f}", e.mean_orientation_error_rad)
                                      : fmt::format("{:>9}", "-");
    };
    std::cout << fmt::format("                      before      after\n");
    std::cout << fmt::format("position error (mm)  {}  {}\n", mm(before), mm(after));
    std::cout << fmt::format("orientation (rad)    {}  {}\n", rad(before), rad(after));
    std::cout << fmt::format("localized frames     {:>4} of {:<3} {:>4} of {}\n",
                             before.frames - before.failed, before.frames,
                             after.frames - after.failed, after.frames);
    std::cout << fmt::format("fit residual (G)     {:9.5f}  {:9.5f}\n", kGaussPerTesla * rms_before,
                             kGaussPerTesla * rms_after);
    if (j.contains("recovered_vs_injected_rms")) {
      std::cout << "recovered vs injected (rms): " << j["recovered_vs_injected_rms"].dump() << "\n";
    }
  }
}

// ---------------------------------------------------------------------------------------------
struct ErrorFlags {
  std::string data = "optotrak", in, out = "error.csv", rig, calibration, coil_model;
  bool json = false, given = false;
};

void RunErrorReport(const ErrorFlags& f) {
  calib::DataKind kind;
  try {
    kind = calib::DataKindByName(f.data);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--data: ") + e.what());
  }
  io::CheckOutputPath(f.out, {f.in, f.rig, f.calibration, f.coil_model}, "--out");
  Rig rig = LoadRigOrDefault(f.rig);
  bus::Recording rec = LoadLog(f.in, f.json);
  CheckLogForRig(&rec, rig, f.in);
  CheckDataKind(kind, rec, f.in);
  const std::vector<sensors::RecordedSample> all = WithTruth(rec, f.in);
  std::unique_ptr<calib::ArrayCalibration> cal;
  if (!f.calibration.empty()) {
    cal = std::make_unique<calib::ArrayCalibration>(LoadCal(f.calibration, rig));
  }
  Eigen::MatrixXd G;
  if (kind == calib::DataKind::kMaglev) {
    Rig moved = rig;
    if (cal) calib::ApplyCalibration(*cal, &moved);
    G = ModelGainMatrix(moved, f.coil_model);
  }
  Progress p("error", static_cast<long>(all.size()));
  const localize::LocalizerOptions lo =
      CalibrationLocalizer(f.given ? localize::LocalizerKind::kGivenOrientation
                                   : (G.size() > 0 ? localize::LocalizerKind::kMaglev
                                                   : localize::LocalizerKind::kDipole));
  const std::vector<calib::FrameError> errors = calib::LocalizeAndCompare(
      rig, all, cal.get(), G.size() > 0 ? &G : nullptr, lo, [&](int d, int) { p.Update(d); });
  p.Finish();
  const calib::ErrorSummary s = calib::Summarize(errors);
  if (s.frames == s.failed) {
    throw RunError(fmt::format("{}: 0 of {} frames localized; no error to report ({} not written)",
                               f.in, s.frames, f.out));
  }
  // A reference pose that is no pose (non-finite, metres away, a zero direction) is counted,
  // never scored as an error of 0 or of infinity.
  const int converged = s.frames - s.failed;
  const std::string unscored = fmt::format(
      "{} with a reference position that is not finite or farther than {:g} m, {} with a zero "
      "or non-finite reference direction",
      converged - s.position_scored, calib::kMaxReferenceDistance_m,
      converged - s.orientation_scored);
  if (s.position_scored == 0 && s.orientation_scored == 0) {
    throw RunError(
        fmt::format("{}: 0 of {} localized frames scored ({}); no error to report ({} "
                    "not written)",
                    f.in, converged, unscored, f.out));
  }
  try {
    calib::WriteErrorCsv(errors, f.out);
  } catch (const std::runtime_error& e) {
    throw RunError(e.what());
  }
  if (f.json) {
    json j = CalibSummaryJson(s);
    j["in"] = f.in;
    j["out"] = f.out;
    j["data"] = f.data;
    j["calibration"] = f.calibration;
    j["given_orientation"] = f.given;
    std::cout << j.dump(2) << "\n";
  } else {
    const std::string position =
        s.position_scored > 0
            ? fmt::format(
                  "position error {:.4f} mm mean, {:.4f} median, {:.4f} p95, {:.4f} max "
                  "(over {})",
                  kMmPerM * s.mean_position_error_m, kMmPerM * s.median_position_error_m,
                  kMmPerM * s.p95_position_error_m, kMmPerM * s.max_position_error_m,
                  s.position_scored)
            : "position not scored";
    const std::string orientation =
        s.orientation_scored > 0 ? fmt::format("orientation {:.5f} rad (over {})",
                                               s.mean_orientation_error_rad, s.orientation_scored)
                                 : "orientation not scored";
    std::cout << fmt::format("{} of {} frames of {} localized ({}{}{}): {}; {}; {} failed -> {}\n",
                             converged, s.frames, f.in, f.data, cal ? ", calibrated" : ", raw",
                             f.given ? ", given orientation" : "", position, orientation, s.failed,
                             f.out);
    if (s.position_scored < converged || s.orientation_scored < converged) {
      std::cout << fmt::format("not scored: {}\n", unscored);
    }
  }
}

}  // namespace

void RegisterCalibrate(CLI::App& root) {
  auto f = std::make_shared<CalibrateFlags>();
  CLI::App* cmd = root.add_subcommand(
      "calibrate", "Calibrate the sensor array from a recording (section 4.2.1)");
  cmd->add_option("--data", f->data, "velmex | optotrak | maglev")->capture_default_str();
  cmd->add_option("--in", f->in, "LCM log with frames and ground truth")->required();
  cmd->add_option("--out", f->out, "Output calibration (YAML)")->required();
  cmd->add_option("--injected", f->injected,
                  "Compare the fit with these injected errors (LOG.injected.yaml)");
  cmd->add_option("--coil-model", f->coil_model,
                  "maglev data: empirical coil model instead of the physical one");
  cmd->add_option("--block", f->block, "Held-out split: frames per block")
      ->capture_default_str()
      ->check(WholeNumber(1, 1000000));
  cmd->add_option("--every", f->every, "Held-out split: every Nth block is held out")
      ->capture_default_str()
      ->check(WholeNumber(2, 1000000));
  cmd->add_flag("--no-position", f->no_position, "Do not fit sensor position offsets");
  cmd->add_flag("--no-polynomial", f->no_polynomial, "Fit only offset, gain and rotation");
  AddRigOption(cmd, &f->rig);
  AddJsonOption(cmd, &f->json);
  cmd->footer(
      "Example:\n  magloc calibrate --data optotrak --in run.lcmlog --out cal.yaml --json\n"
      "Fits per sensor a rotation and position offset, per axis an offset and a cubic (Ceres LM) "
      "on 80% of\n"
      "the frames; --json prints {\"before\": {...}, \"after\": {...}} on the held-out 20%.");
  cmd->callback([f] { RunCalibrate(*f); });
}

void RegisterError(CLI::App& root) {
  auto f = std::make_shared<ErrorFlags>();
  CLI::App* cmd =
      root.add_subcommand("error", "Localization error against ground truth (Table 3-5 #9-13)");
  cmd->add_option("--data", f->data, "velmex | optotrak | maglev")->capture_default_str();
  cmd->add_option("--in", f->in, "LCM log with frames and ground truth")->required();
  cmd->add_option("--calibration", f->calibration, "Apply this array calibration first");
  cmd->add_option("--coil-model", f->coil_model, "maglev data: empirical coil model");
  cmd->add_option("--out", f->out, "Per-frame errors (CSV)")->capture_default_str();
  cmd->add_flag("--given-orientation", f->given,
                "Position only, orientation from the tracker (Table 4-10)");
  AddRigOption(cmd, &f->rig);
  AddJsonOption(cmd, &f->json);
  cmd->footer(
      "Example:\n  magloc error --data optotrak --in run.lcmlog --calibration cal.yaml --out "
      "error.csv --json");
  cmd->callback([f] { RunErrorReport(*f); });
}

}  // namespace magloc::app
