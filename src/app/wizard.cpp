#include "magloc/app/wizard.h"

#include <algorithm>
#include <cctype>

namespace magloc::app::wizard {

bool IsPrompt(Node n) {
  switch (n) {
    case Node::kAskCoilTest:
    case Node::kAskRecord:
    case Node::kAskRecalibrate:
    case Node::kAskCalibrationSource:
    case Node::kAskError:
    case Node::kAskErrorSource:
    case Node::kAskReplay:
    case Node::kAskSimulatedReplay:
    case Node::kAskAlternation:
      return true;
    default:
      return false;
  }
}

std::string Prompt(Node n) {
  switch (n) {
    case Node::kAskCoilTest:
      return "Do you want to run the single-coil calibration test? (y/n)";
    case Node::kAskRecord:
      return "Do you want to record new calibration data? (y/n)";
    case Node::kAskRecalibrate:
      return "Do you want to recalibrate based on the existing raw data? (y/n)";
    case Node::kAskCalibrationSource:
    case Node::kAskErrorSource:
      return "Do you want to use the Velmex data (v), the Optotrak data (o), or the maglev data "
             "(m)?";
    case Node::kAskError:
      return "Do you want to calculate the error and export to error.csv? (y/n)";
    case Node::kAskReplay:
      return "Do you want to see a replay of the calibration data? (y/n)";
    case Node::kAskSimulatedReplay:
      return "Do you show simulated replay data? (y: simulated sensor data; n: real sensor data)";
    case Node::kAskAlternation:
      return "Do you want to run the maglev in alternation mode? (y/n)";
    default:
      return "";
  }
}

std::string Choices(Node n) {
  if (n == Node::kAskCalibrationSource || n == Node::kAskErrorSource) return "vom";
  return IsPrompt(n) ? "yn" : "";
}

std::string Hint(Node n) {
  if (Choices(n) == "vom") {
    return "Please answer v (Velmex), o (Optotrak) or m (maglev).";
  }
  return "Please answer y (yes) or n (no).";
}

std::string Describe(Node n) {
  switch (n) {
    case Node::kRunCoilTest:
      return "Running the single-coil calibration test (section 4.2.2).";
    case Node::kRecordCalibration:
      return "Recording new calibration data with the Optotrak (section 4.2.1).";
    case Node::kCalibrateVelmex:
      return "Calibrating from the Velmex data (section 4.2.1).";
    case Node::kCalibrateOptotrak:
      return "Calibrating from the Optotrak data (section 4.2.1).";
    case Node::kCalibrateMaglev:
      return "Calibrating from the levitation data (section 4.2.1).";
    case Node::kErrorVelmex:
      return "Calculating the error from the Velmex data, exporting to error.csv.";
    case Node::kErrorOptotrak:
      return "Calculating the error from the Optotrak data, exporting to error.csv.";
    case Node::kErrorMaglev:
      return "Calculating the error from the levitation data, exporting to error.csv.";
    case Node::kReplaySimulated:
      return "Replaying the most recent calibration data with simulated sensor readings.";
    case Node::kReplayRecorded:
      return "Replaying the most recent calibration data with the recorded sensor readings.";
    case Node::kAlternation:
      return "Levitating in alternation mode, localizing with the sensor array.";
    case Node::kLevitateCircle:
      return "Levitating along the circular path with the Optotrak, recording the Optotrak and "
             "the sensor array.";
    default:
      return Prompt(n);
  }
}

namespace {
std::string Normalize(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (!std::isspace(static_cast<unsigned char>(c))) {
      out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
    }
  }
  return out;
}
}  // namespace

std::optional<Node> Transition(Node n, const std::string& answer) {
  const std::string a = Normalize(answer);
  const bool yes = a == "y" || a == "yes";
  const bool no = a == "n" || a == "no";
  const bool v = a == "v", o = a == "o", m = a == "m";
  switch (n) {
    case Node::kAskCoilTest:
      if (yes) return Node::kRunCoilTest;
      if (no) return Node::kAskRecord;
      return std::nullopt;
    case Node::kRunCoilTest:
      return Node::kAskRecord;
    case Node::kAskRecord:
      if (yes) return Node::kRecordCalibration;
      if (no) return Node::kAskRecalibrate;
      return std::nullopt;
    case Node::kRecordCalibration:
      return Node::kAskRecalibrate;
    case Node::kAskRecalibrate:
      if (yes) return Node::kAskCalibrationSource;
      if (no) return Node::kAskError;
      return std::nullopt;
    case Node::kAskCalibrationSource:
      if (v) return Node::kCalibrateVelmex;
      if (o) return Node::kCalibrateOptotrak;
      if (m) return Node::kCalibrateMaglev;
      return std::nullopt;
    case Node::kCalibrateVelmex:
      return Node::kErrorVelmex;
    case Node::kCalibrateOptotrak:
      return Node::kErrorOptotrak;
    case Node::kCalibrateMaglev:
      return Node::kErrorMaglev;
    case Node::kAskError:
      if (yes) return Node::kAskErrorSource;
      if (no) return Node::kAskReplay;
      return std::nullopt;
    case Node::kAskErrorSource:
      if (v) return Node::kErrorVelmex;
      if (o) return Node::kErrorOptotrak;
      if (m) return Node::kErrorMaglev;
      return std::nullopt;
    case Node::kErrorVelmex:
    case Node::kErrorOptotrak:
    case Node::kErrorMaglev:
      return Node::kAskReplay;
    case Node::kAskReplay:
      if (yes) return Node::kAskSimulatedReplay;
      if (no) return Node::kAskAlternation;
      return std::nullopt;
    case Node::kAskSimulatedReplay:
      if (yes) return Node::kReplaySimulated;
      if (no) return Node::kReplayRecorded;
      return std::nullopt;
    case Node::kAskAlternation:
      if (yes) return Node::kAlternation;
      if (no) return Node::kLevitateCircle;
      return std::nullopt;
    case Node::kReplaySimulated:
    case Node::kReplayRecorded:
    case Node::kAlternation:
    case Node::kLevitateCircle:
      return std::nullopt;
  }
  return std::nullopt;
}

namespace {
const char* DataName(Node n) {
  switch (n) {
    case Node::kCalibrateVelmex:
    case Node::kErrorVelmex:
      return "velmex";
    case Node::kCalibrateMaglev:
    case Node::kErrorMaglev:
      return "maglev";
    default:
      return "optotrak";
  }
}
}  // namespace

std::vector<std::vector<std::string>> Commands(Node n, const std::string& runs_dir,
                                               const std::string& source, bool quick) {
  const std::string d = runs_dir + "/";
  const std::string data = DataName(n);
  const std::string log = d + "calibration_" + data + ".lcmlog";
  const std::string cal = d + "calibration.yaml";
  switch (n) {
    case Node::kRunCoilTest:
      if (source != "sim") {  // the rig: two runs, each its own log, then both analysed
        return {{"coil-test", "--source", source, "--run", "without", "--out",
                 d + "coil_test_without.lcmlog"},
                {"coil-test", "--source", source, "--run", "with", "--out",
                 d + "coil_test_with.lcmlog"},
                {"coil-test", "--analyze", d + "coil_test_without.lcmlog", "--analyze",
                 d + "coil_test_with.lcmlog", "--save-model", d + "coil_model.yaml"}};
      }
      return {{"coil-test", "--source", source, "--out", d + "coil_test.lcmlog"},
              {"coil-test", "--analyze", d + "coil_test.lcmlog"}};
    case Node::kRecordCalibration: {
      // The wizard records all three kinds of calibration data so that every later choice
      // (v/o/m) has a recording to work from; on hardware only the Optotrak run applies.
      const std::string dur = quick ? "4" : "30";
      std::vector<std::vector<std::string>> cmds = {
          {"record", "--source", source, "--path", "optotrak", "--duration", dur, "--out",
           d + "calibration_optotrak.lcmlog"}};
      if (source == "sim") {
        cmds[0].insert(cmds[0].end(), {"--sensor-errors", "1"});
        cmds.push_back({"record", "--source", "sim", "--path", "velmex", "--sensor-errors", "1",
                        "--duration", dur, "--out", d + "calibration_velmex.lcmlog"});
        cmds.push_back({"record", "--source", "sim", "--path", "maglev", "--sensor-errors", "1",
                        "--duration", dur, "--out", d + "calibration_maglev.lcmlog"});
      }
      return cmds;
    }
    case Node::kCalibrateVelmex:
    case Node::kCalibrateOptotrak:
    case Node::kCalibrateMaglev:
      return {{"calibrate", "--data", data, "--in", log, "--out", cal}};
    case Node::kErrorVelmex:
    case Node::kErrorOptotrak:
    case Node::kErrorMaglev:
      return {{"error", "--data", data, "--in", log, "--calibration", cal, "--out",
               d + "error.csv"}};
    case Node::kReplaySimulated:
      return {{"replay", d + "calibration_optotrak.lcmlog", "--simulated-sensors", "--viewer"}};
    case Node::kReplayRecorded:
      return {{"replay", d + "calibration_optotrak.lcmlog", "--viewer"}};
    case Node::kAlternation:
      // The configuration that holds the HMC5983 on magnetic localization alone (README "What
      // the simulation says"): coil-quiet windows timed from the sensor, the 6th allocation
      // row, 20 mm, the coils identified in place.
      return {{"sim", "levitate", "--localizer", "maglev", "--sensor", "hmc5983", "--alternation",
               "--allocation-rows", "6", "--height-mm", "20", "--coil-model", "calibrated",
               "--path", "hold", "--duration", quick ? "2" : "20"}};
    case Node::kLevitateCircle:
      return {{"demo", "--duration", quick ? "3" : "30", "--record",
               d + "levitation_circle.lcmlog"}};
    default:
      return {};
  }
}

std::string OperatorStepBefore(Node n, const std::string& source, std::size_t k) {
  if (n != Node::kRunCoilTest || source == "sim") return "";
  if (k == 0) {
    return "Take the magnet out of the rig and start the amplifier bridge (it takes "
           "MAGLOC_CURRENTS, publishes MAGLOC_CURRENTS_MEASURED); the coils will be stepped "
           "to 0.8 A.";
  }
  if (k == 1) {
    return "Put the magnet in its fixture where the Optotrak sees it (the Optotrak bridge "
           "publishes MAGLOC_POSE_OPTOTRAK).";
  }
  return "";
}

}  // namespace magloc::app::wizard
