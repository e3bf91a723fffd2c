// libFuzzer target: the array-calibration loader (LoadCalibration, src/calib/calibration.cpp).
// Any file gives a calibration or an error naming the file; an accepted calibration holds
// finite numbers only.
#include <cmath>
#include <cstdint>
#include <string>

#include "fuzz_file.h"
#include "loader_contract.h"
#include "magloc/calib/calibration.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = magloc::fuzz::TempInputPath("_cal.yaml");
  if (!magloc::fuzz::WriteInput(path, data, size)) return 0;
  magloc::fuzz::ExpectLoadOrCleanError("calibration_fuzzer", path, [&] {
    const magloc::calib::ArrayCalibration cal = magloc::calib::LoadCalibration(path);
    for (const auto& s : cal.sensors) {
      bool ok = s.rotation.allFinite() && s.position_offset_m.allFinite();
      for (const auto& a : s.axes) {
        ok = ok && std::isfinite(a.offset_T) && std::isfinite(a.gain) &&
             std::isfinite(a.quadratic) && std::isfinite(a.cubic);
      }
      if (!ok) magloc::fuzz::Finding("calibration_fuzzer", "non-finite calibration accepted");
    }
  });
  return 0;
}
