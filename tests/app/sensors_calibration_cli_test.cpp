// `magloc sensors --calibration CAL` applies the array calibration to every frame of the live
// path: an offset-only calibration of known size shifts exactly that axis by that offset.
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"
#include "magloc/calib/calibration.h"

namespace {

nlohmann::json Snapshot(const std::string& extra) {
  const magloc::test::CliResult r =
      magloc::test::RunMagloc("sensors --source sim --once --json " + extra);
  const auto j = nlohmann::json::parse(r.out, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << r.out << r.err;
  return j;
}

TEST(SensorsCalibrationCli, OffsetCalibrationShiftsTheOneAxis) {
  magloc::calib::ArrayCalibration cal = magloc::calib::ArrayCalibration::Identity(16);
  const double offset_gauss = 0.05;
  // The reading model is reading = offset + gain * field: the calibration removes the offset.
  cal.sensors[5].axes[1].offset_T = offset_gauss * 1e-4;
  const std::string path = ::testing::TempDir() + "magloc_offset_cal.yaml";
  magloc::calib::SaveCalibration(cal, path);
  const auto raw = Snapshot("");
  const auto fixed = Snapshot("--calibration " + path);
  ASSERT_TRUE(raw.contains("sensors") && fixed.contains("sensors"));
  for (int s = 0; s < 16; ++s) {
    for (int a = 0; a < 3; ++a) {
      const double r = raw["sensors"][s]["field_gauss"][a].get<double>();
      const double f = fixed["sensors"][s]["field_gauss"][a].get<double>();
      const double expect = (s == 5 && a == 1) ? r - offset_gauss : r;
      EXPECT_NEAR(f, expect, 1e-6) << "sensor " << s << " axis " << a;
    }
  }
  const std::string bad =
      std::string(MAGLOC_BIN) + " sensors --source sim --once --calibration /nonexistent.yaml "
                                ">/dev/null 2>&1";
  EXPECT_EQ(WEXITSTATUS(std::system(bad.c_str())), 2);
}

}  // namespace
