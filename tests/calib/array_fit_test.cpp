// Array calibration fit: recover injected sensor errors from a simulated Optotrak session and
// cut the held-out localization error (Table 4-8's shape).
#include "magloc/calib/array_fit.h"

#include <gtest/gtest.h>

#include <cmath>

#include "magloc/calib/sim_session.h"
#include "magloc/core/coil_model_error.h"
#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"

namespace magloc::calib {
namespace {

Rig TestRig() { return LoadRig(DefaultRigPath()); }

// The runtime's localizer options for the sessions' HMC5983-like sensors.
localize::LocalizerOptions Runtime(localize::LocalizerKind kind) {
  return localize::RuntimeLocalizerOptions(kind, sensors::Hmc5983Gain7(), 0.0);
}
const localize::LocalizerOptions kDipole = Runtime(localize::LocalizerKind::kDipole);

TEST(ArrayFitTest, IdealSensorsLocalizeToNoiseLevel) {
  const Rig rig = TestRig();
  SessionOptions o;
  o.duration_s = 5.0;
  o.rate_hz = 20.0;
  o.noise_T = 0.0;
  o.lsb_T = 0.0;
  o.tracker_noise_m = 0.0;
  const auto samples = SimulateSession(rig, o, ArrayCalibration::Identity(rig.num_sensors()));
  const ErrorSummary e = Summarize(LocalizeAndCompare(rig, samples, nullptr, nullptr, kDipole));
  EXPECT_EQ(e.failed, 0);
  EXPECT_EQ(e.rejected, 0);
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
  std::vector<sensors::RecordedSample> train, held;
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
  const ErrorSummary before = Summarize(LocalizeAndCompare(rig, held, nullptr, nullptr, kDipole));
  const ErrorSummary after = Summarize(LocalizeAndCompare(rig, held, &fit, nullptr, kDipole));
  std::printf("held-out position error: before %.3f mm, after %.3f mm; orientation %.4f -> %.4f rad\n",
              1e3 * before.mean_position_error_m, 1e3 * after.mean_position_error_m,
              before.mean_orientation_error_rad, after.mean_orientation_error_rad);
  EXPECT_GT(before.mean_position_error_m, 4.0 * after.mean_position_error_m);
  EXPECT_GT(before.mean_orientation_error_rad, 2.0 * after.mean_orientation_error_rad);
  EXPECT_EQ(after.failed, 0);
  // The calibrated frames pass the runtime localizer's gates; the raw ones mostly do not.
  EXPECT_EQ(after.rejected, 0);
  EXPECT_GT(before.rejected, before.frames / 2);
}

// Table 3-5's third calibration source: the magnet moving with the coils on (maglev data). The
// coil field at the sensors is ~100x the magnet's, so the fit subtracts the coil model's field
// at the fitted sensor position; with the real coils as the model it reaches the Optotrak
// calibration's held-out error (coils off), with the nominal coils under realistic coil error
// it does not. (Linearized about the nominal site, the coil term biased the fitted positions:
// 2.1 mm held out against 0.3 mm even with the real coils.)
TEST(ArrayFitTest, MaglevDataWithTheRealCoilsReachTheOptotrakCalibration) {
  const Rig rig = TestRig();
  const ArrayCalibration injected = DrawSensorErrors(rig.num_sensors(), 5);
  Rig plant = rig;
  plant.coils = PerturbCoils(rig.coils, ParseCoilModelError("realistic"), 1);
  const physics::CoilArrayField nominal = physics::MakeCoilArray(rig);
  const physics::CoilArrayField real = physics::MakeCoilArray(plant);
  const int nc = rig.num_coils();
  // Slowly wandering currents, 0.2 A (what `record --path maglev` drives).
  auto currents_at = [nc](double t) {
    Eigen::VectorXd I(nc);
    for (int i = 0; i < nc; ++i) {
      I(i) = 0.12 * std::sin(2.0 * kPi * (0.1 + 0.017 * i) * t + 0.7 * i) +
             0.08 * std::sin(2.0 * kPi * (0.6 - 0.013 * i) * t + 1.3 * i);
    }
    return I;
  };
  auto coil_field = [&real](const Eigen::VectorXd& I, const Eigen::Vector3d& at) {
    return real.Field(I, at);
  };
  SessionOptions o;
  o.duration_s = 10.0;
  o.rate_hz = 30.0;
  o.seed = 1;
  auto held_out_after = [&](const std::vector<sensors::RecordedSample>& samples,
                            const physics::CoilArrayField* model) {
    std::vector<sensors::RecordedSample> train, held;
    SplitHeldOut(samples, 10, 5, &train, &held);
    FitOptions fo;
    fo.coils = model;
    const ArrayCalibration fit = FitArrayCalibration(rig, train, fo);
    Eigen::MatrixXd G;
    if (model != nullptr) {
      Rig moved = rig;
      ApplyCalibration(fit, &moved);
      G = physics::GainMatrix(moved, *model);
    }
    const ErrorSummary e =
        Summarize(LocalizeAndCompare(rig, held, &fit, model != nullptr ? &G : nullptr,
                                     Runtime(model != nullptr ? localize::LocalizerKind::kMaglev
                                                              : localize::LocalizerKind::kDipole)));
    EXPECT_EQ(e.failed, 0);
    return e.mean_position_error_m;
  };
  o.path = SessionPath::kOptotrak;
  const double optotrak = held_out_after(SimulateSession(rig, o, injected), nullptr);
  o.path = SessionPath::kCircle;
  const auto maglev = SimulateSession(rig, o, injected, coil_field, currents_at);
  const double with_real = held_out_after(maglev, &real);
  const double with_nominal = held_out_after(maglev, &nominal);
  std::printf(
      "held-out position error after: optotrak %.3f mm, maglev with the real coils %.3f mm, "
      "with the nominal coils %.3f mm\n",
      1e3 * optotrak, 1e3 * with_real, 1e3 * with_nominal);
  EXPECT_LT(optotrak, 0.5e-3);
  EXPECT_LT(with_real, 1.3 * optotrak);
  EXPECT_GT(with_nominal, 5.0 * optotrak);
}

TEST(ArrayFitTest, TooFewFramesIsAClearError) {
  const Rig rig = TestRig();
  std::vector<sensors::RecordedSample> few(5);
  EXPECT_THROW(FitArrayCalibration(rig, few, FitOptions{}), std::invalid_argument);
}

}  // namespace
}  // namespace magloc::calib
