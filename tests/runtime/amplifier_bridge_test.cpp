// The amplifier bridge's contract (runtime/amplifier_bridge.h) on a simulated clock: arming,
// application at arrival whatever the sender's stamp, stale and future commands, limits,
// watchdog (latched until re-armed), slew and the I^2 t limits.
#include "magloc/runtime/amplifier_bridge.h"

#include <gtest/gtest.h>

namespace magloc::runtime {
namespace {

constexpr int kCoils = 27;
using V = AmplifierBridge::Verdict;

AmplifierBridgeConfig Config() {
  AmplifierBridgeConfig c;
  c.limits_A = control::CoilVector::Constant(kCoils, 4.0);
  return c;
}

Eigen::VectorXd All(double a) { return Eigen::VectorXd::Constant(kCoils, a); }

/// Commands `a` on every coil at 800 Hz from `t` for `s` seconds, ticking at 8 kHz; returns
/// the time reached.
std::int64_t Stream(AmplifierBridge* b, double a, std::int64_t t, double s) {
  const std::int64_t end = t + static_cast<std::int64_t>(s * 1e6);
  for (; t < end; t += 125) {
    if (t % 1250 == 0) b->OnCommand(All(a), t, t);
    b->Tick(t);
  }
  return t;
}

std::int64_t Idle(AmplifierBridge* b, std::int64_t t, double s) {
  const std::int64_t end = t + static_cast<std::int64_t>(s * 1e6);
  for (; t < end; t += 125) b->Tick(t);
  return t;
}

TEST(AmplifierBridgeTest, StartsDisarmedAndArmsOnACommandOfZeros) {
  AmplifierBridge b(Config());
  EXPECT_FALSE(b.armed());
  EXPECT_STREQ(b.state(), "disarmed");
  EXPECT_EQ(b.OnCommand(All(1.0), 0, 0), V::kDisarmed);
  b.Tick(1000);
  EXPECT_EQ(b.output_A().cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(b.OnCommand(All(0.0), 1000, 1000), V::kArmed);
  EXPECT_TRUE(b.armed());
  EXPECT_EQ(b.OnCommand(All(1.0), 2000, 2000), V::kAccepted);
  Idle(&b, 2000, 0.01);
  EXPECT_NEAR(b.output_A()[0], 1.0, 1e-12);
}

TEST(AmplifierBridgeTest, AppliesAtArrivalAndRejectsStaleAndFutureStamps) {
  AmplifierBridge b(Config());
  b.OnCommand(All(0.0), 0, 0);
  std::int64_t t = Stream(&b, 0.5, 0, 0.1);
  // One command stamped an hour ahead: rejected, and the next ones still apply at once.
  EXPECT_EQ(b.OnCommand(All(2.0), t + 3600LL * 1000000, t), V::kFuture);
  EXPECT_EQ(b.OnCommand(All(1.0), t, t + 100), V::kAccepted);
  b.Tick(t + 100);
  b.Tick(t + 2000);
  EXPECT_NEAR(b.output_A()[0], 1.0, 1e-9);  // 0.5 A at 2000 A/s: 0.25 ms
  // A second old, and older than the last one taken: stale.
  EXPECT_EQ(b.OnCommand(All(3.0), t - 1000000, t + 2000), V::kStale);
  EXPECT_EQ(b.OnCommand(All(3.0), t - 10, t + 2000), V::kStale);
  // A command 5 ms late is still taken (on arrival).
  EXPECT_EQ(b.OnCommand(All(1.5), t + 2000 - 5000 + 10000, t + 10000), V::kAccepted);
  EXPECT_EQ(b.counters().rejected_future, 1);
  EXPECT_EQ(b.counters().rejected_stale, 2);
}

TEST(AmplifierBridgeTest, RejectsBeyondLimitNonFiniteAndWrongSizeNeverClamps) {
  AmplifierBridge b(Config());
  b.OnCommand(All(0.0), 0, 0);
  b.OnCommand(All(1.0), 100, 100);
  Eigen::VectorXd c = All(1.0);
  c[3] = 1e30;
  EXPECT_EQ(b.OnCommand(c, 200, 200), V::kLimit);
  c[3] = -4.5;
  EXPECT_EQ(b.OnCommand(c, 300, 300), V::kLimit);
  c[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(b.OnCommand(c, 400, 400), V::kNonFinite);
  EXPECT_EQ(b.OnCommand(All(1.0).head(26), 500, 500), V::kSize);
  c[3] = -4.0;  // at the limit: taken
  EXPECT_EQ(b.OnCommand(c, 600, 600), V::kAccepted);
  EXPECT_EQ(b.counters().rejected(), 4);
  // The unsafe switch applies what it is given (the bridge-check's negative test).
  AmplifierBridgeConfig u = Config();
  u.unsafe_no_clamp = true;
  AmplifierBridge ub(u);
  ub.OnCommand(All(0.0), 0, 0);
  c[3] = 6.0;
  EXPECT_EQ(ub.OnCommand(c, 100, 100), V::kAccepted);
}

TEST(AmplifierBridgeTest, WatchdogRampsToZeroAndLatchesUntilReArmed) {
  AmplifierBridge b(Config());
  b.OnCommand(All(0.0), 0, 0);
  std::int64_t t = Stream(&b, 4.0, 0, 0.2);
  ASSERT_NEAR(b.output_A()[0], 4.0, 1e-9);
  const std::int64_t last = t - 125;
  // Silent: still 4 A up to the watchdog (50 ms), then a ramp to zero within ramp_s (50 ms).
  t = Idle(&b, t, 0.045);
  EXPECT_TRUE(b.armed());
  EXPECT_NEAR(b.output_A()[0], 4.0, 1e-9);
  t = Idle(&b, t, 0.01);
  EXPECT_FALSE(b.armed());
  EXPECT_EQ(b.counters().watchdog_trips, 1);
  EXPECT_NE(b.reason().find("watchdog"), std::string::npos) << b.reason();
  EXPECT_LT(b.output_A()[0], 4.0);
  t = Idle(&b, t, 0.05);
  EXPECT_EQ(b.output_A().cwiseAbs().maxCoeff(), 0.0);
  EXPECT_LT(t - last, 110000);
  // Latched: a non-zero command does nothing until a zero command re-arms.
  EXPECT_EQ(b.OnCommand(All(1.0), t, t), V::kDisarmed);
  t = Idle(&b, t, 0.01);
  EXPECT_EQ(b.output_A().cwiseAbs().maxCoeff(), 0.0);
  EXPECT_STREQ(b.state(), "tripped");
  EXPECT_EQ(b.OnCommand(All(0.0), t, t), V::kArmed);
  EXPECT_EQ(b.OnCommand(All(1.0), t + 1, t + 1), V::kAccepted);
}

TEST(AmplifierBridgeTest, AnArmedBridgeAtZeroStaysArmedThroughSilence) {
  AmplifierBridge b(Config());
  b.OnCommand(All(0.0), 0, 0);
  const std::int64_t t = Idle(&b, 0, 1.0);  // a controller idle until its first pose
  EXPECT_TRUE(b.armed());
  EXPECT_EQ(b.OnCommand(All(1.0), t, t), V::kAccepted);
  EXPECT_EQ(b.counters().watchdog_trips, 0);
}

TEST(AmplifierBridgeTest, RejectedCommandsDoNotFeedTheWatchdog) {
  AmplifierBridge b(Config());
  b.OnCommand(All(0.0), 0, 0);
  std::int64_t t = Stream(&b, 2.0, 0, 0.1);
  for (int k = 0; k < 80; ++k, t += 1250) {  // 100 ms of commands beyond the limit
    b.OnCommand(All(5.0), t, t);
    for (int j = 0; j < 10; ++j) b.Tick(t + 125 * j);
  }
  EXPECT_FALSE(b.armed());
  EXPECT_EQ(b.counters().watchdog_trips, 1);
  EXPECT_EQ(b.output_A().cwiseAbs().maxCoeff(), 0.0);
}

TEST(AmplifierBridgeTest, TheUnsafeSwitchDisablesTheWatchdog) {
  AmplifierBridgeConfig c = Config();
  c.unsafe_no_watchdog = true;
  AmplifierBridge b(c);
  b.OnCommand(All(0.0), 0, 0);
  const std::int64_t t = Stream(&b, 1.0, 0, 0.1);
  Idle(&b, t, 1.0);
  EXPECT_TRUE(b.armed());
  EXPECT_NEAR(b.output_A()[0], 1.0, 1e-9);
}

TEST(AmplifierBridgeTest, SlewLimitsTheOutput) {
  AmplifierBridge b(Config());  // 2000 A/s
  b.OnCommand(All(0.0), 0, 0);
  b.OnCommand(All(3.0), 1000, 1000);
  b.Tick(1000);
  b.Tick(1500);  // 0.5 ms: 1 A
  EXPECT_NEAR(b.output_A()[0], 1.0, 1e-9);
  b.Tick(3000);
  EXPECT_NEAR(b.output_A()[0], 3.0, 1e-9);
}

TEST(AmplifierBridgeTest, ThermalLimitTripsOnSustainedCurrentNotOnAShortPeak) {
  AmplifierBridgeConfig c = Config();
  c.total_rms_A2 = 1e6;   // the per-coil limit alone
  c.thermal_rms_A = 3.0;  // coils rated 3 A continuous, tau 5 s
  AmplifierBridge b(c);
  b.OnCommand(All(0.0), 0, 0);
  // 4 A for 1 s: a peak the filter takes (16 (1 - e^-0.2) = 2.9 A^2 < 9).
  std::int64_t t = Stream(&b, 4.0, 0, 1.0);
  EXPECT_TRUE(b.armed());
  EXPECT_EQ(b.counters().thermal_trips, 0);
  // Sustained: 16 (1 - e^-t/5) = 9 at t = 4.1 s.
  t = Stream(&b, 4.0, t, 3.5);
  EXPECT_FALSE(b.armed());
  EXPECT_EQ(b.counters().thermal_trips, 1);
  EXPECT_NE(b.reason().find("thermal"), std::string::npos) << b.reason();
  EXPECT_GT(t, 3900000);
  Idle(&b, t, 0.1);
  EXPECT_EQ(b.output_A().cwiseAbs().maxCoeff(), 0.0);
}

TEST(AmplifierBridgeTest, TotalThermalLimitTripsWhenManyCoilsRunHot) {
  AmplifierBridgeConfig c = Config();
  c.total_rms_A2 = 60.0;
  AmplifierBridge b(c);
  b.OnCommand(All(0.0), 0, 0);
  // 2 A on 27 coils: 108 A^2 sustained, below the per-coil limit; the sum crosses 60 at
  // 5 ln(108/48) = 4.05 s.
  Stream(&b, 2.0, 0, 4.5);
  EXPECT_EQ(b.counters().thermal_trips, 1);
  EXPECT_NE(b.reason().find("sum"), std::string::npos) << b.reason();
}

}  // namespace
}  // namespace magloc::runtime
