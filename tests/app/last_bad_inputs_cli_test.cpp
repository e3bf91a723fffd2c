// The last bad inputs of issue 22 on the real magloc binary: rigs the later stages cannot use,
// YAML alias bombs, calibrations and coil models fitted from nothing (or that make things
// worse), errors scored against reference poses that are no poses. Each ends with exit 1 (the
// run failed) or 2 (a bad file), a clear message, and no output written.
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <limits>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"
#include "magloc/bus/recording.h"

namespace {

using magloc::test::CliResult;
using magloc::test::PathExists;
using magloc::test::ReadFile;
using magloc::test::WriteFile;

const magloc::test::TempDir& Dir() {
  static const magloc::test::TempDir dir("magloc_last_bad_");
  return dir;
}
std::string PathOf(const std::string& name) { return Dir().Path(name); }

// `magloc ARGS` from the source tree, with a time limit.
CliResult Magloc(const std::string& args, int seconds = 60) {
  return magloc::test::RunShell(std::string("cd " MAGLOC_SOURCE " && timeout -k 2 ") +
                                std::to_string(seconds) + " " MAGLOC_BIN " " + args);
}

#define EXPECT_EXIT_WITH(r, code, text)                                              \
  do {                                                                               \
    EXPECT_EQ((r).status, code) << "stderr: " << (r).err << "\nstdout: " << (r).out; \
    EXPECT_NE((r).err.find(text), std::string::npos) << "stderr: " << (r).err;       \
    EXPECT_LT((r).err.size(), 2000u) << "stderr is flooded";                         \
  } while (0)

std::string RigWith(const std::string& name, const std::string& from, const std::string& to) {
  std::string y = ReadFile(std::string(MAGLOC_SOURCE) + "/models/default_rig.yaml");
  const auto at = y.find(from);
  if (at == std::string::npos) ADD_FAILURE() << "no '" << from << "' in the default rig";
  y.replace(at, from.size(), to);
  WriteFile(PathOf(name), y);
  return PathOf(name);
}

// Nine levels of nine aliases: 9^9 nodes once walked.
std::string AliasBomb() {
  std::string y =
      "a: &a [\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\"]\n";
  for (char c = 'b'; c <= 'i'; ++c) {
    y += std::string(1, c) + ": &" + c + " [";
    for (int k = 0; k < 9; ++k) y += std::string(k ? ",*" : "*") + static_cast<char>(c - 1);
    y += "]\n";
  }
  return y;
}

// A recorded optotrak session of the simulated rig with injected array errors (seeded).
const std::string& SessionLog() {
  static const std::string path = [] {
    std::string p = PathOf("session.lcmlog");
    const CliResult r = Magloc(
        "record --source sim --path optotrak --duration 10 --rate 20 "
        "--sensor-errors 3 --seed 5 --out " +
        p);
    if (r.status != 0) ADD_FAILURE() << r.err;
    return p;
  }();
  return path;
}

// The session with its samples changed by `edit`, written as a new log.
template <typename Edit>
std::string EditedSession(const std::string& name, Edit edit) {
  magloc::bus::Recording rec = magloc::bus::LoadRecording(SessionLog());
  for (std::size_t k = 0; k < rec.samples.size(); ++k) edit(k, &rec.samples[k]);
  std::string path = PathOf(name);
  magloc::bus::LogWriter w(path);
  magloc::bus::WriteSamples(rec.samples, "sim edited", "optotrak", &w);
  w.Close();
  return path;
}

// ---- Rigs: every error at load, exit 2 ------------------------------------------------------
TEST(LastBadInputsCli, RigsTheLaterStagesCannotUseAreRefusedAtLoad) {
  struct Case {
    std::string from, to, message;
  } cases[] = {
      {"xy_radius_mm: 80", "xy_radius_mm: 1e30", "workspace.xy_radius_mm: must be at most 1000"},
      {"height_above_coils_mm: [20, 60]", "height_above_coils_mm: [20, 1e30]",
       "workspace.height_above_coils_mm: max must be at most 1000 mm"},
  };
  for (const Case& c : cases) {
    const std::string rig = RigWith("bad_rig.yaml", c.from, c.to);
    EXPECT_EXIT_WITH(Magloc("rig --rig " + rig), 2, c.message);
  }
  // No coils: refused by `rig` (it loaded before) and by a command that builds the coils (it
  // failed there with exit 1, "MakeCoilArray: the rig has no coils").
  std::string y = ReadFile(std::string(MAGLOC_SOURCE) + "/models/default_rig.yaml");
  const auto list = y.find("  list:");
  ASSERT_NE(list, std::string::npos);
  const auto magnet = y.find("\nmagnet:");
  ASSERT_NE(magnet, std::string::npos);
  y = y.substr(0, list) + "  list: []" + y.substr(magnet);
  WriteFile(PathOf("no_coils.yaml"), y);
  for (const std::string& cmd :
       {std::string("rig"), std::string("sim localize --frames 10 --algo maglev")}) {
    const CliResult r = Magloc(cmd + " --rig " + PathOf("no_coils.yaml"));
    EXPECT_EXIT_WITH(r, 2, "coils.list: expected at least one coil, got none");
    EXPECT_EQ(r.err.find("MakeCoilArray"), std::string::npos) << r.err;
  }
}

// ---- YAML: anchors and aliases refused in every file, at once -------------------------------
TEST(LastBadInputsCli, AliasBombsAreRefusedInMilliseconds) {
  const std::string bomb = PathOf("bomb.yaml");
  WriteFile(bomb, AliasBomb());
  const auto t0 = std::chrono::steady_clock::now();
  const CliResult r = Magloc("rig --rig " + bomb, 20);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EXIT_WITH(r, 2, bomb + ": line 1: anchor '&a': YAML anchors and aliases are not accepted");
  EXPECT_LT(ms, 2000.0) << "the whole process, start to exit";
  std::printf("alias bomb of %zu bytes refused by `magloc rig` in %.0f ms\n", AliasBomb().size(),
              ms);
  // A calibration and a coil model (empirical, or identified coils): the same reader.
  for (const std::string& args :
       {"replay --fast " + SessionLog() + " --calibration " + bomb,
        "replay --fast --algo maglev " + SessionLog() + " --coil-model " + bomb,
        "sim levitate --lockstep --duration 0.1 --coil-model " + bomb}) {
    const CliResult c = Magloc(args, 20);
    EXPECT_EXIT_WITH(c, 2,
                     bomb + ": line 1: anchor '&a': YAML anchors and aliases are not accepted");
  }
}

// ---- calibrate: nothing accepted, or worse than raw: exit 1, nothing written ----------------
TEST(LastBadInputsCli, CalibrateWritesNothingFromAbsurdPosesOrAWorseFit) {
  const std::string out = PathOf("cal.yaml");
  WriteFile(out, "precious\n");
  // Reference poses metres away: left out of the fit, none left (it wrote an identity).
  const std::string far =
      EditedSession("far.lcmlog", [](std::size_t, magloc::sensors::RecordedSample* s) {
        s->truth.position_m = Eigen::Vector3d(5.0, -5.0, 5.0);
      });
  CliResult r = Magloc("calibrate --in " + far + " --out " + out);
  EXPECT_EXIT_WITH(r, 1, "at least 20 frames with ground truth, got 0");
  EXPECT_NE(r.err.find("calibration not written"), std::string::npos) << r.err;
  EXPECT_EQ(ReadFile(out), "precious\n");
  // Training poses 15 mm off (the held-out blocks, every 5th of 10 frames, keep theirs).
  const std::string shifted =
      EditedSession("shifted.lcmlog", [](std::size_t k, magloc::sensors::RecordedSample* s) {
        if ((k / 10) % 5 != 4) s->truth.position_m.x() += 0.015;
      });
  r = Magloc("calibrate --in " + shifted + " --out " + out);
  EXPECT_EXIT_WITH(r, 1, "the fitted calibration makes the held-out error worse: ");
  EXPECT_NE(r.err.find(" mm with it, "), std::string::npos) << r.err;
  EXPECT_EQ(ReadFile(out), "precious\n");
  std::printf("%s", r.err.c_str());
  // The session itself calibrates (the refusals are not a refusal of everything).
  r = Magloc("calibrate --in " + SessionLog() + " --out " + PathOf("good_cal.yaml"));
  EXPECT_EQ(r.status, 0) << r.err;
}

// ---- error: reference poses that are no poses are counted, not scored -----------------------
TEST(LastBadInputsCli, ErrorDoesNotScoreAZeroReferenceDirection) {
  const std::string zero_dir =
      EditedSession("zero_dir.lcmlog", [](std::size_t, magloc::sensors::RecordedSample* s) {
        s->truth.direction = Eigen::Vector3d::Zero();
      });
  const std::string out = PathOf("err.csv");
  CliResult r = Magloc("error --in " + zero_dir + " --out " + out + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["orientation_error_rad"].is_null()) << j.dump();
  EXPECT_EQ(j["orientation_scored"].get<int>(), 0) << j.dump();
  EXPECT_GT(j["position_scored"].get<int>(), 100) << j.dump();
  EXPECT_GT(j["position_error_mm"].get<double>(), 0.0) << j.dump();
  r = Magloc("error --in " + zero_dir + " --out " + out);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("orientation not scored"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("with a zero or non-finite reference direction"), std::string::npos)
      << r.out;
  EXPECT_EQ(r.out.find("orientation 0.0"), std::string::npos) << r.out;
  // Nothing scoreable at all: exit 1, no CSV.
  const std::string absurd =
      EditedSession("absurd.lcmlog", [](std::size_t, magloc::sensors::RecordedSample* s) {
        s->truth.position_m = Eigen::Vector3d(1e6, 1e6, 1e6);
        s->truth.direction = Eigen::Vector3d::Zero();
      });
  const std::string none = PathOf("none.csv");
  r = Magloc("error --in " + absurd + " --out " + none + " --json");
  EXPECT_EXIT_WITH(r, 1, "localized frames scored");
  EXPECT_NE(r.err.find(": 0 of "), std::string::npos) << r.err;
  EXPECT_FALSE(PathExists(none));
  EXPECT_EQ(r.out.find("position_error_mm"), std::string::npos) << r.out;
}

// ---- coil-test --analyze: no model from 0 readings or with an absurd error ------------------
const std::string& CoilLog() {
  static const std::string path = [] {
    std::string p = PathOf("coil.lcmlog");
    const CliResult r = Magloc("coil-test --source sim --frames-per-step 1 --out " + p, 120);
    if (r.status != 0) ADD_FAILURE() << r.err;
    return p;
  }();
  return path;
}

TEST(LastBadInputsCli, CoilTestSavesNoModelFromNothingOrFromGarbage) {
  magloc::bus::Recording rec = magloc::bus::LoadRecording(CoilLog());
  ASSERT_GT(rec.samples.size(), 1000u);
  const std::string model = PathOf("model.yaml");
  const auto analyze = [&](const std::string& log) {
    return Magloc("coil-test --analyze " + log + " --save-model " + model, 120);
  };
  // Only the first 100 frames: the single steps of a few coils, no pair step.
  {
    std::vector<magloc::sensors::RecordedSample> first(rec.samples.begin(),
                                                       rec.samples.begin() + 100);
    magloc::bus::LogWriter w(PathOf("coil_first100.lcmlog"));
    magloc::bus::WriteSamples(first, "sim coil-test", "optotrak", &w);
    w.Close();
    const CliResult r = analyze(PathOf("coil_first100.lcmlog"));
    EXPECT_EXIT_WITH(r, 1, "no model written");
    EXPECT_FALSE(PathExists(model));
    std::printf("first 100 frames: %s", r.err.c_str());
  }
  // Currents a thousand times the test's: every reading with a current saturates.
  {
    std::vector<magloc::sensors::RecordedSample> huge = rec.samples;
    for (auto& s : huge) {
      if (s.currents_A.size() == 0 || s.currents_A.cwiseAbs().maxCoeff() == 0.0) continue;
      s.currents_A *= 1000.0;
      s.frame.valid.fill(false);  // every axis over range, as the chips flag it
    }
    magloc::bus::LogWriter w(PathOf("coil_huge.lcmlog"));
    magloc::bus::WriteSamples(huge, "sim coil-test", "optotrak", &w);
    w.Close();
    const CliResult r = analyze(PathOf("coil_huge.lcmlog"));
    EXPECT_EXIT_WITH(r, 1, "no model written");
    EXPECT_FALSE(PathExists(model));
    std::printf("huge currents: %s", r.err.c_str());
  }
  // The pair steps (the model's validation) read ten times the field: the fit is of single
  // steps, and its error on the pairs is absurd (about 90 %).
  {
    std::vector<magloc::sensors::RecordedSample> pairs = rec.samples;
    for (auto& s : pairs) {
      if (s.currents_A.size() > 0 && (s.currents_A.array() != 0.0).count() == 2) {
        s.frame.field_T *= 10.0;
      }
    }
    magloc::bus::LogWriter w(PathOf("coil_pairs.lcmlog"));
    magloc::bus::WriteSamples(pairs, "sim coil-test", "optotrak", &w);
    w.Close();
    const CliResult r = analyze(PathOf("coil_pairs.lcmlog"));
    EXPECT_EXIT_WITH(r, 1, "relative error on the pair steps without the magnet is ");
    EXPECT_NE(r.err.find("above 50 %"), std::string::npos) << r.err;
    EXPECT_FALSE(PathExists(model));
    std::printf("pair steps x10: %s", r.err.c_str());
  }
  // 2 % of the bytes flipped (seeded): whatever is left is not a coil test.
  {
    std::string bytes = ReadFile(CoilLog());
    std::mt19937 rng(22);
    std::uniform_int_distribution<std::size_t> at(0, bytes.size() - 1);
    for (std::size_t k = 0; k < bytes.size() / 50; ++k) bytes[at(rng)] ^= static_cast<char>(0x5a);
    WriteFile(PathOf("coil_flipped.lcmlog"), bytes);
    const CliResult r = analyze(PathOf("coil_flipped.lcmlog"));
    EXPECT_TRUE(r.status == 1 || r.status == 2) << r.err << r.out;
    EXPECT_FALSE(PathExists(model)) << r.out;
    std::printf("flipped bytes: exit %d, %s", r.status, r.err.c_str());
  }
  // The log itself gives a model (the refusals are not a refusal of everything).
  const CliResult r = analyze(CoilLog());
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(PathExists(model));
}

// ---- Long cells: quoted cut, with their length --------------------------------------------
TEST(LastBadInputsCli, LongBadCellsAreQuotedCut) {
  const std::string cell(100000, '9');
  // localize's CSV reader: a 100 KB cell that is not a number.
  std::string csv = "t";
  for (int s = 0; s < 16; ++s) {
    for (const char* a : {"x", "y", "z"}) csv += ",b" + std::to_string(s) + a;
  }
  csv += "\n0," + cell + "x" + std::string(47, ',') + "\n";
  WriteFile(PathOf("long_cell.csv"), csv);
  CliResult r = Magloc("localize --algo dipole --in " + PathOf("long_cell.csv") + " --out " +
                       PathOf("p.csv"));
  EXPECT_EQ(r.status, 1) << r.err.substr(0, 300);
  EXPECT_LT(r.err.size(), 2000u) << "stderr is flooded: " << r.err.size() << " bytes";
  EXPECT_NE(r.err.find("...' (100001 characters) is not a number"), std::string::npos)
      << r.err.substr(0, 500);
  // The rig loader: a 100 KB number, and a 100 KB key.
  r = Magloc("rig --rig " + RigWith("long_number.yaml", "turns: 1000", "turns: " + cell + "x"));
  EXPECT_EXIT_WITH(r, 2, "...' (100001 characters)");
  // (YAML itself refuses keys above 1024 characters.)
  r = Magloc("rig --rig " + RigWith("long_key.yaml", "name: default",
                                    "name: default\n" + std::string(1000, 'k') + ": 1"));
  EXPECT_EXIT_WITH(r, 2, "...' (1000 characters): unknown key");
}

}  // namespace
