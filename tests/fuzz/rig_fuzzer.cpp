// libFuzzer target: the rig YAML loader (ParseRig, src/core/rig.cpp). Any text gives a rig or
// an error "fuzz.yaml: key: what is wrong"; an accepted rig has finite geometry.
#include <cmath>
#include <cstdint>
#include <string>

#include "loader_contract.h"
#include "magloc/core/rig.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  magloc::fuzz::ExpectLoadOrCleanError("rig_fuzzer", "fuzz.yaml", [&] {
    const magloc::Rig rig = magloc::ParseRig(text, "fuzz.yaml");
    for (const auto& s : rig.sensors) {
      if (!s.position_m.allFinite()) magloc::fuzz::Finding("rig_fuzzer", "non-finite sensor");
    }
    for (const auto& c : rig.coils) {
      const bool ok = c.centre_m.allFinite() && c.axis.allFinite() && c.turns > 0 &&
                      std::isfinite(c.inner_radius_m) && std::isfinite(c.outer_radius_m) &&
                      std::isfinite(c.height_m) && std::isfinite(c.current_limit_A);
      if (!ok) magloc::fuzz::Finding("rig_fuzzer", "coil with non-finite or no turns accepted");
    }
    if (!std::isfinite(rig.magnet.Moment_Am2())) {
      magloc::fuzz::Finding("rig_fuzzer", "magnet with a non-finite moment accepted");
    }
  });
  return 0;
}
