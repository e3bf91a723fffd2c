// The default alternation timing fits the sensor: the conversion lies in the quiet window, and
// the settle is long enough for the amplifier model itself to bring the coil field below one
// LSB (checked by integrating control::SimulatedCoilDriver finely, not by the formula).
#include "magloc/sim/alternation_timing.h"

#include <cmath>

#include <gtest/gtest.h>

#include "magloc/control/coil_driver.h"
#include "magloc/core/rig.h"

namespace magloc::sim {
namespace {

constexpr double kGainTPerA = 2.7e-3;  // Order of the default rig's largest |G| entry.
constexpr double kRateHz = 800.0;

TEST(AlternationTiming, DefaultWindowHoldsSettleAndConversion) {
  const Rig rig = LoadRig(DefaultRigPath());
  control::AmplifierConfig amp;
  for (const auto& name : sensors::SensorSpecNames()) {
    const sensors::SensorSpec spec = sensors::SensorSpecByName(name);
    const AlternationTiming t =
        DeriveAlternationTiming(rig, spec, amp, kGainTPerA, 0.0, kRateHz, NAN);
    EXPECT_GE(t.window_s + 1e-12, t.settle_s + spec.conversion_window_s) << name;
    EXPECT_GT(t.settle_s, amp.latency_s) << name;
    EXPECT_LT(t.window_s, t.period_s) << name;
    // Duty floor, whole control cycles, never faster than the chip can convert.
    EXPECT_GE(1.0 - t.window_s / t.period_s, kDefaultDutyFloor - 1e-9) << name;
    const double cycles = t.period_s * kRateHz;
    EXPECT_NEAR(cycles, std::round(cycles), 1e-6) << name;
    EXPECT_GE(t.period_s + 1e-12, spec.Period_s()) << name;
    EXPECT_EQ(t.cycle_s, 0.0) << name;
    control::AlternationConfig a;
    a.enabled = true;
    a.period_s = t.period_s;
    a.window_s = t.window_s;
    a.settle_s = t.settle_s;
    EXPECT_EQ(AlternationConversionProblem(a, spec), "") << name;
  }
}

TEST(AlternationTiming, SettleCoversTheAmplifiersDecayToOneLsb) {
  const Rig rig = LoadRig(DefaultRigPath());
  const sensors::SensorSpec spec = sensors::SensorSpecByName("hmc5983");
  control::AmplifierConfig amp;
  const AlternationTiming t =
      DeriveAlternationTiming(rig, spec, amp, kGainTPerA, 0.0, kRateHz, NAN);
  // Every coil at its limit, then zero commanded at t = 0; 1 us steps (implicit Euler close
  // to the exact solution).
  control::SimulatedCoilDriver driver(rig, amp);
  const int n = rig.num_coils();
  control::CoilVector full(n), zero = control::CoilVector::Zero(n);
  for (int i = 0; i < n; ++i) full[i] = rig.coils[static_cast<std::size_t>(i)].current_limit_A;
  std::int64_t u = -20000;
  driver.Command(full, u - 1000);
  for (; u < 0; ++u) driver.Advance(u, 1e-6);
  ASSERT_NEAR(driver.currents_A().cwiseAbs().maxCoeff(), full.maxCoeff(), 1e-3);
  driver.Command(zero, 0);
  double below_lsb_s = -1.0;
  for (; u < 20000; ++u) {
    driver.Advance(u, 1e-6);
    if (driver.currents_A().cwiseAbs().maxCoeff() * kGainTPerA < spec.lsb_T) {
      below_lsb_s = static_cast<double>(u) * 1e-6;
      break;
    }
  }
  ASSERT_GT(below_lsb_s, 0.0);
  // Implicit Euler lags the exact decay by ~dt / 2 per time constant (~8 of them here: 4 us).
  EXPECT_GE(t.settle_s, below_lsb_s - 10e-6);
  // ...and not padded: within 10 % (or 50 us) of the decay it has to wait for.
  EXPECT_LT(t.settle_s, std::max(below_lsb_s * 1.1, below_lsb_s + 50e-6));
}

TEST(AlternationTiming, EddyLagAndOffCyclePeriodLengthenTheSettle) {
  const Rig rig = LoadRig(DefaultRigPath());
  const sensors::SensorSpec spec = sensors::SensorSpecByName("hmc5983");
  control::AmplifierConfig amp;
  const AlternationTiming t0 =
      DeriveAlternationTiming(rig, spec, amp, kGainTPerA, 0.0, kRateHz, NAN);
  const AlternationTiming te =
      DeriveAlternationTiming(rig, spec, amp, kGainTPerA, 1e-3, kRateHz, NAN);
  EXPECT_GT(te.settle_s, t0.settle_s + 1e-3);  // ln(B / LSB) > 1 time constant of 1 ms.
  // 16 ms is 12.8 control periods: the first cycle in a window may come one period late.
  const AlternationTiming tp =
      DeriveAlternationTiming(rig, spec, amp, kGainTPerA, 0.0, kRateHz, 0.016);
  EXPECT_DOUBLE_EQ(tp.period_s, 0.016);
  EXPECT_DOUBLE_EQ(tp.cycle_s, 1.0 / kRateHz);
  EXPECT_NEAR(tp.settle_s, t0.settle_s + 1.0 / kRateHz, 1e-12);
}

TEST(AlternationTiming, AConversionPastTheWindowIsReported) {
  const sensors::SensorSpec spec = sensors::SensorSpecByName("hmc5983");
  control::AlternationConfig a;
  a.enabled = true;
  a.period_s = 0.020;
  a.window_s = 0.006;
  a.settle_s = 0.003;  // The old default: 3 ms of the 6 ms conversion in the driven part.
  const std::string p = AlternationConversionProblem(a, spec);
  EXPECT_NE(p.find("3.00 ms into the driven part"), std::string::npos) << p;
  EXPECT_NE(p.find("at least 9.00 ms"), std::string::npos) << p;
  a.window_s = 0.009;
  EXPECT_EQ(AlternationConversionProblem(a, spec), "");
  a.enabled = false;
  a.window_s = 0.001;
  EXPECT_EQ(AlternationConversionProblem(a, spec), "");  // No alternation, nothing to hold.
}

}  // namespace
}  // namespace magloc::sim
