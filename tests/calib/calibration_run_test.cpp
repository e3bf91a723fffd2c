// calib::RunCalibration (the pipeline of `magloc calibrate`) on simulated sessions: the split,
// the fit and the held-out validation through the runtime's localizer; the refusals that keep
// a figure from being computed over nothing; and CompareCalibrations against hand-computed rms.
#include "magloc/calib/calibration_run.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "magloc/calib/sim_session.h"
#include "magloc/core/rig.h"

namespace magloc::calib {
namespace {

Rig TestRig() { return LoadRig(DefaultRigPath()); }

std::vector<sensors::RecordedSample> Session(const Rig& rig, const ArrayCalibration& errors,
                                             double duration_s) {
  SessionOptions o;
  o.duration_s = duration_s;
  o.rate_hz = 20.0;
  o.seed = 7;
  return SimulateSession(rig, o, errors);
}

TEST(CalibrationRunTest, FitsOnTheTrainingBlocksAndCutsTheHeldOutError) {
  const Rig rig = TestRig();
  const ArrayCalibration injected = DrawSensorErrors(rig.num_sensors(), 3);
  const auto samples = Session(rig, injected, 25.0);  // 500 frames
  ASSERT_EQ(samples.size(), 500u);
  CalibrationRunConfig cfg;
  cfg.block_frames = 10;
  cfg.every_blocks = 5;  // 50 blocks, every 5th held out: 10 blocks of 10
  int fit_calls = 0, last_validate = 0, validate_total = 0;
  CalibrationRunProgress progress;
  progress.fit = [&](int, int) { ++fit_calls; };
  progress.validate = [&](int done, int total) {
    EXPECT_GE(done, last_validate);  // one count over both passes, never back
    last_validate = done;
    validate_total = total;
  };
  const CalibrationRunResult r = RunCalibration(rig, samples, cfg, {}, "session", progress);
  EXPECT_EQ(r.held_out_frames, 100u);
  EXPECT_EQ(r.training_frames, 400u);
  EXPECT_EQ(fit_calls, rig.num_sensors());
  EXPECT_EQ(validate_total, 200);
  EXPECT_EQ(r.before.frames, 100);
  EXPECT_EQ(r.after.frames, 100);
  EXPECT_EQ(r.after.failed, 0);
  EXPECT_EQ(r.unfitted_sensors, 0);
  EXPECT_GT(r.before.mean_position_error_m, 4.0 * r.after.mean_position_error_m);
  EXPECT_LT(r.fit_rms_after_T, 0.5 * r.fit_rms_before_T);
  const CalibrationComparison c = CompareCalibrations(injected, r.calibration);
  EXPECT_EQ(c.sensors, rig.num_sensors());
  EXPECT_LT(c.rotation_residual_rad, 0.3 * c.rotation_injected_rad);
  EXPECT_LT(c.gain_residual, 0.3 * c.gain_injected);
  EXPECT_LT(c.offset_residual_T, 0.3 * c.offset_injected_T);
}

TEST(CalibrationRunTest, FramesWithoutOneValidReadingAreRefusedWithTheirCount) {
  const Rig rig = TestRig();
  auto samples = Session(rig, ArrayCalibration::Identity(rig.num_sensors()), 5.0);
  for (auto& s : samples) {
    s.frame.field_T.setConstant(std::numeric_limits<double>::quiet_NaN());
    s.frame.valid.fill(false);
  }
  try {
    RunCalibration(rig, samples, CalibrationRunConfig{}, {}, "nan.lcmlog");
    FAIL() << "no exception";
  } catch (const CalibrationRunFailed& e) {
    EXPECT_NE(std::string(e.what()).find("nan.lcmlog: 0 of 100 frames"), std::string::npos)
        << e.what();
  }
}

// Reference poses that are no poses (a lost tracker's NaN, metres away): the fit leaves them
// out, and with none left there is nothing to fit (the fit used to run on them and return an
// identity calibration).
TEST(CalibrationRunTest, AbsurdReferencePosesAreLeftOutOfTheFit) {
  const Rig rig = TestRig();
  for (const double v : {std::numeric_limits<double>::quiet_NaN(), 1e3}) {
    auto samples = Session(rig, DrawSensorErrors(rig.num_sensors(), 3), 25.0);
    for (auto& s : samples) s.truth.position_m.setConstant(v);
    try {
      const CalibrationRunResult r =
          RunCalibration(rig, samples, CalibrationRunConfig{}, {}, "far");
      FAIL() << "a calibration was returned: " << r.after.frames << " held out";
    } catch (const CalibrationRunFailed& e) {
      EXPECT_NE(std::string(e.what()).find("at least 20 frames with ground truth, got 0 (of 400 "
                                           "training frames"),
                std::string::npos)
          << e.what();
    }
  }
}

// The training frames from an array without errors, the held-out ones from one with them (the
// array changed, or the wrong log): the calibration fits, but through it the runtime
// localizer's gates accept none of the held-out frames. No calibration, with the counts.
TEST(CalibrationRunTest, NoHeldOutFrameAcceptedIsRefusedWithTheCounts) {
  const Rig rig = TestRig();
  auto samples = Session(rig, ArrayCalibration::Identity(rig.num_sensors()), 25.0);
  const auto with_errors = Session(rig, DrawSensorErrors(rig.num_sensors(), 3), 25.0);
  ASSERT_EQ(samples.size(), with_errors.size());
  CalibrationRunConfig cfg;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const bool held_out =
        (static_cast<int>(k) / cfg.block_frames) % cfg.every_blocks == cfg.every_blocks - 1;
    if (held_out) samples[k] = with_errors[k];
  }
  try {
    const CalibrationRunResult r = RunCalibration(rig, samples, cfg, {}, "changed");
    FAIL() << "a calibration was returned: " << r.after.frames << " held out, " << r.after.failed
           << " failed, " << r.after.rejected << " rejected";
  } catch (const CalibrationRunFailed& e) {
    EXPECT_NE(std::string(e.what()).find("changed: the runtime localizer's gates accepted 0 of "
                                         "100 held-out frames with the fitted calibration"),
              std::string::npos)
        << e.what();
    std::printf("%s\n", e.what());
  }
}

// Training poses 15 mm off the magnet (a tracker misaligned for part of the run): the fit moves
// the sensors to match them, and the held-out frames, whose poses are right, come out worse
// than raw. The run says so with both figures instead of returning it.
TEST(CalibrationRunTest, ACalibrationThatMakesTheHeldOutErrorWorseIsRefused) {
  const Rig rig = TestRig();
  auto samples = Session(rig, ArrayCalibration::Identity(rig.num_sensors()), 25.0);
  CalibrationRunConfig cfg;
  std::vector<sensors::RecordedSample> train, held;
  SplitHeldOut(samples, cfg.block_frames, cfg.every_blocks, &train, &held);
  // Shift the truth of the training frames only (the held-out ones by their sample time).
  std::size_t shifted = 0;
  for (auto& s : samples) {
    bool is_held = false;
    for (const auto& h : held) is_held = is_held || h.frame.utime_sample == s.frame.utime_sample;
    if (!is_held) {
      s.truth.position_m.x() += 0.015;
      ++shifted;
    }
  }
  ASSERT_EQ(shifted, train.size());
  try {
    const CalibrationRunResult r = RunCalibration(rig, samples, cfg, {}, "shifted");
    FAIL() << "a calibration was returned: held-out error " << r.after.mean_position_error_m
           << " m with it, " << r.before.mean_position_error_m << " m without";
  } catch (const CalibrationRunFailed& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "shifted: the fitted calibration makes the held-out error worse: "),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find(" mm with it, "), std::string::npos) << e.what();
    std::printf("%s\n", e.what());
  }
}

TEST(CalibrationRunTest, TooFewFramesToHoldOutAreRefused) {
  const Rig rig = TestRig();
  const auto samples = Session(rig, ArrayCalibration::Identity(rig.num_sensors()), 1.5);  // 30
  CalibrationRunConfig cfg;
  cfg.block_frames = 5;
  cfg.every_blocks = 2;  // 6 blocks of 5, every 2nd held out: 15 to train, below the fit's 20
  std::vector<sensors::RecordedSample> train, held;
  SplitHeldOut(samples, cfg.block_frames, cfg.every_blocks, &train, &held);
  ASSERT_LT(train.size(), 20u);
  ASSERT_GE(samples.size(), 20u);  // readable enough: it is the split that leaves too few
  EXPECT_THROW(RunCalibration(rig, samples, cfg, {}, "short"), CalibrationRunFailed);
}

TEST(CalibrationRunTest, ConfigAndMaglevWithoutCoilModelAreUsageErrors) {
  CalibrationRunConfig cfg;
  EXPECT_EQ(cfg.Validate(), "");
  cfg.block_frames = 0;
  EXPECT_NE(cfg.Validate().find("--block"), std::string::npos);
  cfg.block_frames = 10;
  cfg.every_blocks = 1;
  EXPECT_NE(cfg.Validate().find("--every"), std::string::npos);
  const Rig rig = TestRig();
  const auto samples = Session(rig, ArrayCalibration::Identity(rig.num_sensors()), 2.0);
  CalibrationRunConfig maglev;
  maglev.kind = DataKind::kMaglev;
  EXPECT_THROW(RunCalibration(rig, samples, maglev, {}, "m"), std::invalid_argument);
}

TEST(CalibrationRunTest, ComparisonIsTheRmsPerComponentOverTheSharedSensors) {
  ArrayCalibration a = ArrayCalibration::Identity(2);
  ArrayCalibration b = ArrayCalibration::Identity(3);
  a.sensors[0].axes[0].gain = 1.3;  // injected gain error 0.3 on 1 of 6 components
  b.sensors[0].axes[0].gain = 1.2;  // 0.1 left
  a.sensors[1].position_offset_m = {0.0, 0.0, 2e-3};  // 2 mm on 1 of 6 components, all left
  a.sensors[1].rotation = {0.0, 0.06, 0.0};
  b.sensors[1].rotation = {0.0, 0.06, 0.0};  // recovered exactly
  const CalibrationComparison c = CompareCalibrations(a, b);
  EXPECT_EQ(c.sensors, 2);
  EXPECT_NEAR(c.gain_injected, std::sqrt(0.09 / 6.0), 1e-12);
  EXPECT_NEAR(c.gain_residual, std::sqrt(0.01 / 6.0), 1e-12);
  EXPECT_NEAR(c.position_injected_m, std::sqrt(4e-6 / 6.0), 1e-15);
  EXPECT_NEAR(c.position_residual_m, c.position_injected_m, 1e-15);
  EXPECT_NEAR(c.rotation_injected_rad, std::sqrt(0.0036 / 6.0), 1e-12);
  EXPECT_EQ(c.rotation_residual_rad, 0.0);
  EXPECT_EQ(c.offset_injected_T, 0.0);
  EXPECT_EQ(CompareCalibrations(ArrayCalibration::Identity(0), b).sensors, 0);
}

}  // namespace
}  // namespace magloc::calib
