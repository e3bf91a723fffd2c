// Recording: LCM log round trip, and logs that are cut short or damaged.
#include "magloc/bus/recording.h"

#include <gtest/gtest.h>
#include <unistd.h>
#include <algorithm>

#include <chrono>
#include <cstdio>
#include <thread>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <limits>
#include <utility>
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
    const sensors::RecordedSample& s = rec.samples[static_cast<std::size_t>(k)];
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

// The calibration simulators' samples through a log: LoadRecording gives them back (frames,
// the currents in force, the truth from the tracker channel, and no truth before the first
// pose); a step's currents and an unchanged pose are written once.
TEST(RecordingTest, WriteSamplesRoundTripsThroughLoadRecording) {
  const std::string path = TempPath("samples.lcmlog");
  std::vector<sensors::RecordedSample> in(6);
  for (std::size_t k = 0; k < in.size(); ++k) {
    sensors::RecordedSample& s = in[k];
    s.frame.Reset(16, 1000 * static_cast<std::int64_t>(k + 1));
    for (int i = 0; i < 48; ++i) s.frame.field_T(i) = 1e-6 * (static_cast<double>(k) + 0.01 * i);
    s.frame.valid[5] = k % 2 == 0;
    s.utime = s.frame.utime_sample;
    s.currents_A = Eigen::VectorXd::Constant(27, k < 3 ? 0.1 : -0.2);
    s.has_truth = k >= 2;
    if (s.has_truth) s.truth.position_m = Eigen::Vector3d(0.01, 0.0, 0.08);
  }
  {
    LogWriter w(path);
    const auto add_offset = [](sensors::SensorFrame* f) { f->field_T(0) += 1.0; };
    WriteSamples(in, "sim test", "optotrak", &w, add_offset);
    // 6 raw + 6 calibrated frames, 2 current steps, 1 pose (unchanged after it appears).
    EXPECT_EQ(w.events_written(), 6 + 6 + 2 + 1);
  }
  const Recording rec = LoadRecording(path);
  std::remove(path.c_str());
  EXPECT_EQ(rec.frame_channel, kChannelFrameRaw);
  ASSERT_EQ(rec.samples.size(), in.size());
  for (std::size_t k = 0; k < in.size(); ++k) {
    const sensors::RecordedSample& a = in[k];
    const sensors::RecordedSample& b = rec.samples[k];
    EXPECT_EQ(b.frame.utime_sample, a.frame.utime_sample);
    EXPECT_EQ(b.frame.valid[5], a.frame.valid[5]);
    for (int i = 0; i < 48; ++i) {  // the raw frame (the message carries 0 for an invalid axis)
      if (a.frame.valid[static_cast<std::size_t>(i)]) {
        EXPECT_EQ(b.frame.field_T(i), a.frame.field_T(i)) << k << " " << i;
      }
    }
    ASSERT_EQ(b.currents_A.size(), 27);
    EXPECT_EQ(b.currents_A, a.currents_A) << k;
    EXPECT_EQ(b.has_truth, a.has_truth) << k;
    if (a.has_truth) {
      EXPECT_EQ(b.truth.position_m, a.truth.position_m);
    }
  }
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

TEST(RecordingTest, AStringLengthOfZeroOrIntMinIsACountedDecodeFailure) {
  // lcm-gen's decoder checked a string's length only against the bytes left: INT_MIN reached
  // `length - 1` (signed overflow, found by lcm_log_fuzzer under UBSan) and 0 a length_error.
  // The generated headers are hardened (lcm/harden_generated.cmake): both fail to decode.
  lcmt_magnet_pose p;
  PoseToLcm(MagnetPose{}, 0, 0, "optotrak", &p);
  p.reason = "XYZW";
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(p.getEncodedSize()));
  ASSERT_EQ(p.encode(buf.data(), 0, static_cast<int>(buf.size())), static_cast<int>(buf.size()));
  const std::string marker = "XYZW";
  const auto at = std::search(buf.begin(), buf.end(), marker.begin(), marker.end());
  ASSERT_NE(at, buf.end());
  const std::size_t len_at = static_cast<std::size_t>(at - buf.begin()) - 4;  // big-endian int32
  for (const std::uint32_t bad : {0x80000000u, 0x00000000u, 0xFFFFFFFFu}) {
    std::vector<std::uint8_t> b = buf;
    for (int k = 0; k < 4; ++k) b[len_at + k] = static_cast<std::uint8_t>(bad >> (24 - 8 * k));
    const std::string path = TempPath("badstring.lcmlog");
    {
      LogWriter w(path);
      w.WriteRaw(PoseChannel("optotrak"), 1, b.data(), static_cast<int>(b.size()));
      w.WriteRaw(PoseChannel("optotrak"), 2, buf.data(), static_cast<int>(buf.size()));
      w.Close();
    }
    const Recording rec = LoadRecording(path);
    EXPECT_EQ(rec.report.decode_failures, 1) << std::hex << bad;
    EXPECT_EQ(rec.report.events_read, 2);
    std::remove(path.c_str());
  }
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


// ---- Hostile logs: the event format read by hand, byte for byte ----

void PutBigEndian(std::string* out, std::uint64_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}

// One event in the LCM log format, with header fields given explicitly (lies allowed).
std::string RawEvent(std::int64_t eventnum, std::int64_t utime, const std::string& channel,
                     const std::string& data, std::int32_t channel_len, std::int32_t data_len) {
  std::string e;
  PutBigEndian(&e, 0xEDA1DA01u, 4);
  PutBigEndian(&e, static_cast<std::uint64_t>(eventnum), 8);
  PutBigEndian(&e, static_cast<std::uint64_t>(utime), 8);
  PutBigEndian(&e, static_cast<std::uint32_t>(channel_len), 4);
  PutBigEndian(&e, static_cast<std::uint32_t>(data_len), 4);
  return e + channel + data;
}
std::string RawEvent(std::int64_t eventnum, std::int64_t utime, const std::string& channel,
                     const std::string& data) {
  return RawEvent(eventnum, utime, channel, data, static_cast<std::int32_t>(channel.size()),
                  static_cast<std::int32_t>(data.size()));
}

template <typename Msg>
std::string Encoded(const Msg& m) {
  std::string b(static_cast<std::size_t>(m.getEncodedSize()), '\0');
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

std::string FrameBytes(std::int64_t utime_sample, int sensors = 16) {
  sensors::SensorFrame fr;
  fr.Reset(sensors, utime_sample);
  for (int i = 0; i < 3 * sensors; ++i) fr.field_T(i) = 1e-6 * i;
  lcmt_sensor_frame f;
  FrameToLcm(fr, utime_sample, "test", 0, &f);
  return Encoded(f);
}

std::vector<LogEventView> ReadAll(const std::string& bytes, LogReadReport* report) {
  LogReader r(bytes.data(), bytes.size(), "mem.lcmlog");
  std::vector<LogEventView> out;
  LogEventView ev;
  while (r.Next(&ev)) out.push_back(ev);
  *report = r.report();
  return out;
}

TEST(LogReaderTest, ReadsWhatLcmWritesEventForEvent) {
  const std::string path = TempPath("same.lcmlog");
  WriteRun(path, 5);
  const std::vector<char> bytes = ReadBytes(path);
  LogReadReport rep;
  const std::vector<LogEventView> mine = ReadAll(std::string(bytes.begin(), bytes.end()), &rep);
  lcm::LogFile lf(path, "r");
  std::size_t k = 0;
  for (const lcm::LogEvent* e = lf.readNextEvent(); e != nullptr; e = lf.readNextEvent(), ++k) {
    ASSERT_LT(k, mine.size());
    EXPECT_EQ(mine[k].eventnum, e->eventnum);
    EXPECT_EQ(mine[k].utime, e->timestamp);
    EXPECT_EQ(mine[k].channel, e->channel);
    EXPECT_EQ(mine[k].size, e->datalen);
  }
  EXPECT_EQ(k, mine.size());
  EXPECT_TRUE(rep.complete);
  EXPECT_EQ(rep.bytes_read, static_cast<std::int64_t>(bytes.size()));
  std::remove(path.c_str());
}

// The 48-byte log that crashed liblcm's reader (calloc(datalen + 1) overflows at 0x7fffffff).
std::string HugeDataLengthLog() {
  std::string e = RawEvent(0, 0, "MAGLOC_TRUTH", "", 12, 0x7fffffff);
  e.resize(48, '\0');
  return e;
}

TEST(LogReaderTest, DataLengthBeyondTheFileIsCorruptNotACrash) {
  const std::string bytes = HugeDataLengthLog();
  ASSERT_EQ(bytes.size(), 48u);
  LogReadReport rep;
  EXPECT_TRUE(ReadAll(bytes, &rep).empty());
  EXPECT_FALSE(rep.complete);
  EXPECT_EQ(rep.bytes_read, 0);
  EXPECT_EQ(rep.file_size, 48);

  // From a file, through LoadRecording, as `magloc export` reads it.
  const std::string path = TempPath("huge.lcmlog");
  WriteBytes(path, std::vector<char>(bytes.begin(), bytes.end()));
  const Recording rec = LoadRecording(path);
  EXPECT_TRUE(rec.samples.empty());
  EXPECT_FALSE(rec.report.complete);
  EXPECT_NE(rec.report.Describe().find("stopped at byte 0 of 48"), std::string::npos)
      << rec.report.Describe();
  std::remove(path.c_str());
}

TEST(LogReaderTest, BadLengthsAreSkippedAndReadingResumesAtTheNextEvent) {
  const std::string good0 = RawEvent(0, 10, "MAGLOC_FRAME_RAW", FrameBytes(10));
  const std::string good3 = RawEvent(3, 40, "MAGLOC_FRAME_RAW", FrameBytes(40));
  for (const auto& [what, bad] : std::vector<std::pair<std::string, std::string>>{
           {"channel length 0", RawEvent(1, 20, "", "abc", 0, 3)},
           {"channel length -1", RawEvent(1, 20, "X", "abc", -1, 3)},
           {"channel length 64", RawEvent(1, 20, std::string(64, 'C'), "abc")},
           {"data length -5", RawEvent(1, 20, "X", "abc", 1, -5)},
           {"data length too long", RawEvent(1, 20, "X", "abc", 1, 1000)},
           {"data length too short", RawEvent(1, 20, "X", "abc", 1, 1)},
           {"bad sync word", std::string("\xED\xA1\xDA\x02", 4) + RawEvent(1, 20, "X", "a").substr(4)},
       }) {
    LogReadReport rep;
    const std::vector<LogEventView> ev = ReadAll(good0 + bad + good3, &rep);
    // An event must be followed by a sync word (as liblcm checks): a good event followed by
    // garbage is part of the corrupt region, since its own lengths cannot be trusted then.
    const bool drops_previous = what == "bad sync word";
    ASSERT_EQ(ev.size(), drops_previous ? 1u : 2u) << what;
    EXPECT_EQ(ev.front().eventnum, drops_previous ? 3 : 0) << what;
    EXPECT_EQ(ev.back().eventnum, 3) << what;
    EXPECT_EQ(ev.back().utime, 40) << what;
    EXPECT_TRUE(rep.complete) << what;
    EXPECT_EQ(rep.resyncs, 1) << what;
    EXPECT_EQ(rep.bytes_skipped,
              static_cast<std::int64_t>(bad.size() + (drops_previous ? good0.size() : 0)))
        << what;
    EXPECT_GE(rep.events_skipped, 1) << what;
    EXPECT_LE(rep.events_skipped, drops_previous ? 3 : 2) << what;  // 1 and 2 are missing
  }
}

TEST(LogReaderTest, SkippedCountStaysPlausibleForAnyEventNumbers) {
  // Event numbers are data too: INT64_MIN then INT64_MAX across a corrupt region must not
  // overflow (UBSan) and cannot claim more events than the region's bytes could hold.
  const std::int64_t lo = std::numeric_limits<std::int64_t>::min();
  const std::int64_t hi = std::numeric_limits<std::int64_t>::max();
  // The region: a header whose data length runs past the file, then 100 bytes of garbage.
  const std::string region = RawEvent(0, 0, "A", "1", 1, 5000) + std::string(100, 'x');
  for (const auto& [a, b] : std::vector<std::pair<std::int64_t, std::int64_t>>{
           {lo, hi}, {hi, lo}, {-1, hi}, {5, 5}, {hi - 1, hi}}) {
    const std::string bytes = RawEvent(a, 0, "A", "1") + region + RawEvent(b, 1, "A", "2");
    LogReadReport rep;
    EXPECT_EQ(ReadAll(bytes, &rep).size(), 2u);
    EXPECT_EQ(rep.bytes_skipped, static_cast<std::int64_t>(region.size()));
    EXPECT_GE(rep.events_skipped, 1);
    EXPECT_LE(rep.events_skipped, static_cast<std::int64_t>(region.size()) / 29);
    EXPECT_EQ(rep.Describe().find("-"), std::string::npos) << rep.Describe();
  }
  // No corrupt region, no skipped events, whatever the numbers say.
  LogReadReport rep;
  EXPECT_EQ(ReadAll(RawEvent(lo, 0, "A", "1") + RawEvent(hi, 1, "A", "2"), &rep).size(), 2u);
  EXPECT_EQ(rep.events_skipped, 0);
}

TEST(LogReaderTest, TornTailKeepsTheLastWholeEvent) {
  const std::string bytes = RawEvent(0, 0, "A", "1") + RawEvent(1, 1, "A", "2");
  for (std::size_t extra = 1; extra < 40; ++extra) {
    const std::string torn = bytes + RawEvent(2, 2, "A", "3").substr(0, std::min<std::size_t>(extra, 29));
    LogReadReport rep;
    EXPECT_EQ(ReadAll(torn, &rep).size(), 2u) << extra;
    EXPECT_FALSE(rep.complete) << extra;
    EXPECT_EQ(rep.bytes_read, static_cast<std::int64_t>(bytes.size())) << extra;
  }
}

TEST(LogReaderTest, NotARegularFileIsRefused) {
  EXPECT_THROW(LogReader("/dev/zero"), std::runtime_error);
  EXPECT_THROW(LogReader("/tmp"), std::runtime_error);
}

TEST(LogReaderTest, NegativeArrayOrStringLengthIsACountedDecodeFailure) {
  // lcm-gen's decoder resizes vectors to the count it reads: a negative count throws
  // std::length_error out of decode(). It must become a counted failure, and reading go on.
  std::string frame = FrameBytes(20);
  frame[8 + 8 + 8 + 4] = '\xFF';  // num_axes (int16 after hash, utime, utime_sample, sequence)
  frame[8 + 8 + 8 + 4 + 1] = '\xFB';  // -5
  lcmt_sensor_frame probe;
  EXPECT_THROW(probe.decode(frame.data(), 0, static_cast<int>(frame.size())), std::exception);

  lcmt_magnet_pose p;
  PoseToLcm(MagnetPose{}, 20, 20, "optotrak", &p);
  std::string pose = Encoded(p);
  for (int i = 0; i < 4; ++i) pose[8 + 8 + 8 + static_cast<std::size_t>(i)] = '\xFF';  // len -1

  lcmt_coil_currents c;
  CurrentsToLcm(Eigen::VectorXd::Constant(27, 0.5), 20, true, &c);
  std::string cur = Encoded(c);
  cur[8 + 8] = '\x80';  // num_coils = -32768
  cur[8 + 8 + 1] = '\x00';

  const std::string bytes = RawEvent(0, 10, kChannelFrameRaw, FrameBytes(10)) +
                            RawEvent(1, 20, kChannelFrameRaw, frame) +
                            RawEvent(2, 20, PoseChannel("optotrak"), pose) +
                            RawEvent(3, 20, kChannelCurrents, cur) +
                            RawEvent(4, 30, kChannelFrameRaw, FrameBytes(30));
  LogReader reader(bytes.data(), bytes.size(), "mem.lcmlog");
  const Recording rec = LoadRecording(&reader);
  EXPECT_EQ(rec.report.decode_failures, 3);
  EXPECT_EQ(rec.report.events_read, 5);
  ASSERT_EQ(rec.samples.size(), 2u);
  EXPECT_EQ(rec.samples[1].frame.utime_sample, 30);
  EXPECT_NE(rec.report.Describe().find("3 event(s) failed to decode"), std::string::npos);
}

TEST(LogReaderTest, ExportCsvTimesDoNotOverflow) {
  const std::int64_t lo = std::numeric_limits<std::int64_t>::min();
  const std::int64_t hi = std::numeric_limits<std::int64_t>::max();
  const std::string bytes = RawEvent(0, 0, kChannelFrameRaw, FrameBytes(hi, 1)) +
                            RawEvent(1, 1, kChannelFrameRaw, FrameBytes(lo, 1));
  LogReader reader(bytes.data(), bytes.size(), "mem.lcmlog");
  const Recording rec = LoadRecording(&reader);
  ASSERT_EQ(rec.samples.size(), 2u);
  const std::string csv = TempPath("overflow.csv");
  EXPECT_EQ(ExportCsv(rec, csv), 2);
  std::ifstream in(csv);
  std::string header, row0, row1;
  std::getline(in, header);
  std::getline(in, row0);
  std::getline(in, row1);
  EXPECT_EQ(row0.rfind("0.000000,", 0), 0u) << row0;
  EXPECT_EQ(row1.rfind("-18446744073709.", 0), 0u) << row1;  // (lo - hi) us, in seconds
  std::remove(csv.c_str());
  EXPECT_DOUBLE_EQ(SecondsBetween(lo, hi), 1e-6 * (static_cast<double>(hi) - static_cast<double>(lo)));
  EXPECT_DOUBLE_EQ(SecondsBetween(1000000, 3000000), 2.0);
}

}  // namespace
}  // namespace magloc::bus
