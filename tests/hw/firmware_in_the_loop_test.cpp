// Firmware in the loop: the portable firmware core on 16 simulated HMC5983 (the virtual
// board) on a real pty, read through the real serial transport and HardwareSensorArray.
// Values are checked against the simulated field (independent: the dipole formula at the
// rig's sensors), within one LSB; the stream rate against the ~160 Hz of the thesis (loose
// bounds: the machine is shared); then faults, a vanished device, an absent sensor, and
// localization of the magnet from the stream.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/hw/hardware_sensor_array.h"
#include "magloc/hw/virtual_board.h"
#include "magloc/physics/dipole.h"

#if __has_include("magloc/localize/lm_localizer.h") && defined(MAGLOC_HW_TEST_LOCALIZE)
#include "magloc/localize/lm_localizer.h"
#define MAGLOC_HAVE_LOCALIZER 1
#endif

namespace magloc::hw {
namespace {

constexpr double kLsb_T = 1e-4 / 230.0;

// Under a sanitizer (asan, tsan presets) the board runs several times slower: the frame rate is
// then a figure about the instrumentation, not a claim; what each frame holds still is.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kInstrumented = true;
#else
constexpr bool kInstrumented = false;
#endif
// A frame count a test asks for: a fifth of it under a sanitizer, where the count says how
// slow the instrumentation is (each frame is still checked against the truth).
constexpr int AtLeastFrames(int n) { return kInstrumented ? n / 5 : n; }

double NowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct BoardThread {
  BoardThread(BoardFieldFn field, VirtualBoardOptions options)
      : board(std::move(field), std::move(options)) {
    thread = std::thread([this] { board.Run(&pty, stop); });
  }
  ~BoardThread() {
    stop.store(true);
    thread.join();
  }
  Pty pty;
  VirtualBoard board;
  std::atomic<bool> stop{false};
  std::thread thread;
};

MagnetScene Scene(const Rig& rig, const Eigen::Vector3d& p_mm, const Eigen::Vector3d& u) {
  MagnetScene s;
  s.pose.position_m = p_mm * kMPerMm;
  s.pose.direction = u.normalized();
  s.moment_Am2 = rig.magnet.Moment_Am2();
  return s;
}

// The truth, written out here from the dipole formula rather than taken from the scene code.
Eigen::Vector3d Truth(const Rig& rig, const MagnetScene& s, int i) {
  return physics::DipoleField(s.moment_Am2 * s.pose.direction, s.pose.position_m,
                              rig.sensors[static_cast<std::size_t>(i)].position_m);
}

VirtualBoardOptions Fast() {
  VirtualBoardOptions o;
  o.self_test = false;
  return o;
}

// Reads frames for `seconds`, checking each against the truth. Returns the frame count.
int ReadAndCheck(HardwareSensorArray* array, const Rig& rig, const MagnetScene& scene,
                 double seconds, double* rate_hz = nullptr, int* max_err_lsb_x100 = nullptr) {
  int frames = 0;
  double first_t = 0.0;
  double last_t = 0.0;
  double worst = 0.0;
  const double deadline = NowS() + seconds;
  sensors::SensorFrame f;
  while (NowS() < deadline) {
    const sensors::ReadStatus s = array->Read(&f, 0.2);
    if (s != sensors::ReadStatus::kOk) continue;
    ++frames;
    if (frames == 5) first_t = NowS();
    last_t = NowS();
    EXPECT_EQ(f.num_sensors, 16);
    for (int i = 0; i < 16; ++i) {
      const Eigen::Vector3d b = Truth(rig, scene, i);
      for (int a = 0; a < 3; ++a) {
        const int k = 3 * i + a;
        if (!f.valid[static_cast<std::size_t>(k)]) {
          // Only an axis whose true field is beyond the range may be invalid.
          EXPECT_GT(std::abs(b[a]) / kLsb_T, 2047.0) << "sensor " << i << " axis " << a;
          continue;
        }
        const double err = std::abs(f.field_T[k] - b[a]) / kLsb_T;
        worst = std::max(worst, err);
        EXPECT_LE(err, 1.0) << "sensor " << i << " axis " << a << ": " << f.field_T[k]
                            << " vs " << b[a];
      }
    }
  }
  if (rate_hz) *rate_hz = frames > 5 ? (frames - 5) / (last_t - first_t) : 0.0;
  if (max_err_lsb_x100) *max_err_lsb_x100 = static_cast<int>(100 * worst);
  return frames;
}

TEST(FirmwareInTheLoop, StreamMatchesSimulationAtAbout160Hz) {
  const Rig rig = LoadRig(DefaultRigPath());
  const MagnetScene scene = Scene(rig, {10, -5, 80}, {0.2, 0.1, 1.0});
  VirtualBoardOptions options;  // with the start-up self-test, as on the board
  BoardThread board(MakeMagnetSceneField(rig, scene), options);
  HardwareSensorArray array(MakeSerialTransport(board.pty.slave_path()));
  std::string error;
  ASSERT_TRUE(array.Connect(&error)) << error;
  double rate = 0.0;
  int worst = 0;
  const int frames = ReadAndCheck(&array, rig, scene, 2.5, &rate, &worst);
  std::printf("firmware in the loop: %d frames, %.1f Hz, worst error %.2f LSB\n", frames, rate,
              worst / 100.0);
  if (kInstrumented) {
    EXPECT_GT(frames, 20);
  } else {
    EXPECT_GT(frames, 150);
    EXPECT_GT(rate, 110.0);  // 160 Hz nominal; loose for a loaded machine
  }
  EXPECT_LT(rate, 175.0);  // cannot beat the 6 ms conversion time
  EXPECT_EQ(array.decoder_counters().faults(), 0u);
  EXPECT_GT(array.decoder_counters().preamble_bytes, 100u) << "the greeting came first";
  EXPECT_EQ(array.counters().losses, 0u);
}

TEST(FirmwareInTheLoop, SaturatedAxesAreMarkedNotRead) {
  const Rig rig = LoadRig(DefaultRigPath());
  // 12 mm above sensor 5: hundreds of gauss there, fine elsewhere.
  const MagnetScene scene = Scene(rig, {-19, 19, 12}, {0, 0, 1});
  BoardThread board(MakeMagnetSceneField(rig, scene), Fast());
  HardwareSensorArray array(MakeSerialTransport(board.pty.slave_path()));
  std::string error;
  ASSERT_TRUE(array.Connect(&error)) << error;
  sensors::SensorFrame f;
  ASSERT_GT(ReadAndCheck(&array, rig, scene, 0.5), AtLeastFrames(20));
  ASSERT_EQ(array.Read(&f, 1.0), sensors::ReadStatus::kOk);
  EXPECT_FALSE(f.valid[3 * 5 + 2]);
  EXPECT_GT(array.conversion_counters().overflow_axes, 0u);
  EXPECT_EQ(array.conversion_counters().out_of_range_axes, 0u);
}

TEST(FirmwareInTheLoop, GarbageAndTruncatedFramesAreSurvivedAndCounted) {
  const Rig rig = LoadRig(DefaultRigPath());
  const MagnetScene scene = Scene(rig, {0, 0, 80}, {0, 0, 1});
  VirtualBoardOptions options = Fast();
  options.faults.garbage_every_frames = 5;
  options.faults.truncate_every_frames = 7;
  options.faults.seed = 3;
  BoardThread board(MakeMagnetSceneField(rig, scene), options);
  HardwareSensorArray array(MakeSerialTransport(board.pty.slave_path()));
  std::string error;
  ASSERT_TRUE(array.Connect(&error)) << error;
  const int frames = ReadAndCheck(&array, rig, scene, 1.5);
  const DecoderCounters& c = array.decoder_counters();
  EXPECT_GT(frames, AtLeastFrames(80));
  EXPECT_GT(c.garbage_bytes, 0u);
  EXPECT_GT(c.truncated_frames, kInstrumented ? 0u : 10u);
  // About 1 in 7 frames is cut; the good ones all arrive.
  const double sent = static_cast<double>(board.board.frames_sent());
  EXPECT_GT(static_cast<double>(c.frames), 0.75 * sent - 5);
}

TEST(FirmwareInTheLoop, VanishedDeviceIsReportedAndReconnected) {
  const Rig rig = LoadRig(DefaultRigPath());
  const MagnetScene scene = Scene(rig, {0, 0, 80}, {0, 0, 1});
  char dir_template[] = "/tmp/magloc_hw_XXXXXX";
  ASSERT_NE(::mkdtemp(dir_template), nullptr);
  const std::string link = std::string(dir_template) + "/due";
  HardwareArrayOptions ho;
  ho.backoff_max_s = 0.4;
  HardwareSensorArray array(MakeSerialTransport(link), ho);
  std::string error;
  EXPECT_FALSE(array.Connect(&error)) << "no board yet";
  EXPECT_NE(error.find("No such file"), std::string::npos) << error;
  sensors::SensorFrame f;
  EXPECT_EQ(array.Read(&f, 0.05), sensors::ReadStatus::kFault);
  {
    BoardThread board(MakeMagnetSceneField(rig, scene), Fast());
    CreateLink(board.pty.slave_path(), link);
    EXPECT_GT(ReadAndCheck(&array, rig, scene, 1.5), AtLeastFrames(50));
    RemoveLink(board.pty.slave_path(), link);
  }  // the board is gone: pty closed (like an unplug)
  const double t0 = NowS();
  sensors::ReadStatus s = sensors::ReadStatus::kOk;
  while (NowS() - t0 < 3.0 && s != sensors::ReadStatus::kFault) s = array.Read(&f, 0.2);
  EXPECT_EQ(s, sensors::ReadStatus::kFault);
  EXPECT_LT(NowS() - t0, 2.5);
  EXPECT_EQ(array.counters().losses, 1u);
  EXPECT_NE(array.status().find("device lost"), std::string::npos) << array.status();
  // Still down: faults, promptly, never a hang.
  const double t1 = NowS();
  EXPECT_EQ(array.Read(&f, 0.1), sensors::ReadStatus::kFault);
  EXPECT_LT(NowS() - t1, 0.5);
  // Plugged in again.
  {
    BoardThread board(MakeMagnetSceneField(rig, scene), Fast());
    CreateLink(board.pty.slave_path(), link);
    EXPECT_GT(ReadAndCheck(&array, rig, scene, 2.0), AtLeastFrames(50));
    EXPECT_GE(array.counters().connects, 2u);
    RemoveLink(board.pty.slave_path(), link);
  }
  ::rmdir(dir_template);
}

TEST(FirmwareInTheLoop, AbsentSensorIsLeftOut) {
  const Rig rig = LoadRig(DefaultRigPath());
  const MagnetScene scene = Scene(rig, {0, 0, 80}, {0, 0, 1});
  VirtualBoardOptions options = Fast();
  options.absent = {3};
  BoardThread board(MakeMagnetSceneField(rig, scene), options);
  HardwareSensorArray array(MakeSerialTransport(board.pty.slave_path()));
  std::string error;
  ASSERT_TRUE(array.Connect(&error)) << error;
  sensors::SensorFrame f;
  sensors::ReadStatus s = sensors::ReadStatus::kTimeout;
  for (int k = 0; k < 20 && s != sensors::ReadStatus::kOk; ++k) s = array.Read(&f, 0.2);
  ASSERT_EQ(s, sensors::ReadStatus::kOk);
  EXPECT_EQ(f.num_valid(), 45);
  for (int a = 0; a < 3; ++a) EXPECT_FALSE(f.valid[static_cast<std::size_t>(9 + a)]);
}

#ifdef MAGLOC_HAVE_LOCALIZER
TEST(FirmwareInTheLoop, LocalizesTheMagnetFromTheStream) {
  const Rig rig = LoadRig(DefaultRigPath());
  const MagnetScene scene = Scene(rig, {12, -8, 78}, {0.3, -0.2, 1.0});
  BoardThread board(MakeMagnetSceneField(rig, scene), Fast());
  HardwareSensorArray array(MakeSerialTransport(board.pty.slave_path()));
  std::string error;
  ASSERT_TRUE(array.Connect(&error)) << error;
  localize::LocalizerOptions lo;
  lo.kind = localize::LocalizerKind::kDipole;
  lo.sensor = sensors::Hmc5983Gain7();  // the noise model of what the board really is
  localize::LmLocalizer localizer(rig, lo);
  sensors::SensorFrame f;
  int solved = 0;
  for (int k = 0; k < 200 && solved < 10; ++k) {
    if (array.Read(&f, 0.2) != sensors::ReadStatus::kOk) continue;
    localize::LocalizerInput in;
    in.frame = &f;
    const localize::PoseEstimate e = localizer.Solve(in);
    if (e.status != localize::EstimateStatus::kOk &&
        e.status != localize::EstimateStatus::kColdStart) {
      ADD_FAILURE() << "solve " << k << ": " << localize::ToString(e.status) << " " << e.reason;
      continue;
    }
    ++solved;
    if (solved == 1) {
      std::printf("localized from the stream: (%.2f, %.2f, %.2f) mm, true (12, -8, 78) mm\n",
                  e.pose.position_m.x() * 1e3, e.pose.position_m.y() * 1e3,
                  e.pose.position_m.z() * 1e3);
    }
    EXPECT_LT((e.pose.position_m - scene.pose.position_m).norm(), 2e-3)
        << e.pose.position_m.transpose();
    EXPECT_LT(AngleBetween(e.pose.direction, scene.pose.direction), 0.05);
  }
  EXPECT_EQ(solved, 10);
}
#endif

}  // namespace
}  // namespace magloc::hw
