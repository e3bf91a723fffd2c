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
  const auto j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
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
