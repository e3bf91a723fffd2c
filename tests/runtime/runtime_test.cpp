// The runtime's stages and schedulers over fake devices (simulated clocks, no plant), the
// simulated world's devices, and the real-time permission paths.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <map>
#include <mutex>
#include <vector>

#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"
#include "magloc/runtime/realtime.h"
#include "magloc/runtime/runtime.h"
#include "magloc/world/world.h"

namespace magloc::runtime {
namespace {

class FakeDriver final : public control::CoilDriver {
 public:
  explicit FakeDriver(int n) : n_(n) {}
  int num_coils() const override { return n_; }
  void Command(const control::CoilVector&, std::int64_t utime) override {
    std::lock_guard<std::mutex> lock(m_);
    utimes.push_back(utime);
  }
  const control::DriverFaults& faults() const override { return faults_; }
  std::vector<std::int64_t> utimes;

 private:
  int n_;
  std::mutex m_;
  control::DriverFaults faults_;
};

/// Time moves only when someone sleeps: to the target, plus a scripted delay on chosen calls.
class ScriptedClock final : public devices::Clock {
 public:
  std::int64_t NowMicros() override { return now_.load(); }
  void SleepUntilMicros(std::int64_t utime) override {
    const long call = calls_++;
    std::int64_t t = std::max(now_.load(), utime);
    const auto it = extra_us.find(call);
    if (it != extra_us.end()) t += it->second;
    now_ = t;
  }
  std::map<long, std::int64_t> extra_us;

 private:
  std::atomic<std::int64_t> now_{1'000'000};
  std::atomic<long> calls_{0};
};

/// The Optotrak at the setpoint, stamped with the clock's time.
class FakeTracker final : public control::Tracker {
 public:
  FakeTracker(devices::Clock* clock, Eigen::Vector3d p) : clock_(clock), p_(std::move(p)) {}
  // A 1 kHz tracker: a new pose once a millisecond has passed (a new pose on every new
  // microsecond never runs dry when one read takes longer than that, as under a sanitizer).
  bool Read(localize::PoseEstimate* out, double) override {
    const std::int64_t now = clock_->NowMicros();
    if (last_ >= 0 && now - last_ < 1000) return false;
    out->utime_sample = now;
    last_ = now;
    out->pose.position_m = p_;
    out->pose.direction = Eigen::Vector3d::UnitZ();
    out->status = localize::EstimateStatus::kOk;
    return true;
  }
  std::string Describe() const override { return "fake"; }

 private:
  devices::Clock* clock_;
  Eigen::Vector3d p_;
  std::int64_t last_ = -1;
};

RuntimeConfig HoldConfig(const Rig& rig) {
  RuntimeConfig c;
  c.path.kind = control::PathKind::kHold;
  c.path.centre_m = Eigen::Vector3d(0, 0, rig.coil_top_z_m() + 0.04);
  c.realtime.enabled = false;
  return c;
}

class RuntimeTest : public ::testing::Test {
 protected:
  RuntimeTest()
      : rig_(LoadRig(DefaultRigPath())),
        coils_(std::make_shared<const physics::CoilArrayField>(physics::MakeCoilArray(rig_))) {}
  Rig rig_;
  std::shared_ptr<const physics::CoilArrayField> coils_;
};

TEST_F(RuntimeTest, RealtimeSkipsMissedDeadlinesInsteadOfCatchingUp) {
  ScriptedClock clock;
  FakeDriver driver(rig_.num_coils());
  RuntimeConfig cfg = HoldConfig(rig_);
  cfg.duration_s = 0.5;  // 400 deadlines at 800 Hz
  FakeTracker tracker(&clock, cfg.path.centre_m);
  // The 100th sleep oversleeps by 10.6 periods (a busy machine).
  const std::int64_t period = 1250;
  clock.extra_us[100] = 10 * period + 750;
  Devices d;
  d.clock = &clock;
  d.coils = &driver;
  d.tracker = &tracker;
  Runtime rt(rig_, coils_, cfg, d, {});
  const RunResult r = rt.RunRealtime(nullptr);
  EXPECT_TRUE(r.stable) << r.failure;
  EXPECT_EQ(r.deadlines.skipped_cycles, 10);
  EXPECT_EQ(r.deadlines.late_cycles, 1);
  EXPECT_NEAR(r.deadlines.worst_lateness_s, 750e-6, 1e-9);
  EXPECT_NEAR(r.deadlines.late_threshold_s, 625e-6, 1e-9);
  EXPECT_NEAR(static_cast<double>(r.deadlines.cycles + r.deadlines.skipped_cycles), 400.0, 1.0);
  // One command per cycle run, never two back to back: the late cycle is followed by the next
  // deadline, not by a burst of catch-up cycles on stale state.
  ASSERT_EQ(static_cast<long>(driver.utimes.size()), r.deadlines.cycles);
  for (std::size_t i = 1; i < driver.utimes.size(); ++i) {
    EXPECT_GE(driver.utimes[i] - driver.utimes[i - 1], period / 4) << "cycle " << i;
  }
}

TEST_F(RuntimeTest, RealtimeWithoutDelaysMeetsEveryDeadline) {
  ScriptedClock clock;
  FakeDriver driver(rig_.num_coils());
  RuntimeConfig cfg = HoldConfig(rig_);
  cfg.duration_s = 0.25;
  FakeTracker tracker(&clock, cfg.path.centre_m);
  Devices d;
  d.clock = &clock;
  d.coils = &driver;
  d.tracker = &tracker;
  Runtime rt(rig_, coils_, cfg, d, {});
  const RunResult r = rt.RunRealtime(nullptr);
  EXPECT_EQ(r.deadlines.skipped_cycles, 0);
  EXPECT_EQ(r.deadlines.late_cycles, 0);
  EXPECT_EQ(r.deadlines.worst_lateness_s, 0.0);
  EXPECT_NEAR(r.deadlines.measured_rate_hz, 800.0, 4.0);
  EXPECT_EQ(r.poses_to_controller, r.deadlines.cycles);
}

/// A frame every 4 steps of 1 ms; the IMU's direction is a known function of time.
class FakeEnv final : public devices::Environment, public sensors::SensorArray,
                      public devices::DirectionSource, public devices::CurrentMonitor {
 public:
  std::int64_t step_us() const override { return 1000; }
  std::int64_t utime() const override { return t_.load(); }
  // A frame whenever the time enters a new 4 ms slot: after a resynchronization (a real-time
  // environment that fell behind the clock jumps to it) the next slot still gets its frame.
  void Sample() override {
    const std::int64_t slot = t_.load() / 4000;
    if (slot != last_slot_) {
      last_slot_ = slot;
      std::lock_guard<std::mutex> lock(m_);
      pending_ = true;
      frame_.Reset(16, t_.load());
      frame_.window_us = window_us_;
    }
  }
  void Integrate() override { t_ += 1000; }
  void Resync(std::int64_t u) override {
    if (u > t_.load()) t_ = u;
  }
  int num_sensors() const override { return 16; }
  sensors::ReadStatus Read(sensors::SensorFrame* f, double timeout_s) override {
    for (int i = 0; i < 2; ++i) {
      {
        std::lock_guard<std::mutex> lock(m_);
        if (pending_) {
          *f = frame_;
          pending_ = false;
          return sensors::ReadStatus::kOk;
        }
      }
      if (timeout_s > 0.0) usleep(static_cast<useconds_t>(std::min(timeout_s, 0.002) * 1e6));
    }
    return sensors::ReadStatus::kTimeout;
  }
  std::string Describe() const override { return "fake env"; }
  static Eigen::Vector3d Direction(std::int64_t u) {
    const double a = 1e-6 * static_cast<double>(u);
    return Eigen::Vector3d(0.1 * std::sin(a), 0.1 * std::cos(a), 1.0).normalized();
  }
  bool DirectionAt(std::int64_t u, Eigen::Vector3d* d) override {
    *d = Direction(u);
    return true;
  }
  /// 0.5 A on every coil; coils 1 and 2 carry the interval asked for (ms since the epoch).
  bool Currents(std::int64_t from, std::int64_t to, Eigen::VectorXd* c) override {
    *c = Eigen::VectorXd::Constant(27, 0.5);
    (*c)[1] = 1e-3 * static_cast<double>(from - epoch_);
    (*c)[2] = 1e-3 * static_cast<double>(to - epoch_);
    return true;
  }
  void set_utime(std::int64_t u) {
    t_ = u;
    epoch_ = u;
  }
  void set_window_us(std::int64_t w) { window_us_ = w; }

 private:
  std::atomic<std::int64_t> t_{0};
  std::int64_t epoch_ = 0, window_us_ = 0;
  std::int64_t last_slot_ = -1;  ///< Touched by the environment's thread only.
  std::mutex m_;
  bool pending_ = false;
  sensors::SensorFrame frame_;
};

/// Records what the stage hands a localizer.
class RecordingLocalizer final : public localize::Localizer {
 public:
  struct Seen {
    std::int64_t utime;
    Eigen::Vector3d given;
    double current0;
    double from_ms, to_ms;  ///< The current interval the stage asked for (FakeEnv).
  };
  explicit RecordingLocalizer(std::vector<Seen>* seen) : seen_(seen) {}
  std::string name() const override { return "given-orientation"; }
  localize::PoseEstimate Solve(const localize::LocalizerInput& in) override {
    seen_->push_back({in.frame->utime_sample, *in.given_direction, (*in.currents_A)[0],
                      (*in.currents_A)[1], (*in.currents_A)[2]});
    localize::PoseEstimate e;
    e.status = localize::EstimateStatus::kOk;
    e.pose.position_m = Eigen::Vector3d(0, 0, 0.08);
    return e;
  }
  void Reset() override {}

 private:
  std::vector<Seen>* seen_;
};

// The real-time variant runs on the wall clock (its scheduler's threads sleep on it), but its
// claim is about what reaches the localizer, not about time: on a machine so busy (a sanitizer
// build beside other tests) that no frame reached the localizer within the run, it runs again,
// longer, up to 3.2 s. It fails only if no run ever solved a frame, or if one got a wrong input.
TEST_F(RuntimeTest, BothSchedulersGiveTheLocalizerTheImuDirectionAtTheFrameTime) {
  for (const bool realtime : {false, true}) {
    SCOPED_TRACE(realtime ? "realtime" : "lockstep");
    for (double duration_s = 0.2;; duration_s *= 4.0) {
      FakeEnv env;
      FakeDriver driver(rig_.num_coils());
      std::vector<RecordingLocalizer::Seen> seen;
      std::vector<NamedLocalizer> locs;
      locs.push_back({"given-orientation", std::make_unique<RecordingLocalizer>(&seen)});
      RuntimeConfig cfg = HoldConfig(rig_);
      cfg.duration_s = duration_s;
      devices::SimClock sim_clock;
      devices::WallClock wall_clock;
      Devices d;
      d.clock = realtime ? static_cast<devices::Clock*>(&wall_clock) : &sim_clock;
      FakeTracker tracker(d.clock, cfg.path.centre_m);
      d.coils = &driver;
      d.tracker = &tracker;
      d.sensors = &env;
      d.imu = &env;
      d.currents = &env;
      if (realtime) env.set_utime(wall_clock.NowMicros());
      Runtime rt(rig_, coils_, cfg, d, std::move(locs));
      const RunResult r = realtime ? rt.RunRealtime(&env) : rt.RunLockstep(&env, &sim_clock);
      if (realtime && seen.empty() && duration_s < 3.0) continue;
      ASSERT_FALSE(seen.empty()) << "run " << duration_s << " s: " << r.frames << " frames, "
                                 << r.control_cycles << " control cycles, wall " << r.wall_time_s
                                 << " s, environment slips " << r.environment_slips << ", failure '"
                                 << r.failure << "'";
      for (const auto& s : seen) {
        EXPECT_EQ((s.given - FakeEnv::Direction(s.utime)).norm(), 0.0);
        EXPECT_EQ(s.current0, 0.5);
      }
      EXPECT_EQ(r.localizers.at("given-orientation").estimates, static_cast<long>(seen.size()));
      break;
    }
  }
}

TEST_F(RuntimeTest, TheLocalizerGetsTheCurrentsAveragedOverTheFramesWindow) {
  for (const bool latest : {false, true}) {
    SCOPED_TRACE(latest ? "latest" : "window");
    FakeEnv env;
    env.set_window_us(2000);  // frames stamped at their window's centre
    FakeDriver driver(rig_.num_coils());
    std::vector<RecordingLocalizer::Seen> seen;
    std::vector<NamedLocalizer> locs;
    locs.push_back({"given-orientation", std::make_unique<RecordingLocalizer>(&seen)});
    RuntimeConfig cfg = HoldConfig(rig_);
    cfg.duration_s = 0.05;
    cfg.localizer_latest_currents = latest;
    devices::SimClock clock;
    Devices d;
    d.clock = &clock;
    FakeTracker tracker(d.clock, cfg.path.centre_m);
    d.coils = &driver;
    d.tracker = &tracker;
    d.sensors = &env;
    d.currents = &env;
    Runtime rt(rig_, coils_, cfg, d, std::move(locs));
    rt.RunLockstep(&env, &clock);
    ASSERT_GT(seen.size(), 5u);
    for (const auto& s : seen) {
      const double centre_ms = 1e-3 * static_cast<double>(s.utime);
      if (latest) {  // the currents when the frame is solved (it arrives at its stamp here)
        EXPECT_EQ(s.from_ms, centre_ms);
        EXPECT_EQ(s.to_ms, centre_ms);
      } else {
        EXPECT_EQ(s.from_ms, centre_ms - 1.0);
        EXPECT_EQ(s.to_ms, centre_ms + 1.0);
      }
      EXPECT_EQ(s.current0, 0.5);
    }
  }
  // The lab's eddy model must be a time constant in [0, 100 ms].
  RuntimeConfig bad = HoldConfig(rig_);
  bad.eddy_model_tau_s = -1e-3;
  EXPECT_NE(bad.Validate().find("eddy_model_tau_s"), std::string::npos);
}

TEST_F(RuntimeTest, WithoutAnImuTheGivenDirectionIsTheSetpointDirection) {
  FakeEnv env;
  FakeDriver driver(rig_.num_coils());
  std::vector<RecordingLocalizer::Seen> seen;
  std::vector<NamedLocalizer> locs;
  locs.push_back({"given-orientation", std::make_unique<RecordingLocalizer>(&seen)});
  RuntimeConfig cfg = HoldConfig(rig_);
  cfg.duration_s = 0.05;
  cfg.path.direction = Eigen::Vector3d(0.0, 0.6, 0.8);
  devices::SimClock clock;
  FakeTracker tracker(&clock, cfg.path.centre_m);
  Devices d;
  d.clock = &clock;
  d.coils = &driver;
  d.tracker = &tracker;
  d.sensors = &env;
  d.currents = &env;
  Runtime rt(rig_, coils_, cfg, d, std::move(locs));
  rt.RunLockstep(&env, &clock);
  ASSERT_FALSE(seen.empty());
  for (const auto& s : seen) EXPECT_LT((s.given - Eigen::Vector3d(0, 0.6, 0.8)).norm(), 1e-12);
}

TEST_F(RuntimeTest, ConfigAndDevicesAreValidatedOnceWithTheKeyThatIsWrong) {
  FakeDriver driver(rig_.num_coils());
  devices::SimClock clock;
  Devices d;
  d.clock = &clock;
  d.coils = &driver;
  RuntimeConfig cfg = HoldConfig(rig_);
  auto message = [&](const RuntimeConfig& c, const Devices& dv,
                     std::vector<NamedLocalizer> l) -> std::string {
    try {
      Runtime rt(rig_, coils_, c, dv, std::move(l));
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message(cfg, d, {}).find("tracker"), std::string::npos);  // follows optotrak
  RuntimeConfig bad = cfg;
  bad.duration_s = -1;
  EXPECT_NE(message(bad, d, {}).find("duration_s"), std::string::npos);
  bad = cfg;
  bad.controller.rate_hz = 0;
  EXPECT_NE(message(bad, d, {}).find("controller: rate_hz"), std::string::npos);
  bad = cfg;
  bad.control_source = "maglev";
  EXPECT_NE(message(bad, d, {}).find("neither the tracker nor a localizer"), std::string::npos);
  FakeDriver wrong(3);
  Devices dw = d;
  dw.coils = &wrong;
  EXPECT_NE(message(cfg, dw, {}).find("coil driver has 3 coils"), std::string::npos);
}

TEST(RealtimeTest, LatenessHistogramQuantiles) {
  LatenessHistogram h;
  for (int i = 0; i < 99; ++i) h.Add(5e-6);
  h.Add(3e-3);
  EXPECT_NEAR(h.Quantile(0.5), 10e-6, 1e-12);
  EXPECT_NEAR(h.Quantile(1.0), 3.01e-3, 1e-9);
  EXPECT_EQ(h.count(), 100);
}

// The permission paths, in a child process (its scheduling changes must not leak): as root
// SCHED_FIFO and mlockall succeed; as an unprivileged user they fail with a one-line reason.
TEST(RealtimeTest, FifoAndMemoryLockWherePermittedAndAReasonWhereNot) {
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    int code = 0;
    std::string why;
    if (kSanitizerBuild) {
      // Never real-time priority under a sanitizer (realtime.h says why), root or not.
      if (SetThreadFifo(10, &why) || why.find("sanitizer") == std::string::npos) code |= 1;
      if (LockMemory(&why) || why.find("sanitizer") == std::string::npos) code |= 2;
      _exit(code);
    }
    if (geteuid() == 0) {
      if (!SetThreadFifo(10, &why)) code |= 1;
      if (!LockMemory(&why)) code |= 2;
      UnlockMemory();
      sched_param p{};
      p.sched_priority = 0;
      pthread_setschedparam(pthread_self(), SCHED_OTHER, &p);
      if (setuid(65534) != 0) _exit(64);
    }
    why.clear();
    if (SetThreadFifo(10, &why)) code |= 4;
    if (why.find("SCHED_FIFO") == std::string::npos || why.find('\n') != std::string::npos) {
      code |= 8;
    }
    _exit(code);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "bits: 1 root FIFO, 2 root mlock, 4 user FIFO allowed, "
                                       "8 reason missing";
}

// ---- The simulated world's devices -----------------------------------------------------------

world::WorldConfig QuietWorld(const Rig& rig) {
  world::WorldConfig w;
  w.coil_error = control::ParseCoilModelError("none");
  w.initial.pose.position_m = Eigen::Vector3d(0, 0, rig.coil_top_z_m() + 0.04);
  return w;
}

TEST(WorldTest, TheMagnetRestsUntilTheFirstCommandAndFramesFollowTheSensorRate) {
  const Rig rig = LoadRig(DefaultRigPath());
  world::World w(rig, QuietWorld(rig));
  const Eigen::Vector3d p0 = w.state().pose.position_m;
  long frames = 0, poses = 0;
  sensors::SensorFrame f;
  localize::PoseEstimate e;
  for (int n = 0; n <= 8000; ++n) {  // 1 s at 125 us
    w.Sample();
    if (w.sensor_array().Read(&f, 0.0) == sensors::ReadStatus::kOk) ++frames;
    if (w.tracker().Read(&e, 0.0)) ++poses;
    w.Integrate();
  }
  EXPECT_EQ((w.state().pose.position_m - p0).norm(), 0.0);  // in the launch fixture
  // hmc5983: a conversion every 6.25 ms (160 Hz) from t = 0, each complete 6 ms later.
  EXPECT_EQ(frames, 160);
  EXPECT_EQ(poses, 801);   // Optotrak 800 Hz
  w.coil_driver().Command(control::CoilVector::Zero(rig.num_coils()), w.utime());
  for (int n = 0; n < 800; ++n) {
    w.Sample();
    w.Integrate();
  }
  // Released with no current: it falls under gravity (0.5 g t^2 = 49 mm in 0.1 s).
  EXPECT_NEAR(p0.z() - w.state().pose.position_m.z(), 0.5 * 9.81 * 0.01, 2e-4);
}

// The coil test's plants: a held magnet stays in its fixture under the coils' commands (a
// free one, the control, falls), an absent one has no field and no Optotrak pose. The field at
// a sensor is checked against the magnet's closed form (the free world minus the absent one).
TEST(WorldTest, AHeldMagnetStaysPutAndAnAbsentOneHasNoFieldAndNoPose) {
  const Rig rig = LoadRig(DefaultRigPath());
  world::WorldConfig base = QuietWorld(rig);
  base.sensors_enabled = false;
  base.plant.background_field_T.setZero();
  std::map<std::string, Eigen::Vector3d> moved, field;
  std::map<std::string, long> poses;
  for (const auto& [name, mode] : std::vector<std::pair<std::string, world::WorldConfig::Magnet>>{
           {"free", world::WorldConfig::Magnet::kFree},
           {"held", world::WorldConfig::Magnet::kHeld},
           {"absent", world::WorldConfig::Magnet::kAbsent}}) {
    world::WorldConfig c = base;
    c.magnet = mode;
    world::World w(rig, c);
    const Eigen::Vector3d p0 = w.state().pose.position_m;
    control::CoilVector I = control::CoilVector::Zero(rig.num_coils());
    I[13] = 0.8;  // the centre coil
    w.coil_driver().Command(I, w.utime());
    localize::PoseEstimate e;
    for (int n = 0; n < 800; ++n) {  // 0.1 s
      w.Sample();
      if (w.tracker().Read(&e, 0.0)) ++poses[name];
      w.Integrate();
    }
    moved[name] = w.state().pose.position_m - p0;
    field[name] = w.FieldAtSensor(5);
  }
  EXPECT_GT(moved["free"].norm(), 1e-3);
  EXPECT_EQ(moved["held"].norm(), 0.0);
  EXPECT_EQ(poses["absent"], 0);
  EXPECT_EQ(poses["held"], 80);  // 800 Hz, steps 0, 10, ..., 790
  // Same currents in both: the difference is the magnet's field at sensor 5, in its axes.
  MagnetPose at;
  at.position_m = base.initial.pose.position_m;
  at.direction = base.initial.pose.direction;
  const SensorSite& site = rig.sensors[5];
  const Eigen::Vector3d magnet =
      site.axes *
      physics::DipoleField(rig.magnet.Moment_Am2() * at.direction, at.position_m, site.position_m);
  EXPECT_LT((field["held"] - field["absent"] - magnet).norm(), 0.02 * magnet.norm());
  EXPECT_GT(magnet.norm(), 1e-6);
  world::WorldConfig bad = base;
  bad.magnet = world::WorldConfig::Magnet::kAbsent;
  bad.sensors_enabled = true;
  EXPECT_NE(bad.Validate().find("magnet: absent"), std::string::npos);
}

TEST(WorldTest, TheCurrentMonitorAndTheTruthKeepATimeStampedHistory) {
  const Rig rig = LoadRig(DefaultRigPath());
  world::WorldConfig cfg = QuietWorld(rig);
  cfg.sensors_enabled = false;
  world::World w(rig, cfg);
  w.set_epoch_us(5'000'000);
  control::CoilVector c = control::CoilVector::Zero(rig.num_coils());
  c[0] = 1.0;
  w.coil_driver().Command(c, w.utime());
  for (int n = 0; n < 400; ++n) {  // 50 ms
    w.Sample();
    w.Integrate();
  }
  Eigen::VectorXd now, early, mean;
  ASSERT_TRUE(w.current_monitor().Currents(5'050'000, 5'050'000, &now));
  ASSERT_TRUE(w.current_monitor().Currents(5'000'625, 5'000'625, &early));
  ASSERT_TRUE(w.current_monitor().Currents(5'000'000, 5'050'000, &mean));
  EXPECT_NEAR(now[0], 1.0, 0.02);             // settled through the amplifier
  EXPECT_LT(early[0], now[0]);                // still rising early on (latency, L/R)
  EXPECT_GT(mean[0], early[0]);
  EXPECT_LT(mean[0], now[0]);
  EXPECT_EQ(now[1], 0.0);
  MagnetPose t0, t1;
  ASSERT_TRUE(w.truth().TruthAt(5'000'000, &t0));
  ASSERT_TRUE(w.truth().TruthAt(5'049'875, &t1));
  EXPECT_EQ(t0.position_m, cfg.initial.pose.position_m);
  EXPECT_LT(t1.position_m.z(), t0.position_m.z());  // released, falling
  // Blocking reads time out when nothing is due, and end when the world closes.
  sensors::SensorFrame f;
  EXPECT_EQ(w.sensor_array().Read(&f, 0.01), sensors::ReadStatus::kTimeout);
  w.Close();
  EXPECT_EQ(w.sensor_array().Read(&f, 1.0), sensors::ReadStatus::kEnd);
}

TEST(WorldTest, FramesAverageTheirConversionWindowAndTheMonitorGivesItsCurrents) {
  const Rig rig = LoadRig(DefaultRigPath());
  for (const bool instant : {false, true}) {
    SCOPED_TRACE(instant ? "instant" : "window");
    world::WorldConfig cfg = QuietWorld(rig);
    cfg.sensor = "future";  // 1 ms window, 1 kHz
    cfg.sensor_timing = instant ? sensors::SensorTiming::kInstant : sensors::SensorTiming::kWindow;
    cfg.amplifier_errors = sensors::AmplifierErrorModel();
    world::World w(rig, cfg);
    std::vector<sensors::SensorFrame> frames;
    std::vector<std::int64_t> arrived;
    sensors::SensorFrame f;
    control::CoilVector c = control::CoilVector::Zero(rig.num_coils());
    for (int n = 0; n < 160; ++n) {  // 20 ms; coil 0 driven from 5 ms
      if (n == 40) {
        c[0] = 2.0;
        w.coil_driver().Command(c, w.utime());
      }
      w.Sample();
      if (w.sensor_array().Read(&f, 0.0) == sensors::ReadStatus::kOk) {
        frames.push_back(f);
        arrived.push_back(w.utime());
      }
      w.Integrate();
    }
    ASSERT_GE(frames.size(), 19u);
    for (std::size_t k = 0; k < frames.size(); ++k) {
      if (instant) {
        EXPECT_EQ(frames[k].window_us, 0);
        EXPECT_EQ(frames[k].utime_sample, arrived[k]);
      } else {
        EXPECT_EQ(frames[k].window_us, 1000);
        EXPECT_EQ(frames[k].utime_sample + 500, arrived[k]);  // ready at the window's end
      }
    }
    // The monitor's window mean of a rising current lies between its ends (exact means of
    // the linear pieces), and equals the instant value when the window is empty.
    Eigen::VectorXd a, b, m;
    ASSERT_TRUE(w.current_monitor().Currents(6000, 6000, &a));
    ASSERT_TRUE(w.current_monitor().Currents(7000, 7000, &b));
    ASSERT_TRUE(w.current_monitor().Currents(6000, 7000, &m));
    EXPECT_GT(b[0], a[0]);
    EXPECT_GT(m[0], a[0]);
    EXPECT_LT(m[0], b[0]);
  }
}

TEST(WorldTest, InvalidConfigsSayWhichKey) {
  const Rig rig = LoadRig(DefaultRigPath());
  world::WorldConfig cfg = QuietWorld(rig);
  cfg.plant_dt_s = 0.01;
  EXPECT_NE(cfg.Validate().find("plant_dt_s"), std::string::npos);
  cfg = QuietWorld(rig);
  cfg.sensor = "nope";
  EXPECT_NE(cfg.Validate().find("sensor"), std::string::npos);
  cfg = QuietWorld(rig);
  cfg.frames.period_s = -0.01;
  EXPECT_NE(cfg.Validate().find("frames"), std::string::npos);
  cfg = QuietWorld(rig);
  cfg.eddy_tau_s = -1e-3;
  EXPECT_NE(cfg.Validate().find("eddy_tau_s"), std::string::npos);
  cfg = QuietWorld(rig);
  cfg.amplifier_errors.ripple_A = -1.0;
  EXPECT_NE(cfg.Validate().find("ripple"), std::string::npos);
  EXPECT_THROW(world::World(rig, cfg), std::invalid_argument);
}

}  // namespace
}  // namespace magloc::runtime
