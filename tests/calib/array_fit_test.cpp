// Array calibration fit: recover injected sensor errors from a simulated Optotrak session and
// cut the held-out localization error (Table 4-8's shape).
#include "magloc/calib/array_fit.h"

#include <gtest/gtest.h>

#include <cmath>

#include "magloc/calib/sim_session.h"
#include "magloc/core/rig.h"

namespace magloc::calib {
namespace {

Rig TestRig() { return LoadRig(DefaultRigPath()); }

TEST(ArrayFitTest, IdealSensorsLocalizeToNoiseLevel) {
  const Rig rig = TestRig();
  SessionOptions o;
  o.duration_s = 5.0;
  o.rate_hz = 20.0;
  o.noise_T = 0.0;
  o.lsb_T = 0.0;
  o.tracker_noise_m = 0.0;
  const auto samples = SimulateSession(rig, o, ArrayCalibration::Identity(rig.num_sensors()));
  const ErrorSummary e = Summarize(LocalizeAndCompare(rig, samples, nullptr, nullptr));
  EXPECT_EQ(e.failed, 0);
  EXPECT_LT(e.max_position_error_m, 1e-7);  // the model is the truth: exact up to solver tolerance
}

TEST(ArrayFitTest, RecoversInjectedErrorsAndCutsHeldOutErrorFourfold) {
  const Rig rig = TestRig();
  SessionOptions o;
  o.duration_s = 40.0;
  o.rate_hz = 20.0;
  o.seed = 11;
  const ArrayCalibration injected = DrawSensorErrors(rig.num_sensors(), 5);
  const auto samples = SimulateSession(rig, o, injected);
  std::vector<bus::RecordedSample> train, held;
  SplitHeldOut(samples, 10, 5, &train, &held);
  ASSERT_EQ(held.size(), 160u);

  std::vector<SensorFitReport> reports;
  const ArrayCalibration fit = FitArrayCalibration(rig, train, FitOptions{}, &reports);
  for (int s = 0; s < rig.num_sensors(); ++s) {
    const auto& a = injected.sensors[static_cast<std::size_t>(s)];
    const auto& b = fit.sensors[static_cast<std::size_t>(s)];
    EXPECT_LT((a.rotation - b.rotation).norm(), 0.01) << "sensor " << s;            // < 0.6 deg
    EXPECT_LT((a.position_offset_m - b.position_offset_m).norm(), 0.3e-3) << "sensor " << s;
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(a.axes[static_cast<std::size_t>(k)].gain, b.axes[static_cast<std::size_t>(k)].gain, 0.02);
      EXPECT_NEAR(a.axes[static_cast<std::size_t>(k)].offset_T, b.axes[static_cast<std::size_t>(k)].offset_T, 2e-7);
    }
    // Residual after the fit is at the noise + quantization level (2e-7 and 1.3e-7 T).
    EXPECT_LT(reports[static_cast<std::size_t>(s)].rms_after_T, 3e-7);
  }
  const ErrorSummary before = Summarize(LocalizeAndCompare(rig, held, nullptr, nullptr));
  const ErrorSummary after = Summarize(LocalizeAndCompare(rig, held, &fit, nullptr));
  std::printf("held-out position error: before %.3f mm, after %.3f mm; orientation %.4f -> %.4f rad\n",
              1e3 * before.mean_position_error_m, 1e3 * after.mean_position_error_m,
              before.mean_orientation_error_rad, after.mean_orientation_error_rad);
  EXPECT_GT(before.mean_position_error_m, 4.0 * after.mean_position_error_m);
  EXPECT_GT(before.mean_orientation_error_rad, 2.0 * after.mean_orientation_error_rad);
  EXPECT_EQ(after.failed, 0);
}

TEST(ArrayFitTest, TooFewFramesIsAClearError) {
  const Rig rig = TestRig();
  std::vector<bus::RecordedSample> few(5);
  EXPECT_THROW(FitArrayCalibration(rig, few, FitOptions{}), std::invalid_argument);
}

}  // namespace
}  // namespace magloc::calib
