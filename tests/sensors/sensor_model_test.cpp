// The timed sensor model and the current history against closed forms: window means of linear
// and sinusoidal currents, the first-order lag's step response, rated-range masking apart from
// ADC overflow, overload offsets cleared by set/reset, and the localizer's window currents
// cancelling the coil field exactly where the latest current does not.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/current_history.h"
#include "magloc/sensors/sensor_model.h"

namespace magloc::sensors {
namespace {

const Rig& DefaultRig() {
  static const Rig rig = LoadRig(DefaultRigPath());
  return rig;
}

const Eigen::MatrixXd& DefaultG() {
  static const Eigen::MatrixXd G =
      physics::GainMatrix(DefaultRig(), physics::MakeCoilArray(DefaultRig()));
  return G;
}

MagnetPose Hover() {
  MagnetPose p;
  p.position_m = Eigen::Vector3d(0.003, -0.002, 0.085);
  return p;
}

TEST(CurrentHistory, AverageOfARampIsItsMidpointAndHoldsBeyondTheEnds) {
  CurrentHistory h(2, 8);
  Eigen::VectorXd out(2);
  EXPECT_FALSE(h.Average(0, 10, &out)) << "empty history";
  h.Push(1000, Eigen::Vector2d(0.0, 1.0));
  h.Push(2000, Eigen::Vector2d(1.0, 1.0));
  h.Push(3000, Eigen::Vector2d(1.0, -1.0));
  ASSERT_TRUE(h.Average(1000, 2000, &out));
  EXPECT_NEAR(out(0), 0.5, 1e-12) << "mean of a ramp 0 -> 1";
  ASSERT_TRUE(h.Average(1500, 2500, &out));
  EXPECT_NEAR(out(0), (0.5 * (0.5 + 1.0) * 500 + 1.0 * 500) / 1000.0, 1e-12);
  EXPECT_NEAR(out(1), (1.0 * 500 + 0.5 * (1.0 + 0.0) * 500) / 1000.0, 1e-12);
  ASSERT_TRUE(h.Average(0, 1000, &out));
  EXPECT_NEAR(out(0), 0.0, 1e-12) << "held before the oldest sample";
  ASSERT_TRUE(h.Average(3000, 5000, &out));
  EXPECT_NEAR(out(1), -1.0, 1e-12) << "held after the newest sample";
  ASSERT_TRUE(h.At(1250, &out));
  EXPECT_NEAR(out(0), 0.25, 1e-12);
  EXPECT_TRUE(h.Covers(1000, 3000));
  EXPECT_FALSE(h.Covers(900, 3000));
  EXPECT_FALSE(h.Push(2500, Eigen::Vector2d(9, 9))) << "late samples are ignored";
}

TEST(CurrentHistory, RingDropsTheOldestAndStaysExact) {
  CurrentHistory h(1, 4);
  Eigen::VectorXd v(1), out(1);
  for (int k = 0; k < 10; ++k) {
    v(0) = k;
    h.Push(100 * k, v);
  }
  EXPECT_EQ(h.size(), 4);
  EXPECT_EQ(h.oldest_utime(), 600);
  ASSERT_TRUE(h.Average(600, 900, &out));
  EXPECT_NEAR(out(0), 7.5, 1e-12);
}

TEST(FirstOrderLag, StepAndRampResponsesAreTheClosedForm) {
  const double tau = 1e-3;
  FirstOrderLag lag(1, tau);
  Eigen::VectorXd u(1);
  u(0) = 0.0;
  lag.Push(0, u);
  // A step held from t = 0 (the first segment ramps 0 -> 1 over one microsecond).
  u(0) = 1.0;
  lag.Push(1, u);
  for (int k = 1; k <= 100; ++k) lag.Push(1 + 10 * k, u);
  EXPECT_NEAR(lag.output()(0), 1.0 - std::exp(-1e-3 / tau), 1e-3) << "one tau after a step";
  // A ramp u = t: the steady state lags by tau.
  FirstOrderLag ramp(1, tau);
  for (int k = 0; k <= 2000; ++k) {
    u(0) = 1e-6 * 10 * k;
    ramp.Push(10 * k, u);
  }
  EXPECT_NEAR(ramp.output()(0), 0.020 - tau, 1e-6) << "ramp lags by tau";
  FirstOrderLag none(1, 0.0);
  u(0) = 3.0;
  EXPECT_DOUBLE_EQ(none.Push(5, u)(0), 3.0);
}

TEST(AmplifierErrors, RippleAveragesOutOverWholePwmPeriods) {
  AmplifierErrorModel m;
  m.ripple_A = 0.01;
  m.ripple_hz = 20e3;
  const AmplifierErrors e = AmplifierErrors::Draw(m, 27, 3);
  Eigen::VectorXd out;
  e.Mean(0.1, 0.1 + 120 / 20e3, 0.0, &out);  // 120 whole periods
  EXPECT_LT(out.cwiseAbs().maxCoeff(), 1e-12);
  e.Mean(0.1, 0.1, 0.0, &out);  // an instant sees the ripple
  EXPECT_GT(out.cwiseAbs().maxCoeff(), 0.004);
  EXPECT_LE(out.cwiseAbs().maxCoeff(), 0.015 + 1e-12);
}

SensorModelOptions Opts(const SensorSpec& spec, SensorTiming timing) {
  SensorModelOptions o;
  o.spec = spec;
  o.timing = timing;
  o.truth = TruthModel::kDipole;
  return o;
}

// Currents that chatter every 1.25 ms; the window reading's coil part is G times the window
// mean, so subtracting G x FrameWindowCurrents leaves the magnet; the latest current does not.
TEST(SensorModel, WindowReadingIsGTimesTheWindowMeanOfTheCurrents) {
  const Rig& rig = DefaultRig();
  const Eigen::MatrixXd& G = DefaultG();
  SensorModel model(rig, G, Opts(IdealSensor(), SensorTiming::kWindow));
  SensorModel instant(rig, G, Opts(IdealSensor(), SensorTiming::kInstant));
  SensorModelOptions o = Opts(IdealSensor(), SensorTiming::kWindow);
  o.spec.conversion_window_s = 1e-3;
  SensorModel windowed(rig, G, o);
  CurrentHistory measured(rig.num_coils(), 256);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  Eigen::VectorXd I = Eigen::VectorXd::Zero(rig.num_coils());
  for (std::int64_t t = 0; t <= 20000; t += 125) {
    if (t % 1250 == 0) {
      for (int i = 0; i < I.size(); ++i) I(i) = u(rng);
    }
    windowed.PushCurrents(t, I);
    instant.PushCurrents(t, I);
    measured.Push(t, I);
  }
  const PoseAt pose = [](std::int64_t) { return Hover(); };
  SensorFrame fw, fi;
  const std::int64_t t0 = 10500;  // the window spans the current switch at 11250
  EXPECT_EQ(windowed.ReadyAt(t0), 11500);
  windowed.Read(t0, pose, &fw);
  instant.Read(t0, pose, &fi);
  EXPECT_EQ(fw.utime_sample, 11000) << "a window frame is stamped at its centre";
  EXPECT_EQ(fw.window_us, 1000);
  EXPECT_EQ(fi.window_us, 0);
  Eigen::VectorXd Iw(rig.num_coils()), Ilatest(rig.num_coils());
  ASSERT_TRUE(FrameWindowCurrents(measured, fw, &Iw));
  measured.At(11500, &Ilatest);
  const int na = rig.num_axes();
  const Eigen::VectorXd magnet = windowed.true_readings() - windowed.coil_readings();
  const Eigen::VectorXd left = fw.field_T.head(na) - G * Iw - magnet;
  EXPECT_LT(left.cwiseAbs().maxCoeff(), 1e-12) << "window currents cancel the coil field";
  const Eigen::VectorXd wrong = fw.field_T.head(na) - G * Ilatest - magnet;
  EXPECT_GT(wrong.cwiseAbs().maxCoeff(), 1e-5) << "the latest current leaves > 0.1 G";
  // Instant: the currents at the trigger.
  Eigen::VectorXd I0(rig.num_coils());
  ASSERT_TRUE(FrameWindowCurrents(measured, fi, &I0));
  EXPECT_LT((fi.field_T.head(na) - G * I0 - magnet).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(SensorModel, EddyLagDelaysTheCoilFieldAtTheSensors) {
  const Rig& rig = DefaultRig();
  const Eigen::MatrixXd& G = DefaultG();
  SensorModelOptions o = Opts(IdealSensor(), SensorTiming::kInstant);
  o.eddy_tau_s = 1e-3;
  SensorModel model(rig, G, o);
  Eigen::VectorXd I = Eigen::VectorXd::Zero(rig.num_coils());
  model.PushCurrents(0, I);
  I(9) = 1.0;
  for (std::int64_t t = 1; t <= 1001; t += 125) model.PushCurrents(t, I);
  model.PushCurrents(1001, I);
  SensorFrame f;
  model.Read(1001, [](std::int64_t) { return Hover(); }, &f);
  const Eigen::VectorXd coil = model.coil_readings();
  Eigen::Index k;
  G.col(9).cwiseAbs().maxCoeff(&k);
  EXPECT_NEAR(coil(k) / G(k, 9), 1.0 - std::exp(-1.0), 2e-3) << "one tau after a 1 A step";
}

TEST(SensorModel, RatedRangeMaskIsApartFromTheAdcOverflow) {
  const Rig& rig = DefaultRig();
  SensorModelOptions o = Opts(Hmc5983Gain7(), SensorTiming::kInstant);
  o.spec.noise_floor_T = 0.0;
  o.spec.overload_offset_sigma_T = 0.0;
  // One coil current per case, chosen so that the strongest axis reads 8.5 G (rated 8.1 G,
  // ADC 8.9 G) or 9.5 G.
  const Eigen::MatrixXd& G = DefaultG();
  Eigen::Index k;
  const double g = G.col(9).cwiseAbs().maxCoeff(&k);
  for (double target_G : {8.5, 9.5}) {
    SensorModel model(rig, G, o);
    Eigen::VectorXd I = Eigen::VectorXd::Zero(rig.num_coils());
    I(9) = target_G * kTeslaPerGauss / g;
    model.PushCurrents(0, I);
    SensorFrame f;
    // A magnet far away: its field is negligible next to 8 G.
    MagnetPose far;
    far.position_m = Eigen::Vector3d(0.0, 0.0, 0.10);
    model.Read(0, [&](std::int64_t) { return far; }, &f);
    EXPECT_FALSE(f.valid[static_cast<std::size_t>(k)]) << target_G << " G is beyond the rated range";
    if (target_G < 8.9) {
      EXPECT_GE(model.counts().masked, 1) << "8.5 G: masked, the ADC did not overflow";
      EXPECT_NEAR(f.field_T(k), model.true_readings()(k), o.spec.lsb_T) << "the ADC value is kept";
    } else {
      EXPECT_GE(model.counts().overflow, 1) << "9.5 G: ADC overflow";
      EXPECT_DOUBLE_EQ(f.field_T(k), -4096 * o.spec.lsb_T) << "the overflow code";
    }
  }
}

TEST(SensorModel, OverloadShiftsTheChipOffsetUntilTheNextSetReset) {
  const Rig& rig = DefaultRig();
  const Eigen::MatrixXd& G = DefaultG();
  SensorModelOptions o = Opts(IdealSensor(), SensorTiming::kInstant);
  o.spec.range_T = 8.1e-4;
  o.spec.overload_offset_sigma_T = 2e-6;
  o.spec.set_reset_period_s = 0.1;
  SensorModel model(rig, G, o);
  Eigen::Index k;
  const double g = G.col(9).cwiseAbs().maxCoeff(&k);
  const int chip = static_cast<int>(k) / 3;
  Eigen::VectorXd I = Eigen::VectorXd::Zero(rig.num_coils());
  const PoseAt pose = [](std::int64_t) { return Hover(); };
  SensorFrame f;
  // 0 A, then 12 G on one chip, then 0 A again: the chip's readings move and stay moved.
  model.PushCurrents(0, I);
  model.Read(10000, pose, &f);
  const Eigen::Vector3d before = f.field_T.segment<3>(3 * chip);
  I(9) = 12e-4 / g;
  model.PushCurrents(20000, I);
  model.Read(20000, pose, &f);
  EXPECT_GE(model.overload_events(), 1);
  I(9) = 0.0;
  model.PushCurrents(30000, I);
  model.Read(30000, pose, &f);
  // The current fell to 0 A over the next 10 ms (linear between the pushes), so the chip was
  // past its range after the frame at 20 ms too: overload sees the field between the frames
  // (issue 21), and the frame at 30 ms draws a new offset, in force from the next frame on.
  model.Read(40000, pose, &f);
  const Eigen::Vector3d after = f.field_T.segment<3>(3 * chip);
  EXPECT_GT((after - before).norm(), 1e-7) << "offset after the overload";
  model.Read(60000, pose, &f);
  EXPECT_NEAR((f.field_T.segment<3>(3 * chip) - after).norm(), 0.0, 1e-15) << "it persists";
  model.Read(110000, pose, &f);  // past the set/reset at 100 ms
  EXPECT_NEAR((f.field_T.segment<3>(3 * chip) - before).norm(), 0.0, 1e-15)
      << "set/reset clears it";
}

// Issue 21 (3): overload was judged on the window's mean field, so the HMC5983's alternation
// run (quiet windows, ~110 G between them) never overloaded. A chip sees the instantaneous field,
// between its frames too: here 12 G (rated 8.1 G) for 10 ms of every 20 ms, the conversion
// windows [2, 8] ms of each period coil-quiet.
TEST(SensorModel, OverloadSeesThePeakFieldBetweenQuietWindows) {
  const Rig& rig = DefaultRig();
  const Eigen::MatrixXd& G = DefaultG();
  SensorModelOptions o = Opts(Hmc5983Gain7(), SensorTiming::kWindow);
  o.spec.set_reset_period_s = 0.0;
  SensorModel model(rig, G, o);
  ASSERT_EQ(model.ReadyAt(0), 6000);
  Eigen::Index k;
  const double g = G.col(9).cwiseAbs().maxCoeff(&k);
  const PoseAt pose = [](std::int64_t) { return Hover(); };
  Eigen::VectorXd I = Eigen::VectorXd::Zero(rig.num_coils());
  SensorFrame f;
  double max_window_mean_T = 0.0;
  for (std::int64_t t = 0; t <= 100000; t += 125) {
    const std::int64_t phase = t % 20000;
    I(9) = phase >= 9000 && phase < 19000 ? 12e-4 / g : 0.0;
    model.PushCurrents(t, I);
    if (phase == 8000) {  // the conversion that started at 2 ms is complete
      model.Read(t - 6000, pose, &f);
      max_window_mean_T = std::max(max_window_mean_T, std::abs(model.coil_readings()(k)));
    }
  }
  EXPECT_LT(max_window_mean_T, 1e-9) << "the windows are quiet";
  // Frames at 22, 42, 62 and 82 ms each follow 10 ms of 12 G.
  EXPECT_GE(model.overload_events(), 4);
}

TEST(SensorModel, SpecsStateTheirTimingAndBadOptionsAreRefused) {
  const SensorSpec h = Hmc5983Gain7();
  EXPECT_DOUBLE_EQ(h.conversion_window_s, 6e-3);
  EXPECT_DOUBLE_EQ(h.rate_Hz, 160.0);
  EXPECT_LE(h.rate_Hz, h.max_rate_Hz);
  EXPECT_EQ(h.Validate(), "");
  EXPECT_DOUBLE_EQ(FutureSensor().conversion_window_s, 1e-3);
  SensorSpec bad = h;
  bad.conversion_window_s = 7e-3;
  EXPECT_NE(bad.Validate().find("conversion_window_s"), std::string::npos);
  bad = h;
  bad.rate_Hz = 200.0;
  bad.conversion_window_s = 4e-3;
  EXPECT_NE(bad.Validate().find("rate_Hz"), std::string::npos);
  SensorModelOptions o;
  o.eddy_tau_s = -1.0;
  EXPECT_THROW(SensorModel(DefaultRig(), DefaultG(), o), std::invalid_argument);
  EXPECT_EQ(SensorTimingByName("instant"), SensorTiming::kInstant);
  EXPECT_THROW(SensorTimingByName("slow"), std::invalid_argument);
}

}  // namespace
}  // namespace magloc::sensors
