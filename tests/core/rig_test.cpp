// Rig loading: the default rig matches DESIGN.md's numbers (computed here independently),
// and malformed files give "file: key: what is wrong".
#include <chrono>
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc {
namespace {

TEST(Rig, DefaultRigHasThesisLayout) {
  const Rig rig = LoadRig(DefaultRigPath());
  ASSERT_EQ(rig.num_sensors(), 16);
  ASSERT_EQ(rig.num_coils(), 27);
  // Column-major numbering, 38 mm pitch (Table 3-4): index 4c + r.
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 4; ++r) {
      const int index = 4 * c + r;
      const Eigen::Vector3d p = rig.sensors[static_cast<std::size_t>(index)].position_m;
      EXPECT_NEAR(p.x(), (c - 1.5) * 0.038, 1e-12);
      EXPECT_NEAR(p.y(), (1.5 - r) * 0.038, 1e-12);
      EXPECT_EQ(p.z(), 0.0);
    }
  }
  // Every coil has a neighbour exactly 35 mm away, and none closer.
  for (const CoilSpec& a : rig.coils) {
    double nearest = 1e9;
    for (const CoilSpec& b : rig.coils) {
      if (&a == &b) continue;
      nearest = std::min(nearest, (a.centre_m - b.centre_m).norm());
    }
    EXPECT_NEAR(nearest, 0.035, 1e-6);
    EXPECT_NEAR(a.centre_m.z() - 0.5 * a.height_m, 0.015, 1e-12) << "coil bottoms at 15 mm";
    EXPECT_EQ(a.turns, 1000);
  }
  EXPECT_NEAR(rig.coil_top_z_m(), 0.042, 1e-12);
  EXPECT_NEAR(rig.workspace.z_min_m, 0.062, 1e-12);
  EXPECT_NEAR(rig.workspace.z_max_m, 0.102, 1e-12);
}

TEST(Rig, MagnetMomentAndMassFromDimensions) {
  const Rig rig = LoadRig(DefaultRigPath());
  // V = pi (3.175 mm)^2 (6.35 mm) = 2.0110e-7 m^3; M_T = Br V / mu0; m = rho V.
  const double volume = 3.14159265358979 * 3.175e-3 * 3.175e-3 * 6.35e-3;
  EXPECT_NEAR(rig.magnet.Volume_m3(), volume, 1e-15);
  EXPECT_NEAR(rig.magnet.Moment_Am2(), 1.3 * volume / (4e-7 * 3.14159265358979), 1e-9);
  EXPECT_NEAR(rig.magnet.Moment_Am2(), 0.2080, 5e-4);
  EXPECT_NEAR(rig.magnet.Mass_kg(), 7500 * volume, 1e-12);
}

TEST(Rig, SixtyFourSensorRig) {
  const Rig rig = LoadRig(ModelsDir() + "/rig_64_sensors.yaml");
  EXPECT_EQ(rig.num_sensors(), 64);
  EXPECT_NEAR((rig.sensors[1].position_m - rig.sensors[0].position_m).norm(), 0.009, 1e-12);
}

std::string ErrorOf(const std::string& yaml) {
  try {
    ParseRig(yaml, "bad.yaml");
  } catch (const RigError& e) {
    return e.what();
  }
  return "";
}

const char* kGood = R"(
name: t
sensors: [{position_mm: [0, 0, 0]}, {position_mm: [38, 0, 0]}, {position_mm: [0, 38, 0]}]
coils:
  defaults: {inner_diameter_mm: 12.5, outer_diameter_mm: 25, height_mm: 27, turns: 1000}
  list: [{centre_mm: [0, 0, 28.5]}]
magnet: {shape: cylinder, diameter_mm: 6.35, length_mm: 6.35, remanence_T: 1.3, density_kgpm3: 7500}
)";

TEST(Rig, GoodMinimalFileParses) {
  EXPECT_EQ(ErrorOf(kGood), "");
  const Rig rig = ParseRig(kGood, "x");
  EXPECT_EQ(rig.num_coils(), 1);
  EXPECT_DOUBLE_EQ(rig.coils[0].outer_radius_m, 0.0125);
}

TEST(Rig, ErrorsNameFileKeyAndProblem) {
  auto replace = [](std::string s, const std::string& from, const std::string& to) {
    const auto pos = s.find(from);
    EXPECT_NE(pos, std::string::npos) << from;
    return s.replace(pos, from.size(), to);
  };
  const std::string good = kGood;
  EXPECT_EQ(ErrorOf(replace(good, "remanence_T: 1.3", "remanence_T: -1")),
            "bad.yaml: magnet.remanence_T: must be positive, got -1");
  EXPECT_EQ(ErrorOf(replace(good, "[38, 0, 0]", "[38, 0]")),
            "bad.yaml: sensors[1].position_mm: expected a list of 3 numbers [x, y, z]");
  EXPECT_EQ(ErrorOf(replace(good, "[38, 0, 0]", "[0, 0, 0]")),
            "bad.yaml: sensors[1].position_mm: coincides with sensors[0]");
  EXPECT_EQ(ErrorOf(replace(good, "outer_diameter_mm: 25", "outer_diameter_mm: 10")),
            "bad.yaml: coils.defaults.outer_diameter_mm: must be larger than inner_diameter_mm");
  EXPECT_EQ(ErrorOf(replace(good, "turns: 1000", "turns: abc")),
            "bad.yaml: coils.defaults.turns: expected a number, got 'abc'");
  EXPECT_EQ(ErrorOf(replace(good, "name: t", "nme: t")).rfind("bad.yaml: nme: unknown key", 0), 0u);
  EXPECT_EQ(ErrorOf(replace(good, "magnet:", "magnt:")).rfind("bad.yaml: magnt: unknown key", 0), 0u);
  EXPECT_EQ(ErrorOf("sensors: [{position_mm: [0, 0, 0]}"),
            ErrorOf("sensors: [{position_mm: [0, 0, 0]}"));  // deterministic
  EXPECT_NE(ErrorOf("sensors: [{position_mm: [0, 0, 0]}").find("YAML syntax error"),
            std::string::npos);
  EXPECT_EQ(ErrorOf(replace(good, "list: [{centre_mm: [0, 0, 28.5]}]",
                            "list: [{centre_mm: [0, 0, 28.5]}, {centre_mm: [20, 0, 28.5]}]")),
            "bad.yaml: coils.list[1].centre_mm: overlaps coils.list[0] (centres 20 mm apart)");
}

// A rig the later stages cannot use is refused whole at load (a bad file, exit 2), not found
// out by the coil array or the localizer mid-run (a failed run, exit 1).
TEST(Rig, IsValidatedWholeAtLoad) {
  auto replace = [](std::string s, const std::string& from, const std::string& to) {
    const auto pos = s.find(from);
    EXPECT_NE(pos, std::string::npos) << from;
    return s.replace(pos, from.size(), to);
  };
  const std::string good = kGood;
  EXPECT_EQ(ErrorOf(replace(good, "list: [{centre_mm: [0, 0, 28.5]}]", "list: []")),
            "bad.yaml: coils.list: expected at least one coil, got none");
  EXPECT_EQ(ErrorOf(replace(good, ", {position_mm: [0, 38, 0]}", "")),
            "bad.yaml: sensors: expected 3 to 64 sensors (the localizer's range), got 2");
  std::string many = "sensors:\n";
  for (int i = 0; i <= sensors::kMaxSensors; ++i) {
    many += "  - {position_mm: [" + std::to_string(10 * i) + ", 0, 0]}\n";
  }
  const std::string tail = good.substr(good.find("coils:"));
  EXPECT_EQ(ErrorOf(many + tail),
            "bad.yaml: sensors: expected 3 to 64 sensors (the localizer's range), got 65");
  // The upper end is the localizer's capacity: one sensor fewer loads.
  EXPECT_EQ(ErrorOf(many.substr(0, many.rfind("  - ")) + tail), "");
  EXPECT_EQ(ErrorOf(good + "workspace: {height_above_coils_mm: [20, 1e30], xy_radius_mm: 80}\n"),
            "bad.yaml: workspace.height_above_coils_mm: max must be at most 1000 mm, got 1e+30");
  EXPECT_EQ(ErrorOf(good + "workspace: {height_above_coils_mm: [20, 60], xy_radius_mm: 1e30}\n"),
            "bad.yaml: workspace.xy_radius_mm: must be at most 1000, got 1e+30");
  EXPECT_EQ(ErrorOf(good + "workspace: {height_above_coils_mm: [20, .inf], xy_radius_mm: 80}\n"),
            "bad.yaml: workspace.height_above_coils_mm[1]: must be finite");
  EXPECT_EQ(ErrorOf(replace(good, "[38, 0, 0]", "[.nan, 0, 0]")),
            "bad.yaml: sensors[1].position_mm[0]: must be finite");
  EXPECT_EQ(ErrorOf(good + "workspace: {height_above_coils_mm: [20, 60], xy_radius_mm: 80}\n"), "");
}

// A YAML alias bomb (nine levels of nine aliases: 9^9 nodes once expanded, 429 bytes) is
// refused before it is walked; anchors and aliases have no use in the project's files.
TEST(Rig, AnchorsAndAliasesAreRefusedAtOnce) {
  std::string bomb =
      "a: &a [\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\"]\n";
  for (char c = 'b'; c <= 'i'; ++c) {
    const std::string prev(1, static_cast<char>(c - 1));
    bomb += std::string(1, c) + ": &" + c + " [";
    for (int k = 0; k < 9; ++k) bomb += (k ? ",*" : "*") + prev;
    bomb += "]\n";
  }
  const auto t0 = std::chrono::steady_clock::now();
  const std::string why = ErrorOf(bomb);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(why, "bad.yaml: line 1: anchor '&a': YAML anchors and aliases are not accepted")
      << bomb.size() << " bytes";
  EXPECT_LT(ms, 100.0) << why;
  EXPECT_EQ(ErrorOf(std::string(kGood) + "extra: &x 1\nmore: *x\n"),
            "bad.yaml: line 8: anchor '&x': YAML anchors and aliases are not accepted");
}

TEST(Rig, EddyLagOfTheSensorBoardIsReadAndValidated) {
  const std::string good = kGood;
  EXPECT_EQ(ParseRig(good, "x").eddy_tau_s, 0.0);  // absent: no lag
  EXPECT_DOUBLE_EQ(ParseRig(good + "sensor_board: {eddy_tau_ms: 1.5}\n", "x").eddy_tau_s, 1.5e-3);
  EXPECT_EQ(ErrorOf(good + "sensor_board: {eddy_tau_ms: -1}\n"),
            "bad.yaml: sensor_board.eddy_tau_ms: expected 0..100 ms, got -1");
  EXPECT_EQ(ErrorOf(good + "sensor_board: {eddy_tau_ms: 500}\n"),
            "bad.yaml: sensor_board.eddy_tau_ms: expected 0..100 ms, got 500");
  EXPECT_EQ(ErrorOf(good + "sensor_board: {eddy_tau_ms: fast}\n"),
            "bad.yaml: sensor_board.eddy_tau_ms: expected a number, got 'fast'");
  EXPECT_EQ(ErrorOf(good + "sensor_board: {eddy_ms: 1}\n").rfind(
                "bad.yaml: sensor_board.eddy_ms: unknown key", 0),
            0u);
}

TEST(Rig, MissingFile) {
  try {
    LoadRig("/nonexistent/rig.yaml");
    FAIL() << "expected RigError";
  } catch (const RigError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/rig.yaml: no such file");
  }
}

TEST(Pose, AngleBetween) {
  EXPECT_NEAR(AngleBetween(Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()), kPi / 2, 1e-15);
  EXPECT_NEAR(AngleBetween(Eigen::Vector3d(1, 1e-9, 0), Eigen::Vector3d::UnitX()), 1e-9, 1e-20);
  EXPECT_NEAR(AngleBetween(Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitZ()), kPi, 1e-15);
}

}  // namespace
}  // namespace magloc
