// libFuzzer target: the LCM log reader (bus::LogReader, LoadRecording, ExportCsv in
// src/bus/recording.cpp) on arbitrary bytes. It must never throw, and its report must add up:
// bytes read within the file, corrupt counts non-negative and bounded by the file size, a
// clean report only when the whole file was read.
#include <cstdint>
#include <string>

#include "loader_contract.h"
#include "magloc/bus/recording.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using magloc::fuzz::Finding;
  const char* kTarget = "lcm_log_fuzzer";
  try {
    magloc::bus::LogReader reader(data, size, "fuzz.lcmlog");
    const magloc::bus::Recording rec = magloc::bus::LoadRecording(&reader);
    const magloc::bus::LogReadReport& r = rec.report;
    const auto n = static_cast<std::int64_t>(size);
    if (r.file_size != n || r.bytes_read < 0 || r.bytes_read > n) Finding(kTarget, "bytes_read");
    if (r.events_skipped < 0 || r.events_skipped > n / 29 + 1) Finding(kTarget, "events_skipped");
    if (r.bytes_skipped < 0 || r.bytes_skipped > n) Finding(kTarget, "bytes_skipped");
    if (r.resyncs < 0 || r.resyncs > n / 29 + 1) Finding(kTarget, "resyncs");
    if (r.decode_failures < 0 || r.decode_failures > r.events_read) Finding(kTarget, "decodes");
    if (r.complete && r.bytes_read != n) Finding(kTarget, "complete but not all bytes read");
    if (r.events_read > n / 29) Finding(kTarget, "more events than bytes allow");
    if (!rec.samples.empty()) magloc::bus::ExportCsv(rec, "/dev/null");
  } catch (const std::exception& e) {
    Finding(kTarget, std::string("exception escaped: ") + e.what());
  }
  return 0;
}
