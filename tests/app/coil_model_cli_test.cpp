// The coil model decides whether magnetic localization can close the loop (DESIGN.md): with
// realistic coil-model error (gain 2%, centre 0.5 mm, tilt 1 deg) the physical model loses the
// magnet at once, while a model fitted in place by the coil test (section 4.2.2) holds it.
// Runs the real binary, lockstep, seeded.
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"

namespace {

nlohmann::json RunMagloc(const std::string& args, int* status = nullptr) {
  const magloc::test::CliResult r = magloc::test::RunMagloc(args);
  if (status != nullptr) *status = r.status;
  auto j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << args << "\n" << r.out << r.err;
  return j;
}

const char* kBase =
    "sim levitate --lockstep --localizer maglev --sensor future --coil-model-error realistic "
    "--path circle --duration 3 --alongside none --seed 1 --json";

TEST(CoilModelCli, PhysicalModelWithRealisticErrorLosesTheMagnet) {
  int status = -1;
  const auto j = RunMagloc(std::string(kBase) + " --coil-model physical", &status);
  ASSERT_TRUE(j.contains("stable"));
  EXPECT_FALSE(j["stable"].get<bool>()) << j.dump(2);
  EXPECT_EQ(status, 1);  // the report is printed, and the run failed
}

TEST(CoilModelCli, InPlaceCalibratedModelClosesTheLoop) {
  int status = -1;
  const auto j = RunMagloc(std::string(kBase) + " --coil-model calibrated:128", &status);
  EXPECT_EQ(status, 0);
  ASSERT_TRUE(j.contains("stable"));
  EXPECT_TRUE(j["stable"].get<bool>()) << j.dump(2);
  // Bound: the Optotrak-in-the-loop circle with the same coil error tracks to ~0.26 mm RMS;
  // allow 2x for the magnetic estimate (~0.15 mm RMS) in the loop.
  EXPECT_LT(j["tracking_error_mm"]["rms"].get<double>(), 0.6) << j.dump(2);
}

// The HMC5983 alternation configuration holds with overload judged on the instantaneous field:
// the chips see ~110 G between the quiet windows, and the set/reset the ASIC sends before every
// measurement clears each exposure's offset. With one set/reset a second it fell at 0.095 s
// (every estimate "residual high").
TEST(CoilModelCli, Hmc5983AlternationHoldsThroughTheDrivesOverloads) {
  int status = -1;
  const auto j = RunMagloc(
      "sim levitate --lockstep --localizer maglev --sensor hmc5983 --alternation "
      "--allocation-rows 6 --coil-model-error realistic --coil-model calibrated --height-mm 20 "
      "--duration 3 --alongside none --path hold --seed 1 --json",
      &status);
  ASSERT_TRUE(j.contains("stable")) << j.dump(2);
  EXPECT_TRUE(j["stable"].get<bool>()) << j.dump(2);
  EXPECT_EQ(status, 0);
  EXPECT_GT(j["overload_events"].get<long>(), 0) << "the drive between the windows overloads";
  EXPECT_LT(j["tracking_error_mm"]["rms"].get<double>(), 0.4) << j.dump(2);
}

// Issue 21 (4): the localizers' residual gate allows for the lab's stated coil-model error,
// never the world's --coil-model-error draw (no lab knows it), and the JSON names the model the
// lab used (a calibrated run said "nominal coils").
TEST(CoilModelCli, ResidualGateAllowanceIsTheLabsNotTheWorlds) {
  const std::string base =
      "sim levitate --lockstep --localizer optotrak --alongside maglev --sensor future --path "
      "hold --duration 0.5 --seed 1 --json --coil-model-error ";
  // The world's coils 5 % off: the lab states its default, 2 %.
  const auto j = RunMagloc(base + "0.05");
  ASSERT_TRUE(j.contains("config")) << j.dump(2);
  EXPECT_EQ(j["config"]["coil_model"], "nominal coils");
  EXPECT_DOUBLE_EQ(j["config"]["coil_model_uncertainty"].get<double>(), 0.02);
  // The lab's flag is what the gate allows: with the world's coils 0.5 % off, a gate that
  // allows no coil-model error rejects every frame, the default 2 % accepts about half (seed 1:
  // 0.55).
  const auto loose = RunMagloc(base + "0.005");
  const auto tight = RunMagloc(base + "0.005 --coil-model-uncertainty 0");
  const double good = loose["localization_error_mm"]["maglev"]["good_fraction"].get<double>();
  const double good_tight = tight["localization_error_mm"]["maglev"]["good_fraction"].get<double>();
  EXPECT_GT(good, good_tight + 0.2) << loose.dump(2) << tight.dump(2);
  // A calibrated model states its coil test's own residual (from the test's data, not the
  // truth) and is named so.
  const auto cal = RunMagloc(base + "0.05 --coil-model calibrated:16");
  ASSERT_TRUE(cal.contains("config")) << cal.dump(2);
  EXPECT_EQ(cal["config"]["coil_model"], "identified coils (in-place coil test)");
  const double u = cal["config"]["coil_model_uncertainty"].get<double>();
  EXPECT_GT(u, 0.0);
  EXPECT_LT(u, 0.02) << "an identified model is better than the physical one's tolerance";
  EXPECT_NE(u, 0.05);
  const auto emp = RunMagloc(base + "0.05 --coil-model empirical:16");
  EXPECT_EQ(emp["config"]["coil_model"], "empirical G (in-place coil test)");
  EXPECT_GT(emp["config"]["coil_model_uncertainty"].get<double>(), 0.0);
  EXPECT_LT(emp["config"]["coil_model_uncertainty"].get<double>(), 0.02);
}

// Issue 21 (2): the alternation's settle time comes from the lab's eddy lag (--eddy-model-ms),
// not the world's (--eddy-ms): with the world's, `--eddy-ms 1 --eddy-model-ms 0` waited for a
// decay the lab does not know of.
TEST(CoilModelCli, AlternationSettleFollowsTheLabsEddyLag) {
  const std::string base =
      "sim levitate --lockstep --alternation --sensor future --path hold --duration 0.05 "
      "--seed 1 --json ";
  const auto settle = [&](const std::string& eddy) {
    const auto j = RunMagloc(base + eddy);
    EXPECT_TRUE(j.contains("config")) << eddy << "\n" << j.dump(2);
    return j["config"]["alternation_ms"]["settle"].get<double>();
  };
  const double none = settle("--eddy-ms 0 --eddy-model-ms 0");
  const double world_only = settle("--eddy-ms 1 --eddy-model-ms 0");
  const double lab_only = settle("--eddy-ms 0 --eddy-model-ms 1");
  EXPECT_DOUBLE_EQ(world_only, none);
  EXPECT_GT(lab_only, none + 1.0) << "1 ms of lag over several e-folds of decay";
}

TEST(CoilModelCli, BadCoilModelIsAUsageError) {
  const std::string cmd = std::string(MAGLOC_BIN) + " " + kBase +
                          " --coil-model calibrated:0 >/dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  const std::string cmd2 = std::string(MAGLOC_BIN) + " " + kBase +
                           " --coil-model /nonexistent.yaml >/dev/null 2>&1";
  EXPECT_EQ(WEXITSTATUS(std::system(cmd2.c_str())), 2);
}

}  // namespace
