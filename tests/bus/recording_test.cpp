// Recording: LCM log round trip, and logs that are cut short or damaged.
#include "magloc/bus/recording.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"

namespace magloc::bus {
namespace {

std::string TempPath(const std::string& name) {
  return "/tmp/magloc_recording_test_" + std::to_string(::getpid()) + "_" + name;
}

// Writes n frames (16 sensors), each preceded by currents and a truth pose, with known values.
void WriteRun(const std::string& path, int n) {
  LogWriter w(path);
  lcmt_sensor_frame f;
  lcmt_magnet_pose p;
  lcmt_coil_currents c;
  for (int k = 0; k < n; ++k) {
    const std::int64_t t = 1000 * k;
    Eigen::VectorXd cur = Eigen::VectorXd::Constant(27, 0.01 * k);
    CurrentsToLcm(cur, t, true, &c);
    w.Write(kChannelCurrents, t, c);
    MagnetPose pose;
    pose.position_m = Eigen::Vector3d(0.001 * k, 0.0, 0.08);
    PoseToLcm(pose, t, t, "optotrak", &p);
    w.Write(PoseChannel("optotrak"), t, p);
    sensors::SensorFrame fr;
    fr.Reset(16, t);
    fr.sequence = static_cast<std::uint32_t>(k);
    for (int i = 0; i < 48; ++i) fr.field_T(i) = 1e-6 * (i + 100 * k);
    fr.valid[5] = false;  // a saturated axis
    FrameToLcm(fr, t, "test", 0, &f);
    w.Write(kChannelFrameRaw, t, f);
  }
}

TEST(RecordingTest, PoseChannelNames) {
  EXPECT_EQ(PoseChannel("given-orientation"), "MAGLOC_POSE_GIVEN_ORIENTATION");
  EXPECT_EQ(PoseChannel("optotrak"), "MAGLOC_POSE_OPTOTRAK");
}

TEST(RecordingTest, RoundTripKeepsEveryValueAndPairsTruthAndCurrents) {
  const std::string path = TempPath("roundtrip.lcmlog");
  WriteRun(path, 50);
  const Recording rec = LoadRecording(path);
  EXPECT_TRUE(rec.report.complete) << rec.report.Describe();
  EXPECT_EQ(rec.report.events_read, 150);
  EXPECT_EQ(rec.report.events_skipped, 0);
  ASSERT_EQ(rec.samples.size(), 50u);
  EXPECT_EQ(rec.truth_channel, "MAGLOC_POSE_OPTOTRAK");
  EXPECT_EQ(rec.source, "test");
  for (int k = 0; k < 50; ++k) {
    const RecordedSample& s = rec.samples[static_cast<std::size_t>(k)];
    EXPECT_EQ(s.frame.num_sensors, 16);
    EXPECT_EQ(s.frame.sequence, static_cast<std::uint32_t>(k));
    EXPECT_FALSE(s.frame.valid[5]);
    EXPECT_EQ(s.frame.field_T(5), 0.0);
    EXPECT_DOUBLE_EQ(s.frame.field_T(7), 1e-6 * (7 + 100 * k));
    ASSERT_TRUE(s.has_truth);
    EXPECT_DOUBLE_EQ(s.truth.position_m.x(), 0.001 * k);
    ASSERT_EQ(s.currents_A.size(), 27);
    EXPECT_DOUBLE_EQ(s.currents_A(3), 0.01 * k);
  }
  // lcm's own reader sees the same events (lcm-logger compatible).
  lcm::LogFile lf(path, "r");
  int count = 0;
  while (lf.readNextEvent() != nullptr) ++count;
  EXPECT_EQ(count, 150);
  std::remove(path.c_str());
}

std::vector<char> ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}
void WriteBytes(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

TEST(RecordingTest, TruncatedLogReplaysItsValidPartAndSaysWhereItStopped) {
  const std::string path = TempPath("trunc.lcmlog");
  WriteRun(path, 40);
  std::vector<char> bytes = ReadBytes(path);
  const std::size_t full = bytes.size();
  bytes.resize(full * 3 / 4 + 5);  // cut in the middle of some event
  WriteBytes(path, bytes);
  const Recording rec = LoadRecording(path);
  EXPECT_FALSE(rec.report.complete);
  EXPECT_LT(rec.report.bytes_read, static_cast<std::int64_t>(bytes.size()));
  EXPECT_EQ(rec.report.file_size, static_cast<std::int64_t>(bytes.size()));
  EXPECT_NE(rec.report.Describe().find("stopped at byte"), std::string::npos);
  // About three quarters of the frames survive, each intact.
  EXPECT_GE(rec.samples.size(), 28u);
  EXPECT_LE(rec.samples.size(), 30u);
  for (std::size_t k = 0; k < rec.samples.size(); ++k) {
    EXPECT_DOUBLE_EQ(rec.samples[k].frame.field_T(0), 1e-6 * (100.0 * static_cast<double>(k)));
  }
  std::remove(path.c_str());
}

TEST(RecordingTest, CorruptEventIsSkippedAndCounted) {
  const std::string path = TempPath("corrupt.lcmlog");
  WriteRun(path, 20);
  std::vector<char> bytes = ReadBytes(path);
  // Destroy the sync word of an event near the middle: find the 30th sync word.
  int seen = 0;
  for (std::size_t i = 0; i + 4 < bytes.size(); ++i) {
    if (static_cast<unsigned char>(bytes[i]) == 0xED && static_cast<unsigned char>(bytes[i + 1]) == 0xA1 &&
        static_cast<unsigned char>(bytes[i + 2]) == 0xDA && static_cast<unsigned char>(bytes[i + 3]) == 0x01) {
      if (++seen == 30) {
        bytes[i] = 0;
        bytes[i + 1] = 0;
        break;
      }
    }
  }
  ASSERT_EQ(seen, 30);
  WriteBytes(path, bytes);
  const Recording rec = LoadRecording(path);
  // lcm's reader also drops the event just before a bad header (it checks the next sync word
  // before returning an event), so one or two events are lost; reading then resumes.
  EXPECT_GE(rec.report.events_skipped, 1);
  EXPECT_LE(rec.report.events_skipped, 2);
  EXPECT_EQ(rec.report.events_read + rec.report.events_skipped, 60);
  EXPECT_EQ(rec.report.resyncs, 1);
  EXPECT_NE(rec.report.Describe().find("skipped"), std::string::npos);
  EXPECT_GE(rec.samples.size(), 19u);
  std::remove(path.c_str());
}

TEST(RecordingTest, WriterFlushesSoAnOpenLogIsReadableUpToTheLastFlush) {
  const std::string path = TempPath("flush.lcmlog");
  LogWriter w(path, /*flush_interval_s=*/0.05);
  lcmt_magnet_pose p;
  PoseToLcm(MagnetPose{}, 0, 0, "optotrak", &p);
  for (int k = 0; k < 10; ++k) w.Write(PoseChannel("optotrak"), k, p);
  std::this_thread::sleep_for(std::chrono::milliseconds(80));
  w.Write(PoseChannel("optotrak"), 10, p);  // past the interval: this write flushes
  {
    LogReader r(path);  // the writer is still open, as after a crash
    LogEventView ev;
    int n = 0;
    while (r.Next(&ev)) ++n;
    EXPECT_EQ(n, 11);
  }
  w.Close();
  std::remove(path.c_str());
}

TEST(RecordingTest, GarbageAndMissingFiles) {
  const std::string path = TempPath("garbage.lcmlog");
  WriteBytes(path, std::vector<char>(1000, 'x'));
  const Recording rec = LoadRecording(path);
  EXPECT_TRUE(rec.samples.empty());
  EXPECT_FALSE(rec.report.complete);
  std::remove(path.c_str());
  EXPECT_THROW(LoadRecording(TempPath("does_not_exist.lcmlog")), std::runtime_error);
}

TEST(RecordingTest, InconsistentFrameMessageIsRejected) {
  lcmt_sensor_frame f;
  f.num_axes = 47;  // not a multiple of 3
  f.field_T.assign(47, 0.0);
  f.valid.assign(47, true);
  sensors::SensorFrame fr;
  EXPECT_FALSE(FrameFromLcm(f, &fr));
  f.num_axes = 48;
  EXPECT_FALSE(FrameFromLcm(f, &fr));  // arrays of the wrong size
}

TEST(RecordingTest, ExportCsvHasOneRowPerFrameAndEmptyInvalidAxes) {
  const std::string path = TempPath("export.lcmlog");
  const std::string csv = TempPath("export.csv");
  WriteRun(path, 10);
  const Recording rec = LoadRecording(path);
  EXPECT_EQ(ExportCsv(rec, csv), 10);
  std::ifstream in(csv);
  std::string header, row;
  std::getline(in, header);
  std::getline(in, row);
  EXPECT_EQ(header.rfind("t_s,sequence,num_valid,truth_x_mm", 0), 0u);
  EXPECT_NE(header.find("b1z_gauss"), std::string::npos);
  EXPECT_NE(header.find("i26_A"), std::string::npos);
  EXPECT_NE(row.find(",,"), std::string::npos);  // the invalid axis is empty
  std::remove(path.c_str());
  std::remove(csv.c_str());
}

}  // namespace
}  // namespace magloc::bus
