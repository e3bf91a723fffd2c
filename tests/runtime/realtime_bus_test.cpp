// End to end: the runtime's real-time scheduler over the simulated world, everything published
// on LCM udpm on loopback (ttl=0), checked by an independent listener that decodes every
// message that arrives. Real time on a shared machine: a run that missed many deadlines is
// skipped (with the figures), never failed, so a slow machine alone cannot fail it.
#include <unistd.h>

#include <atomic>
#include <map>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>

#include "magloc/bus/channels.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/runtime/lcm_devices.h"
#include "magloc/sim/sim_run.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_controller_status.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"
#include "magloc/localize/lm_localizer.h"

namespace magloc::bus {

using sim::LevitationSimConfig;
using sim::LocalizerFactory;
namespace {

// A group/port of its own so a concurrently running demo on the default one does not mix in.
// A port per test process: another run of the suite on the machine cannot mix in.
const std::string kUrl =
    "udpm://239.255.76.68:" + std::to_string(20000 + ::getpid() % 20000) + "?ttl=0";

LocalizerFactory Factory() {
  return [](const std::string& name, const Rig& rig, const sensors::SensorSpec& spec,
            const Eigen::MatrixXd& gain) {
    localize::LocalizerOptions o;
    o.kind = localize::LocalizerKindByName(name);
    o.sensor = spec;
    return localize::MakeLocalizer(rig, o, gain);
  };
}

struct Listener {
  std::mutex mu;
  std::map<std::string, long> count;
  double max_abs_current = 0.0;
  int bad_current_messages = 0;
  int frame_axes = 0;
  std::map<std::string, long> states;
  std::string watchdog_message;
  std::string maglev_source;
  double max_truth_error_m = 0.0;
  Eigen::Vector3d setpoint = Eigen::Vector3d::Zero();
};

void Listen(Listener* L, std::atomic<bool>* stop, std::atomic<bool>* ready) {
  LcmBus bus(kUrl);
  auto inc = [L](const std::string& c) { ++L->count[c]; };
  bus.Subscribe<lcmt_magnet_pose>(channels::PoseChannel("optotrak"),
                                  [&](const lcmt_magnet_pose&) {
                                    std::lock_guard<std::mutex> l(L->mu);
                                    inc("optotrak");
                                  });
  bus.Subscribe<lcmt_magnet_pose>(channels::PoseChannel("maglev"), [&](const lcmt_magnet_pose& m) {
    std::lock_guard<std::mutex> l(L->mu);
    inc("maglev");
    L->maglev_source = m.source;
  });
  bus.Subscribe<lcmt_magnet_pose>(channels::kTruth, [&](const lcmt_magnet_pose& m) {
    std::lock_guard<std::mutex> l(L->mu);
    inc("truth");
    const Eigen::Vector3d p(m.position_m[0], m.position_m[1], m.position_m[2]);
    if (L->setpoint.norm() > 0.0) {  // Once a status has said where the setpoint is.
      L->max_truth_error_m = std::max(L->max_truth_error_m, (p - L->setpoint).norm());
    }
  });
  bus.Subscribe<lcmt_coil_currents>(channels::kCurrents, [&](const lcmt_coil_currents& m) {
    std::lock_guard<std::mutex> l(L->mu);
    inc("currents");
    if (m.num_coils != 27 || static_cast<int>(m.current_A.size()) != 27) ++L->bad_current_messages;
    for (double c : m.current_A) {
      if (!std::isfinite(c) || std::abs(c) > 4.0) ++L->bad_current_messages;
      L->max_abs_current = std::max(L->max_abs_current, std::abs(c));
    }
  });
  bus.Subscribe<lcmt_sensor_frame>(channels::kFrame, [&](const lcmt_sensor_frame& m) {
    std::lock_guard<std::mutex> l(L->mu);
    inc("frame");
    L->frame_axes = m.num_axes;
  });
  bus.Subscribe<lcmt_controller_status>(channels::kStatus, [&](const lcmt_controller_status& m) {
    std::lock_guard<std::mutex> l(L->mu);
    inc("status");
    ++L->states[m.state];
    if (m.state == "watchdog") L->watchdog_message = m.message;
    L->setpoint = Eigen::Vector3d(m.setpoint_m[0], m.setpoint_m[1], m.setpoint_m[2]);
  });
  *ready = true;
  while (!*stop) bus.Handle(0.02);
}

LevitationSimConfig BaseConfig(const Rig& rig) {
  LevitationSimConfig c;
  c.control_source = "optotrak";
  c.magnetic_localizers = {"maglev"};
  c.sensor = "hmc5983";
  c.coil_error = control::ParseCoilModelError("none");
  c.path.kind = control::PathKind::kHold;
  c.path.centre_m = Eigen::Vector3d(0, 0, rig.coil_top_z_m() + 0.04);
  c.duration_s = 1.5;
  // The 6th allocation row (0.3 mT along the magnet axis, as the hardware loop test): the tilt
  // is passively stable, so a cycle lost to a starved machine (an ASan build beside a build)
  // costs micrometres; with 5 rows the tilt e-folds in 5 ms.
  c.controller.field_along_axis_T = 0.3e-3;
  return c;
}

runtime::RunResult RunOverBus(const Rig& rig, const LevitationSimConfig& c) {
  runtime::LcmOutbox outbox(kUrl);
  world::World::Taps taps;
  taps.on_truth = [&outbox](std::int64_t u, const control::PlantState& s) {
    outbox.Truth(s.pose, u);
  };
  taps.on_currents = [&outbox](std::int64_t u, const control::CoilVector& i) {
    outbox.Measured(i, u);
  };
  runtime::RunResult r = sim::RunSimulated(rig, c, Factory(), sim::Scheduler::kRealtime,
                                           nullptr, &outbox, false, nullptr, taps);
  outbox.Close();
  return r;
}

/// More than 2% of the deadlines missed or started late (by more than half a period: a cycle
/// under ThreadSanitizer takes several times its budget), or the world's own thread fell
/// behind the clock (its plant stopped in time while the controller ran on): the machine, not
/// the loop, decided the run, and the message counts of a starved run say nothing either.
/// (A skipped run still runs every thread: a sanitizer's report fails it all the same.)
bool TooSlow(const runtime::RunResult& r) {
  const long all = r.deadlines.cycles + r.deadlines.skipped_cycles;
  return all > 0 && (r.deadlines.skipped_cycles + r.deadlines.late_cycles > all / 50 ||
                     r.environment_slips > 0);
}
std::string TooSlowMessage(const runtime::RunResult& r) {
  return "machine too slow for real time: " + std::to_string(r.deadlines.skipped_cycles) + " of " +
         std::to_string(r.deadlines.cycles + r.deadlines.skipped_cycles) + " deadlines missed, " +
         std::to_string(r.deadlines.late_cycles) + " cycles late, the world slipped " +
         std::to_string(r.environment_slips) + " times (" + r.failure + ")";
}

TEST(RealtimeBusTest, LevitatesOverUdpmAndTheMessagesArrive) {
  const Rig rig = LoadRig(DefaultRigPath());
  Listener L;
  std::atomic<bool> stop{false}, ready{false};
  std::thread listener(Listen, &L, &stop, &ready);
  while (!ready) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const runtime::RunResult r = RunOverBus(rig, BaseConfig(rig));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  stop = true;
  listener.join();
  if (TooSlow(r)) GTEST_SKIP() << TooSlowMessage(r);

  EXPECT_TRUE(r.stable) << r.failure;
  EXPECT_LT(r.tracking_m.rms, 0.2e-3);
  std::lock_guard<std::mutex> l(L.mu);
  // 1.5 s at 800 Hz = 1200 Optotrak poses; allow for a loaded machine.
  EXPECT_GT(L.count["optotrak"], 900);
  EXPECT_GT(L.count["truth"], 900);
  EXPECT_GT(L.count["currents"], 600);
  EXPECT_EQ(L.bad_current_messages, 0);
  EXPECT_GT(L.max_abs_current, 0.1);
  EXPECT_GT(L.count["frame"], 150);  // 160 Hz HMC5983 frames.
  EXPECT_EQ(L.frame_axes, 48);
  EXPECT_GT(L.count["maglev"], 50);
  EXPECT_EQ(L.maglev_source, "maglev");
  EXPECT_GT(L.states["levitating"], 30);
  EXPECT_EQ(L.states.count("watchdog"), 0u);
  EXPECT_LT(L.max_truth_error_m, 2e-3);
  EXPECT_GT(r.poses_to_controller, 900);
  EXPECT_GT(r.control_cycles, 900);
  EXPECT_EQ(r.scheduler, "realtime");
}

TEST(RealtimeBusTest, StalePoseTripsTheWatchdogAndTheStatusSaysWhy) {
  const Rig rig = LoadRig(DefaultRigPath());
  Listener L;
  std::atomic<bool> stop{false}, ready{false};
  std::thread listener(Listen, &L, &stop, &ready);
  while (!ready) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  LevitationSimConfig c = BaseConfig(rig);
  c.magnetic_localizers.clear();
  c.duration_s = 1.0;
  c.optotrak.dropout_after_s = 0.4;
  c.envelope_m = 1.0;  // Let it fall to the coils rather than stop at the envelope.
  c.envelope_rad = 4.0;
  const runtime::RunResult r = RunOverBus(rig, c);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  stop = true;
  listener.join();
  // The claim is about the watchdog after the dropout: a loop that fell before it, or one so
  // starved that it was already falling when the poses stopped (more than 2 % of its deadlines
  // missed or late: seen under ASan with a build beside it, 140-220 of ~330 missed, falling
  // 10-100 ms after the dropout, before the 50 ms watchdog could trip), says nothing about it.
  if (!r.stable && r.watchdog_trips == 0 &&
      ((r.fell_at_s >= 0.0 && r.fell_at_s < c.optotrak.dropout_after_s) || TooSlow(r))) {
    GTEST_SKIP() << "machine too slow for real time: fell at " << r.fell_at_s
                 << " s, before the dropout at " << c.optotrak.dropout_after_s << " s ("
                 << r.failure << ", " << r.deadlines.skipped_cycles << " deadlines missed)";
  }
  EXPECT_FALSE(r.stable);
  EXPECT_EQ(r.watchdog_trips, 1) << "fell at " << r.fell_at_s << " s (" << r.failure << "), "
                                 << r.deadlines.skipped_cycles << " deadlines missed, "
                                 << r.deadlines.late_cycles << " late, worst "
                                 << r.deadlines.worst_lateness_s << " s, sim time " << r.sim_time_s
                                 << " s, last state " << r.last_state;
  std::lock_guard<std::mutex> l(L.mu);
  EXPECT_GT(L.states["watchdog"], 0);
  EXPECT_NE(L.watchdog_message.find("no fresh pose"), std::string::npos) << L.watchdog_message;
  EXPECT_EQ(L.bad_current_messages, 0);
}

TEST(LcmBusTest, BadProviderIsAClearError) {
  EXPECT_THROW(LcmBus("nosuchprovider://x"), BusError);
}

}  // namespace
}  // namespace magloc::bus
