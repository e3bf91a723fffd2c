// The startup wizard: the decision tree of Table 3-5 (thesis section 3.8.2), as an enum of
// nodes plus one pure transition function. The terminal shell (RunWizard) prints each prompt,
// reads an answer, calls Transition(), and runs the action of every action node it passes
// through. Nodes, prompts and answers are those of Table 3-5, verbatim.
//
//   0 coil test?  --y--> 1 (run coil test) --> 2 ;  --n--> 2
//   2 record?     --y--> 3 (record calibration data) --> 4 ;  --n--> 4
//   4 recalibrate? --y--> 5 (v/o/m) --> 6|7|8 (calibrate) --> 11|12|13 ;  --n--> 9
//   9 error?      --y--> 10 (v/o/m) --> 11|12|13 (error to error.csv) --> 14 ;  --n--> 14
//  14 replay?     --y--> 15 (simulated?) --y--> 16 (replay, simulated sensors)  [end]
//                                        --n--> 17 (replay, recorded sensors)   [end]
//                 --n--> 18 alternation? --y--> 19 (alternation mode)           [end]
//                                        --n--> 20 (circle with Optotrak + recording) [end]
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace magloc::app::wizard {

enum class Node : int {
  kAskCoilTest = 0,
  kRunCoilTest = 1,
  kAskRecord = 2,
  kRecordCalibration = 3,
  kAskRecalibrate = 4,
  kAskCalibrationSource = 5,
  kCalibrateVelmex = 6,
  kCalibrateOptotrak = 7,
  kCalibrateMaglev = 8,
  kAskError = 9,
  kAskErrorSource = 10,
  kErrorVelmex = 11,
  kErrorOptotrak = 12,
  kErrorMaglev = 13,
  kAskReplay = 14,
  kAskSimulatedReplay = 15,
  kReplaySimulated = 16,
  kReplayRecorded = 17,
  kAskAlternation = 18,
  kAlternation = 19,
  kLevitateCircle = 20,
};

/// True for nodes that ask a question, false for nodes that run an action.
bool IsPrompt(Node n);
/// The exact prompt of Table 3-5 (prompt nodes only).
std::string Prompt(Node n);
/// The answers a prompt accepts, as lower-case letters ("yn" or "vom").
std::string Choices(Node n);
/// A hint printed when an answer is not accepted.
std::string Hint(Node n);
/// The Table 3-5 description of an action node.
std::string Describe(Node n);

/// Pure transition. For a prompt node and an answer (case-insensitive, surrounding blanks
/// ignored): the next node, or nullopt if the answer is not one of Choices(n).
/// For an action node (answer ignored): the node that follows it, or nullopt at a leaf.
std::optional<Node> Transition(Node n, const std::string& answer);

/// The magloc command line (argv without the program name) that performs an action node.
/// `runs_dir` is where recordings/calibrations go; `source` is "sim" or a board source
/// ("serial:/dev/ttyACM0"); `quick` shortens every run (for tests and rehearsals).
std::vector<std::vector<std::string>> Commands(Node n, const std::string& runs_dir,
                                               const std::string& source, bool quick);

/// What the operator must do on the rig before command `k` of Commands(n, ..., source, ...)
/// runs (the wizard waits for Enter), or "" when nothing: the live coil test's two runs need
/// the magnet out of the rig, then held where the Optotrak sees it.
std::string OperatorStepBefore(Node n, const std::string& source, std::size_t k);

}  // namespace magloc::app::wizard
