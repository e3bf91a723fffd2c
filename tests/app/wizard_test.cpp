// The wizard's decision tree against Table 3-5, row by row (the table is the spec: each
// expectation below is transcribed from it, not from the code).
#include <gtest/gtest.h>

#include <algorithm>

#include "magloc/app/wizard.h"

namespace magloc::app::wizard {
namespace {

Node N(int id) { return static_cast<Node>(id); }

struct Row {
  int id;
  const char* answer;
  int next;  // -1: not accepted / leaf
};

TEST(Wizard, TransitionsFollowTable35) {
  const Row rows[] = {
      {0, "y", 1},   {0, "n", 2},   {1, "", 2},    {2, "y", 3},   {2, "n", 4},   {3, "", 4},
      {4, "y", 5},   {4, "n", 9},   {5, "v", 6},   {5, "o", 7},   {5, "m", 8},   {6, "", 11},
      {7, "", 12},   {8, "", 13},   {9, "y", 10},  {9, "n", 14},  {10, "v", 11}, {10, "o", 12},
      {10, "m", 13}, {11, "", 14},  {12, "", 14},  {13, "", 14},  {14, "y", 15}, {14, "n", 18},
      {15, "y", 16}, {15, "n", 17}, {18, "y", 19}, {18, "n", 20}, {16, "", -1},  {17, "", -1},
      {19, "", -1},  {20, "", -1},
  };
  for (const Row& r : rows) {
    const auto next = Transition(N(r.id), r.answer);
    if (r.next < 0) {
      EXPECT_FALSE(next.has_value()) << "node " << r.id << " is a leaf";
    } else {
      ASSERT_TRUE(next.has_value()) << "node " << r.id << " answer '" << r.answer << "'";
      EXPECT_EQ(static_cast<int>(*next), r.next) << "node " << r.id << " answer " << r.answer;
    }
  }
}

TEST(Wizard, RejectsOtherAnswersAndAcceptsCaseAndBlanks) {
  EXPECT_FALSE(Transition(Node::kAskCoilTest, "maybe").has_value());
  EXPECT_FALSE(Transition(Node::kAskCoilTest, "").has_value());
  EXPECT_FALSE(Transition(Node::kAskCoilTest, "v").has_value()) << "v is not a y/n answer";
  EXPECT_FALSE(Transition(Node::kAskCalibrationSource, "y").has_value());
  EXPECT_EQ(Transition(Node::kAskCoilTest, " Y \r"), Node::kRunCoilTest);
  EXPECT_EQ(Transition(Node::kAskErrorSource, "M"), Node::kErrorMaglev);
}

TEST(Wizard, PromptsAreTable35Verbatim) {
  EXPECT_EQ(Prompt(N(0)), "Do you want to run the single-coil calibration test? (y/n)");
  EXPECT_EQ(Prompt(N(2)), "Do you want to record new calibration data? (y/n)");
  EXPECT_EQ(Prompt(N(4)), "Do you want to recalibrate based on the existing raw data? (y/n)");
  EXPECT_EQ(Prompt(N(5)),
            "Do you want to use the Velmex data (v), the Optotrak data (o), or the maglev data (m)?");
  EXPECT_EQ(Prompt(N(10)), Prompt(N(5)));
  EXPECT_EQ(Prompt(N(9)), "Do you want to calculate the error and export to error.csv? (y/n)");
  EXPECT_EQ(Prompt(N(14)), "Do you want to see a replay of the calibration data? (y/n)");
  EXPECT_EQ(Prompt(N(15)),
            "Do you show simulated replay data? (y: simulated sensor data; n: real sensor data)");
  EXPECT_EQ(Prompt(N(18)), "Do you want to run the maglev in alternation mode? (y/n)");
}

TEST(Wizard, EveryActionNodeRunsACommandAndEveryPromptNone) {
  for (int id = 0; id <= 20; ++id) {
    const auto cmds = Commands(N(id), "runs", "sim", true);
    if (IsPrompt(N(id))) {
      EXPECT_TRUE(cmds.empty()) << id;
      EXPECT_FALSE(Prompt(N(id)).empty()) << id;
    } else {
      EXPECT_FALSE(cmds.empty()) << "action node " << id << " must run something";
    }
  }
  // The error export goes to error.csv (Table 3-5 items 9-13).
  const auto err = Commands(Node::kErrorOptotrak, "runs", "sim", false);
  ASSERT_EQ(err.size(), 1u);
  EXPECT_EQ(err[0].back(), "runs/error.csv");
}

// On the rig the coil test is two live runs, the operator taking the magnet out before the
// first and putting it in its fixture before the second, then both runs analysed; in the
// simulation it is one command and nobody is asked anything.
TEST(Wizard, TheLiveCoilTestIsTwoRunsWithTheOperatorsStepsBetween) {
  const std::string board = "serial:/dev/ttyACM0";
  const auto live = Commands(Node::kRunCoilTest, "runs", board, false);
  ASSERT_EQ(live.size(), 3u);
  const std::vector<std::string> without{
      "coil-test", "--source", board, "--run", "without", "--out", "runs/coil_test_without.lcmlog"};
  const std::vector<std::string> with{
      "coil-test", "--source", board, "--run", "with", "--out", "runs/coil_test_with.lcmlog"};
  EXPECT_EQ(live[0], without);
  EXPECT_EQ(live[1], with);
  const std::vector<std::string> both{"--analyze", "runs/coil_test_without.lcmlog", "--analyze",
                                      "runs/coil_test_with.lcmlog"};
  EXPECT_TRUE(std::search(live[2].begin(), live[2].end(), both.begin(), both.end()) !=
              live[2].end());
  EXPECT_NE(OperatorStepBefore(Node::kRunCoilTest, board, 0).find("magnet out of the rig"),
            std::string::npos);
  EXPECT_NE(OperatorStepBefore(Node::kRunCoilTest, board, 1).find("where the Optotrak sees it"),
            std::string::npos);
  EXPECT_EQ(OperatorStepBefore(Node::kRunCoilTest, board, 2), "");
  const auto sim = Commands(Node::kRunCoilTest, "runs", "sim", false);
  ASSERT_EQ(sim.size(), 2u);
  for (std::size_t k = 0; k < sim.size(); ++k) {
    EXPECT_EQ(OperatorStepBefore(Node::kRunCoilTest, "sim", k), "");
  }
  EXPECT_EQ(OperatorStepBefore(Node::kRecordCalibration, board, 0), "");
}

}  // namespace
}  // namespace magloc::app::wizard
