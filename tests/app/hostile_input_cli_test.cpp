// Hostile but fair input to the real magloc binary: malformed files, absurd flags, outputs that
// are inputs, full disks, garbage on a serial line. Every case must end within seconds with a
// clear message and exit 1 (the run failed) or 2 (bad usage or a bad input file), stay within
// a memory limit, and leave an existing output untouched.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"
#include "magloc/bus/recording.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"

namespace {

using magloc::bus::LogWriter;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// Exit status; 124 = killed by the time limit; -1 = signal.
using Result = magloc::test::CliResult;

std::string Dir() {
  static const std::string dir = [] {
    std::string tmpl = ::testing::TempDir() + "magloc_hostile_XXXXXX";
    if (::mkdtemp(tmpl.data()) == nullptr) std::abort();
    return tmpl + "/";
  }();
  return dir;
}

// Removes the temporary folder after the last test.
class RemoveDir : public ::testing::Environment {
 public:
  void TearDown() override {
    const std::string dir = Dir();
    if (dir.find("magloc_hostile_") != std::string::npos) {
      (void)!std::system(("rm -rf '" + dir + "'").c_str());
    }
  }
};
::testing::Environment* const kRemoveDir = ::testing::AddGlobalTestEnvironment(new RemoveDir);

using magloc::test::ReadFile;
using magloc::test::WriteFile;

bool Exists(const std::string& path) { return ::access(path.c_str(), F_OK) == 0; }

// Runs `magloc ARGS` from the source tree with a time limit and an address-space limit (a
// runaway allocation fails instead of taking the machine). Sanitizer builds reserve terabytes
// of shadow address space, so under ASan/TSan the time limit alone stands guard.
Result Magloc(const std::string& args, int seconds = 20) {
  static const bool sanitized =
      std::getenv("ASAN_OPTIONS") != nullptr || std::getenv("TSAN_OPTIONS") != nullptr;
  return magloc::test::RunShell(std::string("cd " MAGLOC_SOURCE " && ") +
                                (sanitized ? "" : "ulimit -v 4000000 && ") + "timeout -k 2 " +
                                std::to_string(sanitized ? 3 * seconds : seconds) +
                                " " MAGLOC_BIN " " + args);
}

#define EXPECT_EXIT_WITH(r, code, text)                                             \
  do {                                                                              \
    EXPECT_EQ((r).status, code) << "stderr: " << (r).err << "\nstdout: " << (r).out; \
    EXPECT_NE((r).err.find(text), std::string::npos) << "stderr: " << (r).err;      \
    EXPECT_LT((r).err.size(), 2000u) << "stderr is flooded";                        \
  } while (0)

// ---- Crafted logs ------------------------------------------------------------------------
struct LogSpec {
  int frames = 100;
  int sensors = 16;
  double field_T = 1e-5;        ///< Every axis reads this (NaN allowed).
  bool valid = true;
  bool truth = true;
  bool currents = false;
  double current_A = 0.0;       ///< Every coil current (NaN allowed).
  std::int64_t jump_at = -1;    ///< Frame index from which the time jumps by jump_us.
  std::int64_t jump_us = 0;
};

std::string WriteLog(const std::string& name, const LogSpec& spec) {
  std::string path = Dir() + name;
  LogWriter w(path);
  magloc::lcmt_sensor_frame f;
  magloc::lcmt_magnet_pose p;
  magloc::lcmt_coil_currents c;
  for (int k = 0; k < spec.frames; ++k) {
    std::int64_t t = 1000000 + 6250 * static_cast<std::int64_t>(k);
    if (spec.jump_at >= 0 && k >= spec.jump_at) t += spec.jump_us;
    magloc::sensors::SensorFrame frame;
    frame.Reset(spec.sensors, t);
    frame.sequence = static_cast<std::uint32_t>(k);
    for (int i = 0; i < frame.num_axes(); ++i) {
      frame.valid[static_cast<std::size_t>(i)] = spec.valid;
      frame.field_T(i) = spec.field_T;
    }
    if (spec.truth) {
      magloc::MagnetPose pose;
      pose.position_m = Eigen::Vector3d(0.001 * (k % 10), 0.0, 0.08);
      magloc::bus::PoseToLcm(pose, t, t, "optotrak", &p);
      w.Write(magloc::bus::PoseChannel("optotrak"), t, p);
    }
    if (spec.currents) {
      magloc::bus::CurrentsToLcm(Eigen::VectorXd::Constant(27, spec.current_A), t, true, &c);
      w.Write(magloc::bus::kChannelCurrents, t, c);
    }
    magloc::bus::FrameToLcm(frame, t, "test", 0, &f);
    // FrameToLcm writes 0 for invalid axes; write the raw value as a corrupt source would.
    for (int i = 0; i < frame.num_axes(); ++i) f.field_T[static_cast<std::size_t>(i)] = spec.field_T;
    w.Write(magloc::bus::kChannelFrameRaw, t, f);
  }
  w.Close();
  return path;
}

std::string SimLog() {
  static const std::string path = [] {
    std::string p = Dir() + "sim.lcmlog";
    const Result r = Magloc("record --source sim --path optotrak --duration 2 --rate 40 --out " + p);
    if (r.status != 0) ADD_FAILURE() << r.err;
    return p;
  }();
  return path;
}

// ---- 1. Hangs with runaway memory ---------------------------------------------------------
TEST(HostileCli, CoilTestAnalyzeWithNanCurrentsEnds) {
  LogSpec s;
  s.currents = true;
  s.current_A = kNan;
  const Result r = Magloc("coil-test --analyze " + WriteLog("nan_currents.lcmlog", s));
  EXPECT_TRUE(r.status == 1 || r.status == 2) << r.err;
  EXPECT_NE(r.err.find("no coil-test steps"), std::string::npos) << r.err;
}

TEST(HostileCli, RigFromDevZeroIsRefused) {
  const Result r = Magloc("rig --rig /dev/zero");
  EXPECT_EXIT_WITH(r, 2, "/dev/zero: is a device");
}

TEST(HostileCli, DirectoryAsInputIsRefused) {
  EXPECT_EXIT_WITH(Magloc("rig --rig " + Dir()), 2, "is a directory");
  EXPECT_EXIT_WITH(Magloc("localize --in " + Dir() + " --out " + Dir() + "p.csv"), 2, "is a directory");
  EXPECT_EXIT_WITH(Magloc("replay " + Dir() + " --fast"), 2, "is a directory");
  EXPECT_EXIT_WITH(Magloc("calibrate --in " + Dir() + " --out " + Dir() + "c.yaml"), 2, "is a directory");
}

// ---- 2. Endless runs -----------------------------------------------------------------------
TEST(HostileCli, ReplayOfALogWhoseClockJumpsReportsTheSpan) {
  LogSpec s;
  s.frames = 20;
  s.jump_at = 10;
  s.jump_us = 1000000000000000LL;
  const std::string log = WriteLog("jump.lcmlog", s);
  const Result r = Magloc("replay " + log);
  EXPECT_EXIT_WITH(r, 2, "jumps by 1e+09 s between frames 9 and 10");
}

TEST(HostileCli, SensorsStreamLimitsMustBeSane) {
  for (const char* bad : {"--duration -1", "--duration nan", "--duration 1e308", "--frames 0",
                          "--frames -5", "--frames 1.5"}) {
    const Result r = Magloc(std::string("sensors --source sim --stream ") + bad, 10);
    EXPECT_EQ(r.status, 2) << bad << ": " << r.err;
    EXPECT_NE(r.err.find(std::string(bad).substr(0, std::string(bad).find(' '))), std::string::npos)
        << r.err;
  }
}

// A pty whose far end sends nothing but garbage.
class GarbagePty {
 public:
  GarbagePty() {
    master_ = ::posix_openpt(O_RDWR | O_NOCTTY);
    if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0) std::abort();
    path_ = ::ptsname(master_);
    writer_ = std::thread([this] {
      std::uint32_t x = 12345;
      std::array<char, 256> junk{};
      while (!stop_.load()) {
        for (char& c : junk) {
          x = x * 1664525u + 1013904223u;
          c = static_cast<char>(x >> 24);
        }
        (void)!::write(master_, junk.data(), junk.size());
        char sink[256];
        const int fl = ::fcntl(master_, F_GETFL);
        ::fcntl(master_, F_SETFL, fl | O_NONBLOCK);
        while (::read(master_, sink, sizeof sink) > 0) {
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    });
  }
  ~GarbagePty() {
    stop_.store(true);
    writer_.join();
    ::close(master_);
  }
  const std::string& path() const { return path_; }

 private:
  int master_ = -1;
  std::string path_;
  std::atomic<bool> stop_{false};
  std::thread writer_;
};

TEST(HostileCli, SerialSourceOfGarbageGivesUpWithTheReason) {
  GarbagePty pty;
  Result r = Magloc("sensors --source serial:" + pty.path() + " --once", 15);
  EXPECT_EXIT_WITH(r, 1, "none forming a frame");
  EXPECT_EQ(r.err.find("no snapshot: connected"), std::string::npos) << r.err;
  r = Magloc("sensors --source serial:" + pty.path() + " --stream", 30);
  EXPECT_EXIT_WITH(r, 1, "gave up after 3 reconnects");
}

// ---- 3. Exit 0 on garbage ------------------------------------------------------------------
// A localizer flown alongside whose estimates were all rejected (the HMC5983 saturates in the
// coils' field: "outside space") has no error figure: null with count 0 in --json, said in
// words in the summary, never "rms 0.000 mm".
TEST(HostileCli, ALocalizerWithNothingScoredHasNoErrorFigure) {
  Result r = Magloc("sim levitate --lockstep --duration 2 --alongside maglev --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const nlohmann::json& m = j["localization_error_mm"]["maglev"];
  ASSERT_GT(m["estimates"].get<long>(), 100) << m.dump();
  ASSERT_EQ(m["good_fraction"].get<double>(), 0.0) << m.dump();
  EXPECT_EQ(m["count"].get<long>(), 0) << m.dump();
  EXPECT_TRUE(m["rms"].is_null()) << m.dump();
  EXPECT_TRUE(m["max"].is_null()) << m.dump();
  // The Optotrak that flew it is scored, with its count.
  const nlohmann::json& o = j["localization_error_mm"]["optotrak"];
  EXPECT_GT(o["count"].get<long>(), 1000) << o.dump();
  EXPECT_GT(o["rms"].get<double>(), 0.0) << o.dump();
  r = Magloc("sim levitate --lockstep --duration 2 --alongside maglev");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("maglev             localization: no estimate scored"), std::string::npos)
      << r.out;
  EXPECT_EQ(r.out.find("maglev             localization rms"), std::string::npos) << r.out;
}

TEST(HostileCli, CalibrateOnUnusableFramesFailsAndKeepsTheOutput) {
  const std::string out = Dir() + "existing_cal.yaml";
  for (const auto& [name, field, valid] :
       {std::tuple<const char*, double, bool>{"nan.lcmlog", kNan, true},
        {"inf.lcmlog", std::numeric_limits<double>::infinity(), true},
        {"invalid.lcmlog", 1e-5, false}}) {
    WriteFile(out, "precious\n");
    LogSpec s;
    s.field_T = field;
    s.valid = valid;
    const Result r = Magloc("calibrate --in " + WriteLog(name, s) + " --out " + out);
    EXPECT_EXIT_WITH(r, 1, "0 of 100 frames with truth have a valid reading");
    EXPECT_EQ(ReadFile(out), "precious\n") << name;
  }
  WriteFile(out, "precious\n");
  LogSpec zero;
  zero.field_T = 0.0;
  const Result r = Magloc("calibrate --in " + WriteLog("zero.lcmlog", zero) + " --out " + out, 60);
  EXPECT_EXIT_WITH(r, 1, "held-out frames localized");
  EXPECT_EQ(ReadFile(out), "precious\n");
}

TEST(HostileCli, ErrorWithNothingLocalizedFailsWithoutOutput) {
  LogSpec s;
  s.field_T = 0.0;
  const std::string out = Dir() + "error_none.csv";
  const Result r = Magloc("error --in " + WriteLog("zero_err.lcmlog", s) + " --out " + out + " --json", 60);
  EXPECT_EXIT_WITH(r, 1, "0 of 100 frames localized");
  EXPECT_FALSE(Exists(out));
  EXPECT_EQ(r.out.find("position_error_mm"), std::string::npos) << r.out;
}

TEST(HostileCli, ReplayWithNothingConvergedFails) {
  LogSpec s;
  s.field_T = 0.0;
  const Result r = Magloc("replay " + WriteLog("zero_replay.lcmlog", s) + " --fast --json", 60);
  EXPECT_EXIT_WITH(r, 1, "0 of 100 frames converged");
  EXPECT_EQ(r.out.find("position_error_mm"), std::string::npos) << r.out;
}

TEST(HostileCli, CoilTestOfNanFramesSavesNoModel) {
  LogSpec s;
  s.field_T = kNan;
  s.currents = true;
  s.current_A = 0.1;
  const std::string model = Dir() + "nan_model.yaml";
  const Result r = Magloc("coil-test --analyze " + WriteLog("nan_coil.lcmlog", s) + " --save-model " + model);
  EXPECT_EXIT_WITH(r, 1, "have a valid reading");
  EXPECT_FALSE(Exists(model));
}

std::string CsvHeader(int sensors) {
  std::string h = "t";
  for (int s = 0; s < sensors; ++s) {
    for (const char* a : {"x", "y", "z"}) h += ",b" + std::to_string(s) + a;
  }
  return h + "\n";
}

TEST(HostileCli, LocalizeWithEveryRowFailingKeepsTheOutput) {
  const std::string in = Dir() + "bad_rows.csv", out = Dir() + "poses.csv";
  std::string csv = CsvHeader(16);
  for (int k = 0; k < 5; ++k) csv += std::to_string(k) + std::string(48, ',') + "\n";
  for (int k = 0; k < 5; ++k) csv += std::to_string(k) + ",abc\n";
  WriteFile(in, csv);
  WriteFile(out, "precious\n");
  const Result r = Magloc("localize --algo dipole --in " + in + " --out " + out);
  EXPECT_EXIT_WITH(r, 1, "0 of 10 rows converged");
  EXPECT_EQ(ReadFile(out), "precious\n");
}

TEST(HostileCli, LocalizeOntoItsOwnInputIsRefused) {
  const std::string in = Dir() + "self.csv";
  WriteFile(in, CsvHeader(16) + "0" + std::string(48, ',') + "\n");
  const std::string before = ReadFile(in);
  const Result r = Magloc("localize --algo dipole --in " + in + " --out " + in);
  EXPECT_EXIT_WITH(r, 2, "is also an input");
  EXPECT_EQ(ReadFile(in), before);
}

// ---- 4. Size checks --------------------------------------------------------------------------
TEST(HostileCli, LogOfTheWrongRigIsRefused) {
  const std::string out = Dir() + "cal64.yaml";
  const Result r = Magloc("calibrate --in " + SimLog() + " --out " + out + " --rig models/rig_64_sensors.yaml");
  EXPECT_EXIT_WITH(r, 2, "do not have the rig's 192 axes");
  EXPECT_FALSE(Exists(out));
  for (int sensors : {1, 32}) {
    LogSpec s;
    s.sensors = sensors;
    const Result q = Magloc("replay --fast " + WriteLog("axes" + std::to_string(sensors) + ".lcmlog", s));
    EXPECT_EXIT_WITH(q, 2, "do not have the rig's 48 axes");
  }
}

TEST(HostileCli, CalibrationOfTheWrongSizeIsRefused) {
  const std::string cal = Dir() + "cal3.yaml";
  std::string y = "format: magloc-array-calibration-1\nsensors:\n";
  for (int s = 0; s < 3; ++s) {
    y += "  - {rotation_deg: [0, 0, 0], position_offset_mm: [0, 0, 0], offset_gauss: [0, 0, 0], "
         "gain: [1, 1, 1], quadratic_per_gauss: [0, 0, 0], cubic_per_gauss2: [0, 0, 0]}\n";
  }
  WriteFile(cal, y);
  const Result r = Magloc("replay --fast " + SimLog() + " --calibration " + cal);
  EXPECT_EXIT_WITH(r, 2, "the calibration has 3 sensors");
}

// ---- 5. Non-finite or overflowing numbers --------------------------------------------------
std::string CoilModel(const std::string& name, const std::string& value) {
  std::string y = "format: magloc-coil-model-1\nrows: 48\ncoils: 27\ngain_gauss_per_A:\n";
  for (int i = 0; i < 48; ++i) {
    y += "  - [";
    for (int c = 0; c < 27; ++c) y += std::string(c ? ", " : "") + (i == 5 && c == 3 ? value : "1.5");
    y += "]\n";
  }
  WriteFile(Dir() + name, y);
  return Dir() + name;
}

TEST(HostileCli, CoilModelsWithNonFiniteGainsAreRefused) {
  for (const char* v : {".nan", ".inf", "1e400", "abc"}) {
    const Result r = Magloc("replay --fast --algo maglev " + SimLog() + " --coil-model " + CoilModel("m.yaml", v));
    EXPECT_EXIT_WITH(r, 2, "gain_gauss_per_A[5][3]");
  }
  std::string zero = "format: magloc-coil-model-1\nrows: 48\ncoils: 1\ngain_gauss_per_A:\n";
  for (int i = 0; i < 48; ++i) zero += "  - [0]\n";
  WriteFile(Dir() + "zero_model.yaml", zero);
  const Result r = Magloc("coil-test --analyze " + SimLog() + " --coil-model " + Dir() + "zero_model.yaml");
  EXPECT_EXIT_WITH(r, 2, "zero gain on every axis");
}

std::string RigWith(const std::string& name, const std::string& from, const std::string& to) {
  std::string y = ReadFile(std::string(MAGLOC_SOURCE) + "/models/default_rig.yaml");
  const auto at = y.find(from);
  if (at == std::string::npos) ADD_FAILURE() << "no '" << from << "' in the default rig";
  y.replace(at, from.size(), to);
  WriteFile(Dir() + name, y);
  return Dir() + name;
}

TEST(HostileCli, RigFileTypeErrorsNameFileAndKey) {
  struct Case {
    std::string from, to, message;
  } cases[] = {
      {"name: default", "name: {a: 1}", "name: expected text"},
      {"shape: cylinder", "shape: [1]", "magnet.shape: expected text"},
      {"magnet:", "? {a: 1}\n: 2\nmagnet:", "a key must be a plain name"},
      {"magnet:", "magnet: {}\nmagnet:", "duplicate key 'magnet'"},
  };
  for (const Case& c : cases) {
    const std::string path = RigWith("typed.yaml", c.from, c.to);
    const Result r = Magloc("rig --rig " + path);
    EXPECT_EXIT_WITH(r, 2, c.message);
    EXPECT_NE(r.err.find(path), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("bad conversion"), std::string::npos) << r.err;
  }
}

TEST(HostileCli, RigTurnsBeyondAnIntAreRefused) {
  const Result r = Magloc("rig --rig " + RigWith("turns.yaml", "turns: 1000", "turns: 1e10"));
  EXPECT_EXIT_WITH(r, 2, "turns: must be at most 1e+07");
}

TEST(HostileCli, AbsurdFlagsAreRefused) {
  struct Case {
    std::string args, flag;
  } cases[] = {
      {"sim levitate --lockstep --duration 1e308", "--duration"},
      {"sim levitate --lockstep --height-mm nan", "--height-mm"},
      {"sim levitate --lockstep --coil-model calibrated:1e9", "--coil-model calibrated:FRAMES"},
      {"sim levitate --lockstep --coil-model calibrated:2.5", "--coil-model calibrated:FRAMES"},
      {"replay --fast --noise-gauss -1 x.lcmlog", "--noise-gauss"},
      {"calibrate --in x --out y --block 0", "--block"},
      {"calibrate --in x --out y --every -3", "--every"},
      {"viewer --at -1", "--at"},
      {"record --source sim --out x.lcmlog --duration nan", "--duration"},
  };
  for (const Case& c : cases) {
    const Result r = Magloc(c.args, 10);
    EXPECT_EXIT_WITH(r, 2, c.flag + ":");
    EXPECT_EQ(r.err.find("179769313486231"), std::string::npos) << "DBL_MAX in full: " << r.err;
  }
}

// ---- 6. Full disk --------------------------------------------------------------------------
TEST(HostileCli, FullDiskIsNoticed) {
  // localize input from the simulated log: export's columns, renamed t, b<s><axis> (gauss).
  const std::string exported = Dir() + "exported.csv", in = Dir() + "readings.csv";
  const Result e = Magloc("export " + SimLog() + " --csv " + exported);
  ASSERT_EQ(e.status, 0) << e.err;
  std::string csv = ReadFile(exported);
  std::string header = csv.substr(0, csv.find('\n'));
  header.replace(0, 3, "t");
  for (std::size_t at; (at = header.find("_gauss")) != std::string::npos;) header.erase(at, 6);
  WriteFile(in, header + csv.substr(csv.find('\n')));
  const std::string ok = Dir() + "poses_ok.csv";
  ASSERT_EQ(Magloc("localize --algo dipole --in " + in + " --out " + ok).status, 0);
  Result r = Magloc("localize --algo dipole --in " + in + " --out /dev/full");
  EXPECT_EXIT_WITH(r, 1, "/dev/full");
  EXPECT_NE(r.err.find("No space left"), std::string::npos) << r.err;
  r = Magloc("export " + SimLog() + " --csv /dev/full");
  EXPECT_EXIT_WITH(r, 1, "/dev/full");
}

TEST(HostileCli, CoilTestSaveModelOnAFullDiskFails) {
  const std::string log = Dir() + "coil.lcmlog";
  Result r = Magloc("coil-test --source sim --frames-per-step 1 --out " + log, 60);
  ASSERT_EQ(r.status, 0) << r.err;
  r = Magloc("coil-test --analyze " + log + " --save-model /dev/full", 60);
  EXPECT_EXIT_WITH(r, 1, "/dev/full");
  EXPECT_EQ(r.out.find("saved to"), std::string::npos) << r.out;
}

// ---- 7. Outputs destroyed ------------------------------------------------------------------
TEST(HostileCli, CalibrateWithABadInjectedFileLeavesTheOutput) {
  const std::string out = Dir() + "keep.yaml", garbage = Dir() + "garbage.yaml";
  WriteFile(out, "precious\n");
  WriteFile(garbage, "format: [\n");
  const Result r = Magloc("calibrate --in " + SimLog() + " --out " + out + " --injected " + garbage);
  EXPECT_EXIT_WITH(r, 2, garbage);
  EXPECT_EQ(ReadFile(out), "precious\n");
}

TEST(HostileCli, OutputsOntoTheirOwnInputAreRefused) {
  const std::string log = Dir() + "own.lcmlog";
  WriteFile(log, ReadFile(SimLog()));
  const std::string before = ReadFile(log);
  EXPECT_EXIT_WITH(Magloc("export " + log + " --csv " + log), 2, "is also an input");
  EXPECT_EXIT_WITH(Magloc("replay --fast " + log + " --out " + log), 2, "is also an input");
  EXPECT_EXIT_WITH(Magloc("calibrate --in " + log + " --out " + log), 2, "is also an input");
  EXPECT_EQ(ReadFile(log), before);
}

// ---- 8. Exit codes and messages ------------------------------------------------------------
TEST(HostileCli, BadLogsExitTwoInMagglocsWords) {
  const std::string junk = Dir() + "junk.lcmlog";
  std::string bytes;
  for (int k = 0; k < 4000; ++k) bytes += static_cast<char>((k * 7919) & 0xff);
  WriteFile(junk, bytes);
  for (const std::string& cmd : {"replay --fast " + junk, "export " + junk + " --csv " + Dir() + "j.csv",
                                 "calibrate --in " + junk + " --out " + Dir() + "j.yaml",
                                 "error --in " + junk + " --out " + Dir() + "j2.csv",
                                 "coil-test --analyze " + junk}) {
    const Result r = Magloc(cmd);
    EXPECT_EXIT_WITH(r, 2, "no sensor frames");
    EXPECT_EQ(r.err.find("Invalid header"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("Log event has invalid"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(Exists(Dir() + "j.csv"));
}

TEST(HostileCli, LogWithoutTruthIsABadInput) {
  LogSpec s;
  s.truth = false;
  const Result r = Magloc("calibrate --in " + WriteLog("no_truth.lcmlog", s) + " --out " + Dir() + "nt.yaml");
  EXPECT_EXIT_WITH(r, 2, "no ground-truth poses");
}

}  // namespace
