// libFuzzer target: the USB frame decoder (src/hw/frame_decoder.cpp) and the count conversion.
// The input is the byte stream from the board, fed in chunks whose sizes come from the input
// itself. Both kinds of frame (107-byte thesis, 228-byte wide). Checked on every input: every
// byte is accounted for (thesis frames x 107 + wide frames x 228 + preamble + garbage +
// pending == bytes fed, so nothing is lost or counted twice), and every converted axis is
// either invalid or a finite field within the range the frame declares (thesis: the chip's
// 2048 counts at 230 LSB/G; wide: max_count + 1 counts of its own LSB).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <cstdlib>

#include "magloc/hw/frame_decoder.h"
#include "magloc/sensors/sensor_array.h"
#include "magloc_fw/frame.h"

namespace {

[[noreturn]] void Fail(const char* what) {
  std::fprintf(stderr, "frame_decoder_fuzzer: invariant broken: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace magloc;
  if (size == 0) return 0;
  // First byte: chunking (1..256 bytes per Feed call) and whether to Reset halfway.
  const std::size_t chunk = 1 + data[0];
  const bool reset_halfway = (data[0] & 1) != 0;
  ++data;
  --size;
  hw::FrameDecoder dec;
  sensors::SensorFrame frame;
  hw::ConversionCounters conv;
  std::uint64_t frames_seen = 0;
  std::size_t fed = 0;
  std::size_t dropped_by_reset = 0;  // Reset() forgets a partial match or frame
  bool did_reset = false;
  while (fed < size) {
    if (reset_halfway && !did_reset && fed >= size / 2) {
      dropped_by_reset = dec.pending_bytes();
      dec.Reset();
      did_reset = true;
    }
    const std::size_t n = std::min(chunk, size - fed);
    dec.Feed(data + fed, n, [&](const hw::RawFrame& raw) {
      ++frames_seen;
      hw::ConvertFrame(raw, 230.0, &frame, &conv);
      // Thesis: |counts| <= 2048 at 230 LSB/G, at most 8.9 G = 8.9e-4 T. Wide: at most
      // (max_count + 1) LSB of lsb_pT (1 pT = 1e-12 T), and a little for rounding.
      const double limit_T =
          raw.kind == hw::FrameKind::kWide
              ? 1e-12 * raw.lsb_pT * (static_cast<double>(raw.max_count) + 1.0) * (1 + 1e-12)
              : 9e-4;
      if (raw.kind == hw::FrameKind::kWide && (raw.max_count <= 0 || raw.lsb_pT == 0)) {
        Fail("a wide frame with an impossible header was delivered");
      }
      for (int i = 0; i < frame.num_axes(); ++i) {
        if (!frame.valid[static_cast<std::size_t>(i)]) continue;
        const double b = frame.field_T(i);
        if (!std::isfinite(b) || std::abs(b) > limit_T) Fail("converted field out of range");
      }
    });
    fed += n;
  }
  const hw::DecoderCounters& c = dec.counters();
  if (c.good_frames() != frames_seen) Fail("frame counters differ from frames delivered");
  if (dec.pending_bytes() > magloc::fw::kWideFrameBytes) Fail("more pending bytes than a frame");
  const std::uint64_t accounted = c.frames * magloc::fw::kFrameBytes +
                                  c.wide_frames * magloc::fw::kWideFrameBytes + c.preamble_bytes +
                                  c.garbage_bytes + dec.pending_bytes() + dropped_by_reset;
  if (accounted != size) {
    std::fprintf(stderr, "fed %zu, accounted %llu\n", size,
                 static_cast<unsigned long long>(accounted));
    Fail("bytes not accounted for");
  }
  return 0;
}
