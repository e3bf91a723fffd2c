// Folding bus messages into the viewer state, log replay (seek, step, truncated logs) and the
// live receiver over a real udpm bus on loopback.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "known_scene.h"
#include "magloc/viewer/sources.h"
#include "magloc/viewer/viewer_state.h"

namespace magloc::viewer {
namespace {

template <typename Msg>
std::vector<std::uint8_t> Encode(const Msg& m) {
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(m.getEncodedSize()));
  m.encode(buf.data(), 0, static_cast<int>(buf.size()));
  return buf;
}

template <typename Msg>
bool Apply(ViewerState* s, const std::string& channel, const Msg& m, std::int64_t t) {
  const auto buf = Encode(m);
  return ApplyMessage(s, channel, buf.data(), static_cast<int>(buf.size()), t);
}

std::string TempDir() {
  char tmpl[] = "/tmp/magloc_viewer_test_XXXXXX";
  const char* d = mkdtemp(tmpl);
  return d != nullptr ? std::string(d) : std::string("/tmp");
}

class ViewerStateTest : public ::testing::Test {
 protected:
  Rig rig_ = LoadRig(DefaultRigPath());
};

TEST_F(ViewerStateTest, FrameKeepsOnlyTheLatestAndItsSaturatedAxes) {
  const testing::KnownScene scene = testing::MakeKnownScene(rig_);
  ViewerState s;
  auto f1 = testing::MakeFrame(rig_, scene, 1000, 1);
  auto f2 = testing::MakeFrame(rig_, scene, 2000, 2);
  f2.field_T[0] = 1.25e-4;
  ASSERT_TRUE(Apply(&s, kChannelFrame, f1, 1000));
  ASSERT_TRUE(Apply(&s, kChannelFrame, f2, 2000));
  EXPECT_EQ(s.frame.sequence, 2);
  EXPECT_DOUBLE_EQ(s.frame.field_T[0], 1.25e-4);
  EXPECT_EQ(s.frame.rate.count(), 2);
  ASSERT_EQ(s.frame.valid.size(), 48u);
  EXPECT_FALSE(s.frame.valid[3 * 5 + 2]);  // the known scene's saturated axis
  EXPECT_TRUE(s.frame.valid[0]);
  EXPECT_EQ(s.messages, 2);
}

TEST_F(ViewerStateTest, BadMessagesAreCountedNotApplied) {
  const testing::KnownScene scene = testing::MakeKnownScene(rig_);
  ViewerState s;
  ASSERT_TRUE(Apply(&s, kChannelFrame, testing::MakeFrame(rig_, scene, 1000, 7), 1000));
  const std::uint8_t junk[5] = {1, 2, 3, 4, 5};
  EXPECT_FALSE(ApplyMessage(&s, kChannelFrame, junk, 5, 2000));
  EXPECT_FALSE(ApplyMessage(&s, "MAGLOC_POSE_DIPOLE", junk, 5, 2000));
  EXPECT_FALSE(ApplyMessage(&s, kChannelCurrents, junk, 5, 2000));
  EXPECT_EQ(s.decode_errors, 3);
  EXPECT_EQ(s.frame.sequence, 7);
  EXPECT_TRUE(s.poses.empty());
  // A pose with a NaN position is dropped too.
  auto pose = testing::MakePose(scene.poses[0], 3000, 3);
  pose.position_m[1] = std::nan("");
  EXPECT_FALSE(Apply(&s, "MAGLOC_POSE_DIPOLE", pose, 3000));
  EXPECT_TRUE(s.poses.empty());
  EXPECT_EQ(s.decode_errors, 4);
  // Unknown channels are not ours: ignored, not counted.
  EXPECT_FALSE(ApplyMessage(&s, "OTHER", junk, 5, 4000));
  EXPECT_EQ(s.decode_errors, 4);
}

TEST_F(ViewerStateTest, PosesByChannelSuffixTruthApart) {
  const testing::KnownScene scene = testing::MakeKnownScene(rig_);
  ViewerState s;
  for (const auto& p : scene.poses) ASSERT_TRUE(Apply(&s, p.channel, testing::MakePose(p, 1, 9), 1));
  ASSERT_EQ(s.poses.size(), 2u);
  ASSERT_TRUE(s.poses.count("DIPOLE"));
  ASSERT_TRUE(s.poses.count("MAGLEV"));
  EXPECT_TRUE(s.have_truth);
  EXPECT_NEAR((s.poses["DIPOLE"].position_m - scene.poses[0].position_m).norm(), 0.0, 1e-15);
  EXPECT_EQ(s.poses["DIPOLE"].iterations, 9);
  EXPECT_NEAR((s.truth.position_m - scene.poses[2].position_m).norm(), 0.0, 1e-15);
}

TEST_F(ViewerStateTest, RawFrameIsAFallbackOnly) {
  const testing::KnownScene scene = testing::MakeKnownScene(rig_);
  ViewerState s;
  ASSERT_TRUE(Apply(&s, kChannelFrame, testing::MakeFrame(rig_, scene, 0, 1), 1000000));
  // Calibrated stream alive: raw frames are ignored.
  EXPECT_FALSE(Apply(&s, kChannelFrameRaw, testing::MakeFrame(rig_, scene, 0, 2), 1100000));
  EXPECT_EQ(s.frame.channel, kChannelFrame);
  // Calibrated stream silent for 1 s: the raw one is shown.
  EXPECT_TRUE(Apply(&s, kChannelFrameRaw, testing::MakeFrame(rig_, scene, 0, 3), 2100000));
  EXPECT_EQ(s.frame.channel, kChannelFrameRaw);
  EXPECT_EQ(s.frame.sequence, 3);
}

TEST(ViewerRateMeter, MeasuresMessagesPerSecond) {
  RateMeter m;
  for (int k = 0; k <= 250; ++k) m.Tick(5000000 + k * 8000);  // 125 Hz for 2 s
  EXPECT_NEAR(m.rate_hz(), 125.0, 0.5);
  EXPECT_EQ(m.count(), 251);
}

TEST_F(ViewerStateTest, ReplaySeeksForwardBackAndSteps) {
  const std::string dir = TempDir();
  const std::string log = dir + "/known.lcmlog";
  ASSERT_TRUE(testing::WriteKnownLog(log, rig_, 2.0, 50.0));
  LogReplay r(log);
  EXPECT_NEAR(r.duration_s(), 2.0003, 1e-6);  // the last status is at +300 us... of step 100
  r.SeekTo(1.0);
  EXPECT_EQ(r.state().frame.sequence, 50);    // frame k is at k / 50 s
  EXPECT_EQ(r.state().poses.size(), 2u);
  EXPECT_TRUE(r.state().currents.have);
  EXPECT_EQ(r.state().currents.current_A.size(), 27u);
  r.SeekTo(0.5);                              // backwards: re-read from the start
  EXPECT_EQ(r.state().frame.sequence, 25);
  EXPECT_EQ(r.state().frame.rate.count(), 26);
  ASSERT_TRUE(r.Step());
  EXPECT_EQ(r.state().frame.sequence, 26);
  r.SeekTo(99.0);                             // clamped to the end
  EXPECT_EQ(r.state().frame.sequence, 100);
  EXPECT_TRUE(r.AtEnd());
  EXPECT_FALSE(r.Step());
}

TEST_F(ViewerStateTest, TruncatedEmptyAndMissingLogs) {
  const std::string dir = TempDir();
  const std::string log = dir + "/known.lcmlog";
  ASSERT_TRUE(testing::WriteKnownLog(log, rig_, 1.0, 50.0));
  std::ifstream in(log, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000u);
  const std::string cut = dir + "/cut.lcmlog";
  std::ofstream(cut, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2 + 17));
  LogReplay r(cut);  // reads what is there, stops at the damaged tail
  r.SeekTo(1e9);
  EXPECT_GT(r.state().frame.sequence, 10);
  EXPECT_LT(r.state().frame.sequence, 50);

  const std::string empty = dir + "/empty.lcmlog";
  std::ofstream(empty).close();
  EXPECT_THROW(LogReplay{empty}, SourceError);
  EXPECT_THROW(LogReplay{dir + "/missing.lcmlog"}, SourceError);
}

TEST_F(ViewerStateTest, LiveReceiverFollowsAPublisherOverUdpm) {
  // A real multicast bus on loopback (ttl=0), on a port of its own.
  const std::string url = "udpm://239.255.76.67:7693?ttl=0";
  LiveReceiver live(url);
  lcm::LCM bus(url);
  ASSERT_TRUE(bus.good());
  testing::KnownScene scene = testing::MakeKnownScene(rig_);
  // Many messages quickly: the receiver keeps the latest, whatever it dropped on the way.
  const int n = 400;
  for (int k = 0; k < n; ++k) {
    scene.poses[0].position_m.x() = 1e-4 * k;
    const auto pose = testing::MakePose(scene.poses[0], k, 3);
    bus.publish(scene.poses[0].channel, &pose);
    const auto frame = testing::MakeFrame(rig_, scene, k, k);
    bus.publish("MAGLOC_FRAME", &frame);
  }
  // After a pause (the burst may have overflowed socket buffers: dropping is allowed), one last
  // distinct message, which the snapshot must end up showing.
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  scene.poses[0].position_m.x() = 0.0123;
  const auto last_pose = testing::MakePose(scene.poses[0], n, 3);
  bus.publish(scene.poses[0].channel, &last_pose);
  const auto last_frame = testing::MakeFrame(rig_, scene, n, 1000);
  bus.publish("MAGLOC_FRAME", &last_frame);
  ViewerState s;
  for (int tries = 0; tries < 100; ++tries) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    s = live.Snapshot();
    if (s.frame.sequence == 1000 && s.poses.count("DIPOLE") &&
        s.poses["DIPOLE"].position_m.x() == 0.0123) {
      break;
    }
  }
  ASSERT_TRUE(s.frame.have);
  EXPECT_EQ(s.frame.sequence, 1000);
  ASSERT_TRUE(s.poses.count("DIPOLE"));
  EXPECT_DOUBLE_EQ(s.poses["DIPOLE"].position_m.x(), 0.0123);
  EXPECT_LE(s.frame.rate.count(), n + 1);
  EXPECT_GT(s.frame.rate.count(), 1);
}

}  // namespace
}  // namespace magloc::viewer
