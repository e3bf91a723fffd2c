// End to end from the CLI: record -> calibrate -> error -> replay -> export, the coil test, and
// the exit status of bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"

namespace {

using Result = magloc::test::CliResult;

// `magloc ARGS`: exit status and stdout; its stderr into *err when asked.
Result Magloc(const std::string& args, std::string* err = nullptr) {
  Result r = magloc::test::RunMagloc(args);
  if (err != nullptr) *err = r.err;
  return r;
}

std::string Tmp(const std::string& name) {
  return "/tmp/magloc_cli_test_" + std::to_string(::getpid()) + "_" + name;
}

TEST(CalibCliTest, RecordCalibrateErrorReplayExportEndToEnd) {
  const std::string log = Tmp("run.lcmlog"), cal = Tmp("cal.yaml"), csv = Tmp("run.csv"), err = Tmp("error.csv");
  Result r = Magloc("record --source sim --path optotrak --sensor-errors 7 --duration 20 --rate 30 --seed 3 --out " +
                 log + " --json");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["frames"], 600);

  r = Magloc("calibrate --data optotrak --in " + log + " --out " + cal + " --injected " + log + ".injected.yaml --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  const double before = j["before"]["position_error_mm"], after = j["after"]["position_error_mm"];
  EXPECT_GT(before, 4.0 * after) << r.out;
  EXPECT_GT(j["before"]["orientation_error_rad"].get<double>(), 2.0 * j["after"]["orientation_error_rad"].get<double>());
  // The recovered parameters are near the injected ones (residual well below the injected size).
  const auto& rec = j["recovered_vs_injected_rms"];
  EXPECT_LT(rec["position_mm"]["residual"].get<double>(), 0.3 * rec["position_mm"]["injected"].get<double>());
  EXPECT_LT(rec["rotation_deg"]["residual"].get<double>(), 0.2 * rec["rotation_deg"]["injected"].get<double>());
  EXPECT_LT(rec["gain"]["residual"].get<double>(), 0.3 * rec["gain"]["injected"].get<double>());

  r = Magloc("error --data optotrak --in " + log + " --calibration " + cal + " --out " + err + " --json");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["frames"], 600);
  EXPECT_LT(nlohmann::json::parse(r.out)["position_error_mm"].get<double>(), before / 4.0);

  r = Magloc("replay " + log + " --fast --calibration " + cal + " --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto rj = nlohmann::json::parse(r.out);
  EXPECT_EQ(rj["frames"], 600);
  EXPECT_LT(rj["error"]["position_error_mm"].get<double>(), before / 4.0);

  r = Magloc("replay " + log + " --fast --simulated-sensors --json");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_LT(nlohmann::json::parse(r.out)["error"]["position_error_mm"].get<double>(), 1e-6);

  r = Magloc("export " + log + " --csv " + csv + " --json");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["rows"], 600);
  for (const auto& p : {log, cal, csv, err, log + ".injected.yaml"}) std::remove(p.c_str());
}

TEST(CalibCliTest, ReplayAtRecordedSpeedTakesRecordedTime) {
  const std::string log = Tmp("speed.lcmlog");
  ASSERT_EQ(Magloc("record --source sim --duration 1 --rate 20 --out " + log).status, 0);
  Result r = Magloc("replay " + log + " --speed 2 --json");
  ASSERT_EQ(r.status, 0);
  const double wall = nlohmann::json::parse(r.out)["wall_s"];
  EXPECT_GT(wall, 0.4);  // 0.95 s of frames at 2x
  EXPECT_LT(wall, 2.0);
  std::remove(log.c_str());
}

TEST(CalibCliTest, ReplayImplCalibIsRemovedWithAClearMessage) {
  const std::string ref = std::string(MAGLOC_DATA) + "/optotrak_errors5.lcmlog";
  std::string err;
  const Result r = Magloc("replay " + ref + " --fast --impl calib", &err);
  EXPECT_EQ(r.status, 2) << err;
  EXPECT_NE(err.find("--impl calib was removed"), std::string::npos) << err;
}

TEST(CalibCliTest, TruncatedReferenceLogReplaysItsValidPart) {
  const std::string ref = std::string(MAGLOC_DATA) + "/optotrak_errors5.lcmlog";
  std::ifstream in(ref, std::ios::binary);
  ASSERT_TRUE(in.good()) << ref;
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string log = Tmp("trunc.lcmlog");
  std::ofstream(log, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2 + 17));
  std::string err;
  // The runtime's localizer gates every frame of this log uncalibrated (a replay where nothing
  // converges exits 1); with the sensor errors it was made with as the calibration, it localizes.
  Result r =
      Magloc("replay " + log + " --fast --json --calibration " + ref + ".injected.yaml", &err);
  ASSERT_EQ(r.status, 0) << err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["log_report"]["complete"].get<bool>());
  EXPECT_NEAR(j["frames"].get<double>(), 150, 2);
  EXPECT_NE(err.find("stopped at byte"), std::string::npos) << err;
  std::remove(log.c_str());
}

TEST(CalibCliTest, CoilTestEmpiricalModelBeatsPhysical) {
  const std::string log = Tmp("coil.lcmlog");
  Result r = Magloc("coil-test --source sim --frames-per-step 2 --out " + log + " --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  const double phys = j["relative_error"]["physical"]["without_magnet"]["overall"];
  const double emp = j["relative_error"]["empirical"]["without_magnet"]["overall"];
  EXPECT_GT(phys, 0.01);
  // The HMC5983's post-overload offsets (a chip driven past 8.1 G shifts until its next
  // set/reset) do not repeat, so the empirical model cannot reach the noise floor: ~10x, not 20x.
  EXPECT_GT(phys, 5.0 * emp);
  // Each coil's gain, centre and tilt identified from the same data, against the truth.
  ASSERT_TRUE(j.contains("coil_identification")) << r.out;
  const auto& id = j["coil_identification"]["error_vs_truth"];
  EXPECT_LT(id["identified"]["gain_rms"].get<double>(), 0.1 * id["nominal"]["gain_rms"].get<double>());
  EXPECT_LT(id["identified"]["centre_rms_mm"].get<double>(), 0.1);
  EXPECT_LT(j["gain_matrix_error_vs_truth"]["empirical"].get<double>(), 2e-3);
  // The post-overload offsets' draws move this mean: 0.77-1.06 mm over seeds 1-4 with overload
  // judged on the field between frames too (issue 21), 0.79-1.06 mm before; physical: 13 mm.
  EXPECT_LT(j["localization"]["empirical"]["mean_position_error_mm"].get<double>(), 1.5);
  r = Magloc("coil-test --analyze " + log + " --json");
  ASSERT_EQ(r.status, 0);
  EXPECT_NEAR(nlohmann::json::parse(r.out)["relative_error"]["empirical"]["without_magnet"]["overall"].get<double>(),
              emp, 1e-12);
  std::remove(log.c_str());
}

TEST(CalibCliTest, BadInputGivesClearExitStatus) {
  std::string err;
  EXPECT_EQ(Magloc("replay /nonexistent/run.lcmlog", &err).status, 2);
  EXPECT_NE(err.find("no such file"), std::string::npos) << err;
  EXPECT_EQ(Magloc("calibrate --data plasma --in x --out y").status, 2);
  EXPECT_EQ(Magloc("record --source serial:/nonexistent/tty --duration 1 --out " + Tmp("x.lcmlog")).status, 1);
  // No board on the bus: a run-time failure (1); no --run: usage (2).
  EXPECT_EQ(Magloc("coil-test --source usb --run without --out " + Tmp("x.lcmlog")).status, 1);
  EXPECT_EQ(Magloc("coil-test --source usb --out " + Tmp("x.lcmlog")).status, 2);
  const std::string bad = Tmp("bad.yaml");
  std::ofstream(bad) << "format: something-else\n";
  const std::string ref = std::string(MAGLOC_DATA) + "/optotrak_errors5.lcmlog";
  EXPECT_EQ(Magloc("replay " + ref + " --fast --calibration " + bad, &err).status, 2);
  EXPECT_NE(err.find("format"), std::string::npos) << err;
  EXPECT_EQ(Magloc("calibrate --data maglev --in " + ref + " --out " + Tmp("c.yaml"), &err).status, 2);
  EXPECT_NE(err.find("currents"), std::string::npos) << err;
  std::remove(bad.c_str());
}

}  // namespace
