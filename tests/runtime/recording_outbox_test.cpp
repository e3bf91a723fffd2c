// runtime::RecordingOutbox: every call from every thread reaches the log, in each thread's
// order, decodable; a clean Stop() commits the log, a full disk is reported, and the calls are
// passed on to the bus outbox as well.
#include "magloc/runtime/recording_outbox.h"

#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "magloc/bus/channels.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/bus/recording.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"

namespace magloc::runtime {
namespace {

std::string TempDir() {
  char tmpl[] = "/tmp/magloc_recout_XXXXXX";
  const char* d = ::mkdtemp(tmpl);
  return d == nullptr ? std::string() : std::string(d);
}

localize::PoseEstimate Estimate(std::int64_t utime, double x) {
  localize::PoseEstimate e;
  e.utime_sample = utime;
  e.pose.position_m = Eigen::Vector3d(x, 0.0, 0.08);
  e.pose.direction = Eigen::Vector3d::UnitZ();
  e.status = localize::EstimateStatus::kOk;
  return e;
}

TEST(RecordingOutboxTest, EveryCallFromEveryThreadReachesTheLogInEachThreadsOrder) {
  const std::string dir = TempDir();
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/run.lcmlog";
  constexpr int kPerThread = 3000;
  {
    RecordingOutbox rec(path, nullptr);
    std::vector<std::thread> threads;
    // Four producers at once, as the runtime's sensor, localizer, controller and world threads.
    threads.emplace_back([&] {
      for (int k = 0; k < kPerThread; ++k) rec.Pose("maglev", Estimate(k, 1e-6 * k));
    });
    threads.emplace_back([&] {
      for (int k = 0; k < kPerThread; ++k) {
        rec.Measured(control::CoilVector::Constant(27, 0.001 * k), k);
      }
    });
    threads.emplace_back([&] {
      for (int k = 0; k < kPerThread; ++k) {
        rec.Commanded(control::CoilVector::Constant(27, -0.001 * k), k, k % 2 == 0);
      }
    });
    threads.emplace_back([&] {
      for (int k = 0; k < kPerThread; ++k) {
        MagnetPose p;
        p.position_m = Eigen::Vector3d(0, 0, 1e-6 * k);
        rec.Truth(p, k);
      }
    });
    for (std::thread& t : threads) t.join();
    EXPECT_EQ(rec.events(), 4 * kPerThread);
    rec.Stop();
  }
  bus::LogReader reader(path);
  bus::LogEventView ev;
  std::map<std::string, int> next;  // per channel: the k expected next
  int bad = 0;
  while (reader.Next(&ev)) {
    int& k = next[ev.channel];
    if (ev.channel == bus::channels::kCurrentsMeasured || ev.channel == bus::channels::kCurrents) {
      magloc::lcmt_coil_currents m;
      ASSERT_GE(m.decode(ev.data, 0, ev.size), 0);
      const double want = (ev.channel == bus::channels::kCurrents ? -0.001 : 0.001) * k;
      if (m.utime != k || std::abs(m.current_A[0] - want) > 1e-12) ++bad;
    } else {
      magloc::lcmt_magnet_pose m;
      ASSERT_GE(m.decode(ev.data, 0, ev.size), 0) << ev.channel;
      const double got = ev.channel == bus::channels::kTruth ? m.position_m[2] : m.position_m[0];
      if (m.utime_sample != k || std::abs(got - 1e-6 * k) > 1e-15) ++bad;
    }
    if (ev.utime != k) ++bad;  // event time = the message's time
    ++k;
  }
  EXPECT_TRUE(reader.report().complete);
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(next[bus::PoseChannel("maglev")], kPerThread);
  EXPECT_EQ(next[bus::channels::kCurrentsMeasured], kPerThread);
  EXPECT_EQ(next[bus::channels::kCurrents], kPerThread);
  EXPECT_EQ(next[bus::channels::kTruth], kPerThread);
  EXPECT_EQ(std::system(("rm -rf '" + dir + "'").c_str()), 0);
}

TEST(RecordingOutboxTest, WithoutStopTheLogIsKeptAsPartialAndTheTargetUntouched) {
  const std::string dir = TempDir();
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/run.lcmlog";
  {
    RecordingOutbox rec(path, nullptr);
    for (int k = 0; k < 10; ++k) rec.Pose("optotrak", Estimate(k, 0.0));
  }
  EXPECT_NE(::access(path.c_str(), F_OK), 0);
  const std::string partial = bus::LiveLog::PartialPath(path);
  ASSERT_EQ(::access(partial.c_str(), F_OK), 0);
  bus::LogReader reader(partial);
  bus::LogEventView ev;
  int n = 0;
  while (reader.Next(&ev)) ++n;
  EXPECT_EQ(n, 10);
  EXPECT_EQ(std::system(("rm -rf '" + dir + "'").c_str()), 0);
}

TEST(RecordingOutboxTest, AFullDiskIsReportedByStop) {
  if (::access("/dev/full", W_OK) != 0) GTEST_SKIP() << "no /dev/full here";
  RecordingOutbox rec("/dev/full", nullptr, "--record");
  for (int k = 0; k < 5000; ++k) rec.Pose("maglev", Estimate(k, 0.0));  // beyond stdio's buffers
  try {
    rec.Stop();
    ADD_FAILURE() << "Stop() did not report the full disk";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("--record"), std::string::npos) << e.what();
  }
}

// Forwarding over udpm on loopback (a port per test process): the bus outbox publishes what
// the recorder is given.
TEST(RecordingOutboxTest, CallsArePassedOnToTheBus) {
  const std::string url =
      "udpm://239.255.76.69:" + std::to_string(20000 + ::getpid() % 20000) + "?ttl=0";
  const std::string dir = TempDir();
  ASSERT_FALSE(dir.empty());
  bus::LcmBus listener(url);
  std::atomic<int> got{0};
  std::atomic<std::int64_t> sample{-1};
  listener.Subscribe<magloc::lcmt_magnet_pose>(bus::PoseChannel("maglev"),
                                               [&](const magloc::lcmt_magnet_pose& m) {
                                                 sample = m.utime_sample;
                                                 ++got;
                                               });
  {
    LcmOutbox out(url);
    RecordingOutbox rec(dir + "/run.lcmlog", &out);
    rec.Pose("maglev", Estimate(77, 0.01));
    rec.Stop();
    out.Close();
  }
  for (int k = 0; k < 50 && got == 0; ++k) listener.Handle(0.1);
  EXPECT_EQ(got.load(), 1);
  EXPECT_EQ(sample.load(), 77);
  EXPECT_EQ(std::system(("rm -rf '" + dir + "'").c_str()), 0);
}

}  // namespace
}  // namespace magloc::runtime
