// The live coil test's driver (runtime::DriveCoilTest) over fake devices on a simulated clock:
// the sequence, the settling, the stops, and the analysis recovering the gain matrix from what
// it recorded.
#include "magloc/runtime/coil_test_drive.h"

#include <gtest/gtest.h>

#include <atomic>
#include <vector>

#include "magloc/calib/coil_test.h"
#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::runtime {
namespace {

/// The amplifiers: a command is flowing `lag_us` after it was given.
class FakeCoils final : public control::CoilDriver {
 public:
  FakeCoils(int n, std::int64_t lag_us) : n_(n), lag_us_(lag_us) {}
  int num_coils() const override { return n_; }
  void Command(const control::CoilVector& c, std::int64_t utime) override {
    commands.push_back({utime, Eigen::VectorXd(c)});
  }
  const control::DriverFaults& faults() const override { return faults_; }
  /// The currents flowing at `utime`.
  Eigen::VectorXd At(std::int64_t utime) const {
    Eigen::VectorXd I = Eigen::VectorXd::Zero(n_);
    for (const auto& [t, c] : commands) {
      if (t + lag_us_ <= utime) I = c;
    }
    return I;
  }
  std::vector<std::pair<std::int64_t, Eigen::VectorXd>> commands;

 private:
  int n_;
  std::int64_t lag_us_;
  control::DriverFaults faults_;
};

/// The board: a frame every 6.25 ms of simulated time reading G I (+ the magnet's constant
/// field); after `frames_until_silent` frames it goes quiet (reads time out).
class FakeBoard final : public sensors::SensorArray {
 public:
  FakeBoard(devices::SimClock* clock, const FakeCoils* coils, Eigen::MatrixXd G)
      : clock_(clock), coils_(coils), G_(std::move(G)) {}
  int num_sensors() const override { return static_cast<int>(G_.rows() / 3); }
  sensors::ReadStatus Read(sensors::SensorFrame* f, double timeout_s) override {
    if (frames_ >= frames_until_silent) {
      clock_->Set(clock_->NowMicros() + std::llround(timeout_s * 1e6));
      return sensors::ReadStatus::kTimeout;
    }
    clock_->Set(clock_->NowMicros() + 6250);
    f->Reset(num_sensors(), clock_->NowMicros());
    const Eigen::Index n = G_.rows();
    f->field_T.head(n) = G_ * coils_->At(clock_->NowMicros());
    if (magnet_T.size() == n) f->field_T.head(n) += magnet_T;
    ++frames_;
    return sensors::ReadStatus::kOk;
  }
  std::string Describe() const override { return "fake board"; }
  long frames_until_silent = 1L << 40;
  Eigen::VectorXd magnet_T;

 private:
  devices::SimClock* clock_;
  const FakeCoils* coils_;
  Eigen::MatrixXd G_;
  long frames_ = 0;
};

/// The amplifiers' current monitor: what flows, scaled by `gain` (1: they follow), or nothing
/// at all (`silent`: no bridge answers).
class FakeMonitor final : public devices::CurrentMonitor {
 public:
  explicit FakeMonitor(const FakeCoils* coils) : coils_(coils) {}
  bool Currents(std::int64_t, std::int64_t to, Eigen::VectorXd* c) override {
    if (silent) return false;
    *c = gain * coils_->At(to);
    return true;
  }
  double gain = 1.0;
  bool silent = false;

 private:
  const FakeCoils* coils_;
};

/// The Optotrak: the magnet still at `p`; its poses stop at `last_utime`.
class FakeTracker final : public control::Tracker {
 public:
  FakeTracker(devices::SimClock* clock, Eigen::Vector3d p) : clock_(clock), p_(std::move(p)) {}
  bool Read(localize::PoseEstimate* out, double) override {
    const std::int64_t now = std::min(clock_->NowMicros(), last_utime);
    if (now == last_) return false;
    last_ = now;
    out->utime_sample = now;
    out->status = localize::EstimateStatus::kOk;
    out->pose.position_m = p_;
    out->pose.direction = Eigen::Vector3d::UnitZ();
    return true;
  }
  std::string Describe() const override { return "fake tracker"; }
  std::int64_t last_utime = INT64_MAX;

 private:
  devices::SimClock* clock_;
  Eigen::Vector3d p_;
  std::int64_t last_ = -1;
};

class CoilTestDriveTest : public ::testing::Test {
 protected:
  CoilTestDriveTest() : rig_(LoadRig(DefaultRigPath())) {
    const physics::CoilArrayField coils = physics::MakeCoilArray(rig_);
    model_G_ = physics::GainMatrix(rig_, coils);
    // The real coils: 2 % stronger than the model, coil by coil a little different.
    true_G_ = model_G_;
    for (int i = 0; i < true_G_.cols(); ++i) true_G_.col(i) *= 1.02 + 0.001 * (i % 5);
    clock_.Set(1'000'000);
  }
  CoilTestDriveConfig Quick() const {
    CoilTestDriveConfig c;
    c.max_A = 0.8;
    c.step_A = 0.4;  // 5 levels
    c.frames_per_step = 3;
    c.settle_s = 0.02;
    return c;
  }
  Rig rig_;
  Eigen::MatrixXd model_G_, true_G_;
  devices::SimClock clock_;
};

TEST_F(CoilTestDriveTest, EveryStepIsReadOnceItsCurrentsFlowAndTheRunEndsAtZero) {
  FakeCoils coils(rig_.num_coils(), /*lag_us=*/10'000);
  FakeBoard board(&clock_, &coils, true_G_);
  const CoilTestDriveConfig cfg = Quick();
  int last_progress = 0;
  const CoilTestDriveResult r = DriveCoilTest(rig_.num_coils(), &coils, &board, nullptr, nullptr,
                                              &clock_, cfg, nullptr, [&](int done, int total) {
                                                EXPECT_EQ(done, last_progress + 1);
                                                EXPECT_EQ(total, 2 * 5 * rig_.num_coils());
                                                last_progress = done;
                                              });
  ASSERT_TRUE(r.completed) << r.stopped_why;
  const std::vector<calib::CoilTestStep> seq =
      calib::CoilTestSequence(rig_.num_coils(), cfg.max_A, cfg.step_A);
  EXPECT_EQ(r.steps_total, static_cast<int>(seq.size()));
  EXPECT_EQ(r.steps_done, r.steps_total);
  EXPECT_EQ(last_progress, r.steps_total);
  ASSERT_EQ(r.samples.size(), seq.size() * 3);
  // One command per step, in the sequence's order, then zero currents.
  ASSERT_EQ(coils.commands.size(), seq.size() + 1);
  for (std::size_t k = 0; k < seq.size(); ++k) {
    EXPECT_EQ(coils.commands[k].second, seq[k].currents_A) << "step " << k;
  }
  EXPECT_EQ(coils.commands.back().second.cwiseAbs().maxCoeff(), 0.0);
  for (std::size_t j = 0; j < r.samples.size(); ++j) {
    const sensors::RecordedSample& s = r.samples[j];
    const std::size_t k = j / 3;
    EXPECT_EQ(s.currents_A, seq[k].currents_A);
    EXPECT_FALSE(s.has_truth);
    EXPECT_GE(s.utime, coils.commands[k].first + 20'000);
    // Read with the step's currents flowing (not the previous step's).
    EXPECT_LT((s.frame.field_T.head(rig_.num_axes()) - true_G_ * seq[k].currents_A).norm(), 1e-15)
        << "sample " << j;
  }
  EXPECT_GT(r.frames_settling, 0);
}

TEST_F(CoilTestDriveTest, WithoutSettlingTheFramesOfTheLagCarryThePreviousCurrents) {
  // The control of the test above: the same amplifier lag with no settling time.
  FakeCoils coils(rig_.num_coils(), /*lag_us=*/10'000);
  FakeBoard board(&clock_, &coils, true_G_);
  CoilTestDriveConfig cfg = Quick();
  cfg.settle_s = 0.0;
  const CoilTestDriveResult r =
      DriveCoilTest(rig_.num_coils(), &coils, &board, nullptr, nullptr, &clock_, cfg);
  ASSERT_TRUE(r.completed);
  long stale = 0;
  for (const auto& s : r.samples) {
    if ((s.frame.field_T.head(rig_.num_axes()) - true_G_ * s.currents_A).norm() > 1e-12) ++stale;
  }
  EXPECT_GT(stale, 0);
  EXPECT_EQ(r.frames_settling, 0);
}

TEST_F(CoilTestDriveTest, TheCurrentMonitorKeepsOutFramesBeforeTheCurrentsFlow) {
  // No settling time, a 10 ms lag: the monitor alone keeps every frame of the lag out.
  FakeCoils coils(rig_.num_coils(), /*lag_us=*/10'000);
  FakeBoard board(&clock_, &coils, true_G_);
  FakeMonitor monitor(&coils);
  CoilTestDriveConfig cfg = Quick();
  cfg.settle_s = 0.0;
  const CoilTestDriveResult r =
      DriveCoilTest(rig_.num_coils(), &coils, &board, nullptr, &monitor, &clock_, cfg);
  ASSERT_TRUE(r.completed) << r.stopped_why;
  EXPECT_GT(r.frames_off_current, 0);
  EXPECT_EQ(r.worst_current_error_A, 0.0);
  for (const auto& s : r.samples) {
    EXPECT_LT((s.frame.field_T.head(rig_.num_axes()) - true_G_ * s.currents_A).norm(), 1e-15);
  }
}

TEST_F(CoilTestDriveTest, AmplifiersThatDoNotFollowOrDoNotAnswerStopTheRunWithTheReason) {
  for (const bool silent : {false, true}) {
    SCOPED_TRACE(silent ? "silent" : "10 % low");
    FakeCoils coils(rig_.num_coils(), 0);
    FakeBoard board(&clock_, &coils, true_G_);
    FakeMonitor monitor(&coils);
    monitor.gain = 0.9;  // 0.08 A short at 0.8 A: beyond the 0.05 A tolerance
    monitor.silent = silent;
    const CoilTestDriveResult r =
        DriveCoilTest(rig_.num_coils(), &coils, &board, nullptr, &monitor, &clock_, Quick());
    EXPECT_FALSE(r.completed);
    // The first step is -0.8 A on coil 0: the frames of that step are refused.
    EXPECT_TRUE(r.samples.empty());
    EXPECT_NE(
        r.stopped_why.find(silent ? "is the amplifier bridge running?" : "0.080 A off the step's"),
        std::string::npos)
        << r.stopped_why;
    EXPECT_EQ(coils.commands.back().second.cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST_F(CoilTestDriveTest, TheAnalysisOfBothDrivenRunsRecoversTheRealCoils) {
  FakeCoils coils(rig_.num_coils(), 2'000);
  FakeBoard board(&clock_, &coils, true_G_);
  CoilTestDriveConfig cfg = Quick();
  cfg.step_A = 0.2;  // 9 levels: the slopes from 9 steps
  CoilTestDriveResult without =
      DriveCoilTest(rig_.num_coils(), &coils, &board, nullptr, nullptr, &clock_, cfg);
  ASSERT_TRUE(without.completed) << without.stopped_why;
  // The magnet held at a tracked pose: its field is constant over the run.
  const Eigen::Vector3d p(0.0, 0.0, rig_.coil_top_z_m() + 0.04);
  MagnetPose pose;
  pose.position_m = p;
  pose.direction = Eigen::Vector3d::UnitZ();
  board.magnet_T.resize(rig_.num_axes());
  for (int i = 0; i < rig_.num_sensors(); ++i) {
    const SensorSite& site = rig_.sensors[static_cast<std::size_t>(i)];
    board.magnet_T.segment<3>(3 * i) =
        site.axes * physics::CylinderMagnetField(rig_.magnet, pose, site.position_m);
  }
  FakeTracker tracker(&clock_, p);
  cfg.with_magnet = true;
  const CoilTestDriveResult with =
      DriveCoilTest(rig_.num_coils(), &coils, &board, &tracker, nullptr, &clock_, cfg);
  ASSERT_TRUE(with.completed) << with.stopped_why;
  for (const auto& s : with.samples) {
    ASSERT_TRUE(s.has_truth);
    EXPECT_EQ(s.truth.position_m, p);
  }
  std::vector<sensors::RecordedSample> all = without.samples;
  all.insert(all.end(), with.samples.begin(), with.samples.end());
  const calib::CoilTestAnalysis A =
      calib::AnalyzeCoilTest(rig_, all, model_G_, sensors::IdealSensor());
  EXPECT_EQ(A.num_steps_without, without.steps_total);
  EXPECT_EQ(A.num_steps_with, with.steps_total);
  // Noise-free, unsaturated: the slopes are the real coils', the model is 2-3 % off.
  EXPECT_LT(calib::GainMatrixRelativeError(A.empirical_G, true_G_, 1.0), 1e-9);
  EXPECT_GT(calib::GainMatrixRelativeError(model_G_, true_G_, 1.0), 0.015);
}

TEST_F(CoilTestDriveTest, ASilentBoardAStopAndALostTrackerEndTheRunWithZeroCurrents) {
  {
    FakeCoils coils(rig_.num_coils(), 0);
    FakeBoard board(&clock_, &coils, true_G_);
    board.frames_until_silent = 40;
    const CoilTestDriveResult r =
        DriveCoilTest(rig_.num_coils(), &coils, &board, nullptr, nullptr, &clock_, Quick());
    EXPECT_FALSE(r.completed);
    EXPECT_NE(r.stopped_why.find("no usable frame for 2 s"), std::string::npos) << r.stopped_why;
    EXPECT_GT(r.steps_done, 0);
    // What the board sent before it went quiet is kept: every frame recorded or settling.
    EXPECT_EQ(static_cast<long>(r.samples.size()) + r.frames_settling, 40);
    EXPECT_GE(r.samples.size(), static_cast<std::size_t>(3 * r.steps_done));
    EXPECT_EQ(coils.commands.back().second.cwiseAbs().maxCoeff(), 0.0);
  }
  {
    FakeCoils coils(rig_.num_coils(), 0);
    FakeBoard board(&clock_, &coils, true_G_);
    const std::atomic<bool> stop{true};
    const CoilTestDriveResult r =
        DriveCoilTest(rig_.num_coils(), &coils, &board, nullptr, nullptr, &clock_, Quick(), &stop);
    EXPECT_EQ(r.stopped_why, "stopped");
    EXPECT_TRUE(r.samples.empty());
    EXPECT_EQ(coils.commands.back().second.cwiseAbs().maxCoeff(), 0.0);
  }
  {
    FakeCoils coils(rig_.num_coils(), 0);
    FakeBoard board(&clock_, &coils, true_G_);
    FakeTracker tracker(&clock_, Eigen::Vector3d(0, 0, 0.1));
    tracker.last_utime = clock_.NowMicros() + 100'000;  // the Optotrak loses the magnet
    CoilTestDriveConfig cfg = Quick();
    cfg.with_magnet = true;
    const CoilTestDriveResult r =
        DriveCoilTest(rig_.num_coils(), &coils, &board, &tracker, nullptr, &clock_, cfg);
    EXPECT_FALSE(r.completed);
    EXPECT_NE(r.stopped_why.find("older than the frame"), std::string::npos) << r.stopped_why;
    EXPECT_EQ(coils.commands.back().second.cwiseAbs().maxCoeff(), 0.0);
    for (const auto& s : r.samples) EXPECT_LE(s.utime - tracker.last_utime, 500'000);
  }
  {
    FakeCoils coils(rig_.num_coils(), 0);
    FakeBoard board(&clock_, &coils, true_G_);
    FakeTracker tracker(&clock_, Eigen::Vector3d(0, 0, 0.1));
    tracker.last_utime = 0;  // never sees it
    CoilTestDriveConfig cfg = Quick();
    cfg.with_magnet = true;
    const CoilTestDriveResult r =
        DriveCoilTest(rig_.num_coils(), &coils, &board, &tracker, nullptr, &clock_, cfg);
    // The tracker's one pose (at time 0) is far older than every frame.
    EXPECT_FALSE(r.completed);
    EXPECT_TRUE(r.samples.empty());
  }
}

TEST_F(CoilTestDriveTest, BadConfigsAndMissingDevicesAreRefused) {
  FakeCoils coils(rig_.num_coils(), 0);
  FakeBoard board(&clock_, &coils, true_G_);
  auto refused = [&](CoilTestDriveConfig c, const std::string& key) {
    try {
      DriveCoilTest(rig_.num_coils(), &coils, &board, nullptr, nullptr, &clock_, c);
      ADD_FAILURE() << key << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  CoilTestDriveConfig c = Quick();
  c.max_A = std::nan("");
  refused(c, "--max-A");
  c = Quick();
  c.step_A = 0.0;
  refused(c, "--step-A");
  c.step_A = 1e-5;
  refused(c, "--step-A");
  c = Quick();
  c.frames_per_step = 0;
  refused(c, "--frames-per-step");
  c = Quick();
  c.settle_s = -1.0;
  refused(c, "--settle-ms");
  c = Quick();
  c.with_magnet = true;
  refused(c, "tracker");
  EXPECT_THROW(
      DriveCoilTest(rig_.num_coils() + 1, &coils, &board, nullptr, nullptr, &clock_, Quick()),
      std::invalid_argument);
  EXPECT_TRUE(coils.commands.empty());  // nothing was commanded
}

}  // namespace
}  // namespace magloc::runtime

namespace magloc::runtime {
namespace {

// An amplifier bridge's watchdog ramps to zero without a command for 50 ms, and a step is held
// longer (settling plus its frames): with resend_s the step's command is repeated while held.
TEST_F(CoilTestDriveTest, ResendKeepsTheBridgeWatchdogFedWhileAStepIsHeld) {
  FakeCoils coils(rig_.num_coils(), /*lag_us=*/10'000);
  FakeBoard board(&clock_, &coils, true_G_);
  CoilTestDriveConfig cfg = Quick();
  cfg.settle_s = 0.06;  // each step held ~80 ms
  cfg.resend_s = 0.01;
  const CoilTestDriveResult r =
      DriveCoilTest(rig_.num_coils(), &coils, &board, nullptr, nullptr, &clock_, cfg, nullptr);
  ASSERT_TRUE(r.completed) << r.stopped_why;
  ASSERT_GT(coils.commands.size(), 3 * static_cast<std::size_t>(r.steps_total));
  std::int64_t worst_gap = 0;
  for (std::size_t k = 1; k < coils.commands.size(); ++k) {
    worst_gap = std::max(worst_gap, coils.commands[k].first - coils.commands[k - 1].first);
  }
  EXPECT_LE(worst_gap, 10'000 + 6'250);  // the resend period plus one frame
  EXPECT_EQ(coils.commands.back().second.cwiseAbs().maxCoeff(), 0.0);
}

}  // namespace
}  // namespace magloc::runtime
