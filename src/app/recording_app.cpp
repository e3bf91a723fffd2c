#include "recording_app.h"

#include <algorithm>
#include <iostream>

#include <fmt/format.h>

#include "magloc/bus/log_checks.h"
#include "magloc/calib/coil_identification.h"
#include "magloc/calib/coil_test.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::app {

using nlohmann::json;

using nlohmann::json;

physics::CoilArrayField MakeCoils(const Rig& rig) {
  try {
    return physics::MakeCoilArray(rig, physics::CoilModelKind::kTable);
  } catch (const std::exception&) {
    return physics::MakeCoilArray(rig, physics::CoilModelKind::kExact);
  }
}

bool IsCoilsFile(const std::string& path) {
  return !path.empty() && calib::IsIdentifiedCoilsFile(path);
}

// The rig with the coils of an identified-coils file (coil-test --save-coils), or as it is.
Rig WithCoilModel(const Rig& rig, const std::string& coil_model_path) {
  if (!IsCoilsFile(coil_model_path)) return rig;
  Rig out = rig;
  try {
    out.coils = calib::LoadIdentifiedCoils(coil_model_path, rig);
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
  return out;
}

Eigen::MatrixXd ModelGainMatrix(const Rig& rig_in, const std::string& coil_model_path) {
  if (IsCoilsFile(coil_model_path)) {
    const Rig rig = WithCoilModel(rig_in, coil_model_path);
    return physics::GainMatrix(rig, MakeCoils(rig));
  }
  const Rig& rig = rig_in;
  if (!coil_model_path.empty()) {
    Eigen::MatrixXd G;
    try {
      G = calib::LoadCoilModel(coil_model_path);
    } catch (const std::runtime_error& e) {
      throw UsageError(e.what());
    }
    if (G.rows() != rig.num_axes() || G.cols() != rig.num_coils()) {
      throw UsageError(fmt::format("{}: coil model is {}x{}, the rig needs {}x{}", coil_model_path,
                                   G.rows(), G.cols(), rig.num_axes(), rig.num_coils()));
    }
    return G;
  }
  return physics::GainMatrix(rig, MakeCoils(rig));
}

// Every log a command reads comes through here: a regular file (not a directory or a stream),
// read with the libraries' own stderr lines kept out of the terminal (--verbose shows them),
// and holding frames. A bad log is a bad input file: exit 2.
// `tap` (optional) sees every event of the same pass (bus::LoadRecording).
bus::Recording LoadLog(const std::string& path, bool quiet, const bus::EventTap& tap) {
  io::CheckRegularFile(path);
  bus::Recording rec;
  try {
    const io::QuietStderr quiet_library(io::Verbose());
    bus::LogReader reader(path);
    rec = bus::LoadRecording(&reader, tap);
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
  const std::string why = rec.report.Describe();
  (void)quiet;  // the warning goes to stderr, so --json output on stdout stays clean
  if (!why.empty()) std::cerr << "warning: " << why << " - using the valid part\n";
  if (rec.samples.empty()) {
    throw UsageError(path + ": no sensor frames in the log" +
                     (why.empty() ? "" : " (" + why + ")"));
  }
  return rec;
}

// The log's frames and currents must have the rig's sizes; reference poses and currents must
// be finite (samples with a non-finite one lose it, and the count is reported).
void CheckLogForRig(bus::Recording* rec, const Rig& rig, const std::string& path) {
  const std::string why = bus::CheckFrameSizes(*rec, rig.num_axes(), rig.num_coils());
  if (!why.empty()) {
    throw UsageError(fmt::format("{}: {} (rig {})", path, why,
                                 rig.source_path.empty() ? rig.name : rig.source_path));
  }
  const bus::NonFiniteCounts bad = bus::CountNonFinite(*rec);
  if (bad.truth + bad.currents == 0) return;
  for (sensors::RecordedSample& s : rec->samples) {
    if (s.has_truth && !(s.truth.position_m.allFinite() && s.truth.direction.allFinite())) {
      s.has_truth = false;
    }
    if (s.currents_A.size() > 0 && !s.currents_A.allFinite()) s.currents_A.resize(0);
  }
  std::cerr << fmt::format(
      "warning: {}: {} frame(s) with a non-finite reference pose and {} with "
      "non-finite currents; those values are ignored\n",
      path, bad.truth, bad.currents);
}

calib::ArrayCalibration LoadCal(const std::string& path) {
  try {
    return calib::LoadCalibration(path);
  } catch (const std::runtime_error& e) {
    throw UsageError(e.what());
  }
}

// A calibration for `rig`: one entry per sensor of the rig.
calib::ArrayCalibration LoadCal(const std::string& path, const Rig& rig) {
  calib::ArrayCalibration cal = LoadCal(path);
  if (cal.num_sensors() != rig.num_sensors()) {
    throw UsageError(fmt::format(
        "{}: sensors: the calibration has {} sensors, the rig {} has {}", path, cal.num_sensors(),
        rig.source_path.empty() ? rig.name : rig.source_path, rig.num_sensors()));
  }
  return cal;
}

json ReportJson(const bus::LogReadReport& r) {
  return {{"complete", r.complete},
          {"bytes_read", r.bytes_read},
          {"file_size", r.file_size},
          {"events_read", r.events_read},
          {"events_skipped", r.events_skipped},
          {"decode_failures", r.decode_failures},
          {"message", r.Describe()}};
}

// Figures are over the converged frames whose reference pose can be scored (`converged` and
// `position_scored` / `orientation_scored` say how many); with none they are null, never a 0
// computed over nothing.
json SummaryJson(const calib::ErrorSummary& s) {
  const bool pos = s.frames - s.failed > 0 && s.position_scored > 0;
  const bool dir = s.frames - s.failed > 0 && s.orientation_scored > 0;
  const auto mm = [pos](double v_m) { return pos ? json(kMmPerM * v_m) : json(nullptr); };
  return {{"frames", s.frames},
          {"failed", s.failed},
          {"converged", std::max(0, s.frames - s.failed)},
          {"position_scored", s.position_scored},
          {"orientation_scored", s.orientation_scored},
          {"position_error_mm", mm(s.mean_position_error_m)},
          {"median_position_error_mm", mm(s.median_position_error_m)},
          {"p95_position_error_mm", mm(s.p95_position_error_m)},
          {"max_position_error_mm", mm(s.max_position_error_m)},
          {"orientation_error_rad", dir ? json(s.mean_orientation_error_rad) : json(nullptr)}};
}

// calibrate / error: the summary plus how many converged fits the runtime's gates would have
// rejected ("rejected", counted in the errors) and used ("accepted").
json CalibSummaryJson(const calib::ErrorSummary& s) {
  json j = SummaryJson(s);
  j["rejected"] = s.rejected;
  j["accepted"] = s.frames - s.failed - s.rejected;
  return j;
}

// The runtime's localizer options (the levitation runs' factory) for calibration data read by
// the HMC5983 (the board's sensor, and the simulated sessions' and coil test's), `kind` picked
// by the caller.
localize::LocalizerOptions CalibrationLocalizer(localize::LocalizerKind kind) {
  return localize::RuntimeLocalizerOptions(kind, sensors::Hmc5983Gain7(), 0.0);
}

std::function<void(int, int)> ProgressFn(Progress* p) {
  return [p](int done, int total) {
    (void)total;
    p->Update(done);
  };
}

}  // namespace magloc::app
