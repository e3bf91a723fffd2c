// Zero on every exit (runtime/safe_stop.h) on a simulated clock: the ramp against the simulated
// amplifiers (R-L coils) read back through a monitor, a monitor that never reads zero, a
// monitor whose newest sample predates the zero command, and the guard's destructor on an
// exception.
#include "magloc/runtime/safe_stop.h"

#include <gtest/gtest.h>

#include <stdexcept>

#include "magloc/core/rig.h"

namespace magloc::runtime {
namespace {

/// The simulated amplifiers read back as the bridge's monitor would: Currents() integrates the
/// coils up to the clock's now (100 us steps) and returns what flows, plus `offset_A` (an
/// amplifier that never reaches zero).
class SimMonitor final : public devices::CurrentMonitor {
 public:
  SimMonitor(control::SimulatedCoilDriver* coils, devices::SimClock* clock)
      : coils_(coils), clock_(clock) {}
  bool Currents(std::int64_t, std::int64_t, Eigen::VectorXd* out) override {
    const std::int64_t now = clock_->NowMicros();
    while (t_ + 100 <= now) {
      coils_->Advance(t_, 1e-4);
      t_ += 100;
    }
    newest_ = t_;
    *out = Eigen::VectorXd(coils_->currents_A()).array() + offset_A;
    return true;
  }
  std::int64_t newest() const { return newest_; }
  double offset_A = 0.0;
  std::int64_t t_ = 0, newest_ = 0;

 private:
  control::SimulatedCoilDriver* coils_;
  devices::SimClock* clock_;
};

class SafeStopTest : public ::testing::Test {
 protected:
  SafeStopTest() : rig_(LoadRig(DefaultRigPath())), coils_(rig_, {}), monitor_(&coils_, &clock_) {}
  /// Drives the coils at `amps` on every coil until they flow (0.2 s).
  control::CoilVector Energize(double amps) {
    control::CoilVector c = control::CoilVector::Constant(rig_.num_coils(), amps);
    for (std::int64_t t = 0; t <= 200000; t += 1250) {
      clock_.Set(t);
      coils_.Command(c, t);
      Eigen::VectorXd m;
      monitor_.Currents(t, t, &m);
    }
    return c;
  }
  Rig rig_;
  devices::SimClock clock_;
  control::SimulatedCoilDriver coils_;
  SimMonitor monitor_;
};

TEST_F(SafeStopTest, RampsToZeroAndConfirmsItOnTheMeasuredCurrents) {
  const control::CoilVector last = Energize(3.5);
  Eigen::VectorXd m;
  monitor_.Currents(clock_.NowMicros(), clock_.NowMicros(), &m);
  ASSERT_GT(m.cwiseAbs().minCoeff(), 3.4);
  SafeStopOptions o;
  o.newest_sample_utime = [this] { return monitor_.newest(); };
  const std::int64_t t0 = clock_.NowMicros();
  const SafeStopResult r = RampToZero(coils_, &monitor_, clock_, last, o);
  EXPECT_TRUE(r.confirmed_zero) << r.message;
  EXPECT_LT(r.max_abs_measured_A, 0.01);
  // The ramp (50 ms) plus the coils' decay and the amplifiers' latency, well within 1 s.
  EXPECT_GE(r.took_s, 0.05);
  EXPECT_LT(r.took_s, 0.1);
  EXPECT_LT(coils_.currents_A().cwiseAbs().maxCoeff(), 0.01);
  EXPECT_EQ(coils_.applied_command_A().cwiseAbs().maxCoeff(), 0.0);
  // A ramp, not a step: halfway through it the command was about half the last one.
  EXPECT_GT(r.commands, 40);
  EXPECT_GT(clock_.NowMicros() - t0, 50000);
}

TEST_F(SafeStopTest, AMonitorThatNeverReadsZeroIsNotConfirmed) {
  const control::CoilVector last = Energize(2.0);
  monitor_.offset_A = 0.5;  // an amplifier stuck at 0.5 A
  SafeStopOptions o;
  const std::int64_t t0 = clock_.NowMicros();
  const SafeStopResult r = RampToZero(coils_, &monitor_, clock_, last, o);
  EXPECT_FALSE(r.confirmed_zero);
  EXPECT_NEAR(r.max_abs_measured_A, 0.5, 0.01);
  EXPECT_GE(clock_.NowMicros() - t0, 1000000);  // it kept commanding zero for the timeout
  EXPECT_LT(clock_.NowMicros() - t0, 1010000);
  EXPECT_NE(r.message.find("not confirmed"), std::string::npos) << r.message;
}

TEST_F(SafeStopTest, ASampleFromBeforeTheZeroCommandDoesNotConfirm) {
  const control::CoilVector last = Energize(1.0);
  SafeStopOptions o;
  o.newest_sample_utime = [] { return std::int64_t{0}; };  // the bridge went silent
  const SafeStopResult r = RampToZero(coils_, &monitor_, clock_, last, o);
  EXPECT_FALSE(r.confirmed_zero) << r.message;
  EXPECT_NE(r.message.find("no sample since"), std::string::npos) << r.message;
}

TEST_F(SafeStopTest, WithoutAMonitorZeroIsCommandedButNotConfirmed) {
  const control::CoilVector last = Energize(1.0);
  const SafeStopResult r = RampToZero(coils_, nullptr, clock_, last, {});
  EXPECT_FALSE(r.monitored);
  EXPECT_FALSE(r.confirmed_zero);
  Eigen::VectorXd m;
  monitor_.Currents(clock_.NowMicros(), clock_.NowMicros(), &m);  // the coils, integrated
  EXPECT_EQ(coils_.applied_command_A().cwiseAbs().maxCoeff(), 0.0);
  EXPECT_LT(m.cwiseAbs().maxCoeff(), 0.01);
}

TEST_F(SafeStopTest, TheGuardZeroesTheCoilsWhenAnExceptionLeavesTheScope) {
  Energize(0.0);
  try {
    SafeStopDriver guard(&coils_, &monitor_, &clock_);
    const control::CoilVector c = control::CoilVector::Constant(rig_.num_coils(), 2.5);
    for (int k = 0; k < 100; ++k) {
      clock_.Set(clock_.NowMicros() + 1250);
      guard.Command(c, clock_.NowMicros());
    }
    Eigen::VectorXd m;
    monitor_.Currents(clock_.NowMicros(), clock_.NowMicros(), &m);
    ASSERT_GT(m.minCoeff(), 2.4);
    throw std::runtime_error("the run failed");
  } catch (const std::runtime_error&) {
  }
  Eigen::VectorXd m;
  monitor_.Currents(clock_.NowMicros(), clock_.NowMicros(), &m);
  EXPECT_LT(m.cwiseAbs().maxCoeff(), 0.01);
}

TEST_F(SafeStopTest, StopRunsOnceAndLaterCommandsAreIgnored) {
  SafeStopDriver guard(&coils_, &monitor_, &clock_);
  guard.Command(control::CoilVector::Constant(rig_.num_coils(), 1.0), 0);
  const SafeStopResult first = guard.Stop();
  EXPECT_TRUE(first.confirmed_zero) << first.message;
  guard.Command(control::CoilVector::Constant(rig_.num_coils(), 1.0), clock_.NowMicros());
  EXPECT_EQ(coils_.applied_command_A().cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(guard.Stop().commands, first.commands);
}

}  // namespace
}  // namespace magloc::runtime
