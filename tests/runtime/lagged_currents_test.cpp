// The localizer stage's eddy-lag model (runtime::LaggedCurrents) against closed forms, over a
// current monitor backed by a sensors::CurrentHistory (linear between samples, exact means:
// the simulated world's monitor).
#include "magloc/runtime/lagged_currents.h"

#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sensor_model.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace magloc::runtime {
namespace {

class HistoryMonitor final : public devices::CurrentMonitor {
 public:
  explicit HistoryMonitor(int n) : h_(n, 4096) {}
  void Push(std::int64_t utime, double value) {
    Eigen::VectorXd v = Eigen::VectorXd::Constant(h_.num_coils(), value);
    for (int i = 1; i < h_.num_coils(); ++i) v(i) = -0.5 * value;
    h_.Push(utime, v);
  }
  void Push(std::int64_t utime, const Eigen::VectorXd& v) { h_.Push(utime, v); }
  bool Currents(std::int64_t from, std::int64_t to, Eigen::VectorXd* out) override {
    if (h_.empty()) return false;
    out->resize(h_.num_coils());
    return to <= from ? h_.At(to, out) : h_.Average(from, to, out);
  }

 private:
  sensors::CurrentHistory h_;
};

// u(t) = (R(t - ts) - R(t - ts - r)) / r, R(s) = max(s, 0): a current stepping 0 -> 1 A over
// r (one amplifier rise). Through tau dy/dt = u - y from rest:
//   Y(s) = s - tau (1 - e^{-s/tau})  (ramp response),  y(t) = (Y(t-ts) - Y(t-ts-r)) / r,
//   int_0^s Y = s^2/2 - tau s + tau^2 (1 - e^{-s/tau}).
struct RisingStep {
  double ts, r, tau;
  static double Pos(double s) { return s > 0.0 ? s : 0.0; }
  double Y(double s) const { return s <= 0.0 ? 0.0 : s - tau * (1.0 - std::exp(-s / tau)); }
  double IntY(double s) const {
    return s <= 0.0 ? 0.0 : 0.5 * s * s - tau * s + tau * tau * (1.0 - std::exp(-s / tau));
  }
  double y(double t) const { return (Y(t - ts) - Y(t - ts - r)) / r; }
  double Mean(double t0, double t1) const {
    const double a = IntY(t1 - ts) - IntY(t0 - ts);
    const double b = IntY(t1 - ts - r) - IntY(t0 - ts - r);
    return (a - b) / r / (t1 - t0);
  }
};

TEST(LaggedCurrents, TendsToThePlainWindowMeanAsTauGoesToZero) {
  // Samples at irregular times (a bus's stamps), none on any grid of the lag.
  HistoryMonitor m(3);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> gap(40, 300);
  std::normal_distribution<double> amps(0.0, 2.0);
  std::int64_t t = 13;
  while (t < 40000) {
    m.Push(t, amps(rng));
    t += gap(rng);
  }
  for (const double tau : {1e-9, 1e-8}) {
    LaggedCurrents lag(3, tau);
    Eigen::VectorXd got(3), plain(3);
    for (std::int64_t t0 = 5000; t0 < 35000; t0 += 1000 + 17) {
      const std::int64_t t1 = t0 + 1000;
      ASSERT_TRUE(lag.WindowMean(m, t0, t1, &got));
      ASSERT_TRUE(m.Currents(t0, t1, &plain));
      // The lag's correction is tau / w * (y(t1) - y(t0)), |y| < 10 A here.
      EXPECT_LT((got - plain).cwiseAbs().maxCoeff(), tau / 1e-3 * 20.0)
          << "tau " << tau << " window at " << t0;
    }
  }
}

TEST(LaggedCurrents, AStepThroughTheLagIsTheClosedForm) {
  for (const double tau : {0.1e-3, 1e-3, 4e-3}) {
    const RisingStep step{0.100, 125e-6, tau};
    HistoryMonitor m(2);
    m.Push(0, 0.0);
    m.Push(100000, 0.0);
    m.Push(100125, 1.0);
    m.Push(400000, 1.0);
    Eigen::VectorXd got(2);
    // Frame after frame (the kept state carries on), 1 ms windows through the step.
    LaggedCurrents seq(2, tau);
    for (std::int64_t t0 = 97000; t0 < 100000 + 12 * 1000; t0 += 1000) {
      ASSERT_TRUE(seq.WindowMean(m, t0, t0 + 1000, &got));
      const double want = step.Mean(1e-6 * t0, 1e-6 * (t0 + 1000));
      EXPECT_NEAR(got(0), want, 1e-9) << "tau " << tau << " window at " << t0;
      EXPECT_NEAR(got(1), -0.5 * want, 1e-9);
    }
    // A first frame long after the step (7 tau: a restart 6 tau back would find the lag
    // settled at 1 A while it still lags by e^-7 of the step).
    for (const double taus : {3.0, 7.0, 12.0}) {
      LaggedCurrents fresh(2, tau);
      const auto t0 =
          static_cast<std::int64_t>(100000 + std::llround(taus * tau * 1e6 / 125.0) * 125);
      ASSERT_TRUE(fresh.WindowMean(m, t0, t0 + 6000, &got));
      EXPECT_NEAR(got(0), step.Mean(1e-6 * t0, 1e-6 * (t0 + 6000)), 1e-9)
          << "tau " << tau << ", " << taus << " tau after the step";
    }
    // An instant frame is y(t0).
    LaggedCurrents instant(2, tau);
    ASSERT_TRUE(instant.WindowMean(m, 100500, 100500, &got));
    EXPECT_NEAR(got(0), step.y(0.1005), 1e-9);
    // A frame older than the kept state starts afresh.
    ASSERT_TRUE(seq.WindowMean(m, 99000, 100000, &got));
    EXPECT_NEAR(got(0), 0.0, 1e-12);
  }
}

// The world's sensors (sensors::SensorModel, eddy lag in the plant) and the localizer stage's
// model of the same lag agree to rounding: currents that chatter every 1.25 ms (the control
// rate), pushed every 125 us (the plant step), 1 ms windows (the future sensor).
TEST(LaggedCurrents, TheLocalizerSubtractsWhatTheLaggedSensorSaw) {
  const Rig rig = LoadRig(DefaultRigPath());
  const Eigen::MatrixXd G = physics::GainMatrix(rig, physics::MakeCoilArray(rig));
  const int nc = rig.num_coils();
  for (const double tau : {0.05e-3, 1e-3, 4e-3}) {
    sensors::SensorModelOptions o;
    o.spec = sensors::IdealSensor();
    o.spec.conversion_window_s = 1e-3;
    o.timing = sensors::SensorTiming::kWindow;
    o.truth = sensors::TruthModel::kDipole;
    o.eddy_tau_s = tau;
    o.history_capacity = 1024;
    sensors::SensorModel sensor(rig, G, o);
    HistoryMonitor monitor(nc);
    LaggedCurrents model(nc, tau);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> amps(-4.0, 4.0);
    Eigen::VectorXd I = Eigen::VectorXd::Zero(nc), mean(nc);
    sensors::SensorFrame f;
    double worst_T = 0.0, coil_T = 0.0;
    for (std::int64_t t = 0; t <= 60000; t += 125) {
      if (t % 1250 == 125) {
        for (int i = 0; i < nc; ++i) I(i) = amps(rng);
      }
      sensor.PushCurrents(t, I);
      monitor.Push(t, I);
      if (t >= 2000 && t % 1000 == 0) {  // the frame that began 1 ms ago is complete
        const std::int64_t t0 = t - 1000;
        sensor.Read(t0, {}, &f);
        ASSERT_TRUE(model.WindowMean(monitor, t0, t, &mean));
        worst_T = std::max(worst_T, (sensor.coil_readings() - G * mean).cwiseAbs().maxCoeff());
        coil_T = std::max(coil_T, sensor.coil_readings().cwiseAbs().maxCoeff());
      }
    }
    EXPECT_GT(coil_T, 1e-3) << "tens of gauss of coil field";
    EXPECT_LT(worst_T, 1e-10) << "tau " << tau << " (1e-10 T = 1 uG)";
  }
}

TEST(LaggedCurrents, NothingKnownIsFalseAndBadConfigurationThrows) {
  HistoryMonitor m(1);
  LaggedCurrents lag(1, 1e-3);
  Eigen::VectorXd out(1);
  EXPECT_FALSE(lag.WindowMean(m, 0, 1000, &out));
  EXPECT_THROW(LaggedCurrents(0, 1e-3), std::invalid_argument);
  EXPECT_THROW(LaggedCurrents(1, 0.0), std::invalid_argument);
  EXPECT_THROW(LaggedCurrents(1, std::nan("")), std::invalid_argument);
}

}  // namespace
}  // namespace magloc::runtime
