// libFuzzer target: the readings CSV reader of `magloc localize --in`
// (localize::ReadingsCsvReader). The first input byte picks the rig's size (16 sensors and 27
// coils, the default rig, or a small 2-sensor, 3-coil one); the rest is the file. The reader
// must accept the file or throw a CsvError naming it; every row it returns must be complete
// and finite (invalid axes aside), and every row it skips counted.
#include <cmath>
#include <cstdint>
#include <sstream>
#include <string>

#include "loader_contract.h"
#include "magloc/localize/readings_csv.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const bool small = (data[0] & 1) != 0;
  const int ns = small ? 2 : 16, nc = small ? 3 : 27;
  std::istringstream in(std::string(reinterpret_cast<const char*>(data + 1), size - 1));
  magloc::fuzz::ExpectLoadOrCleanError("csv_fuzzer", "readings.csv", [&] {
    magloc::localize::ReadingsCsvReader reader(in, "readings.csv", ns, nc);
    magloc::localize::ReadingsRow row;
    long rows = 0, skips = 0;
    const auto on_skip = [&skips](long, const std::string&) { ++skips; };
    while (reader.Next(&row, on_skip)) {
      ++rows;
      if (row.frame.num_sensors != ns) magloc::fuzz::Finding("csv_fuzzer", "row of wrong size");
      for (int i = 0; i < 3 * ns; ++i) {
        if (row.frame.valid[static_cast<std::size_t>(i)] && !std::isfinite(row.frame.field_T[i])) {
          magloc::fuzz::Finding("csv_fuzzer", "non-finite field returned as valid");
        }
      }
      if (reader.has_currents() && (row.currents_A.size() != nc || !row.currents_A.allFinite())) {
        magloc::fuzz::Finding("csv_fuzzer", "currents missing or not finite");
      }
      if (reader.has_given_direction() && !row.given_direction.allFinite()) {
        magloc::fuzz::Finding("csv_fuzzer", "given direction not finite");
      }
      if (std::abs(static_cast<double>(row.frame.utime_sample)) > 1e18) {
        magloc::fuzz::Finding("csv_fuzzer", "time out of range");
      }
    }
    if (skips != reader.skipped()) magloc::fuzz::Finding("csv_fuzzer", "a skip went uncounted");
  });
  return 0;
}
