// The USB frames of the sensor-array firmware. Shared by the firmware (builders) and the PC
// (decoder) so both agree on every offset.
//
// The thesis frame (section 3.6.1, "Arduino Program"), 107 bytes, the HMC5983 board's:
//
//   "START" | 16 x { xM xL yM yL zM zL } | "STOP\n" | '\0'
//
// Values are the chips' 16-bit two's-complement counts, MSB first, in *sensor* axes x, y, z
// (reordered from the chip's register order X, Z, Y). The PC applies eq. 3-3 to reach board
// axes. No timing: the PC stamps a frame when it arrives.
//
// The wide frame, 228 bytes, for a board whose sensors need more than 16 bits (the "future"
// sensor of section 6.1: +-100 G at 0.05 mG, about 2^21 counts, 1 kHz). All integers are big
// endian (MSB first):
//
//   offset size  field
//        0    4  "WIDE"           start marker; shares no letter with "START" (see below)
//        4    1  version          kWideFrameVersion (1)
//        5    1  sensor kind      WideSensorKind (1 = future: +-100 G, 0.05 mG LSB, 1 kHz)
//        6    1  sensors          16
//        7    1  flags            0 (reserved)
//        8    4  sequence         conversion counter (uint32); a gap = conversions not sent
//       12    4  window_end_us    board clock (micros(), wraps at 2^32) when the conversion
//                                 window ended: the reading averages [end - window_us, end]
//       16    4  window_us        length of the conversion window (us)
//       20    4  lsb_pT           one count in picotesla (future: 5000 pT = 0.05 mG)
//       24    4  max_count        valid counts are -max_count-1 .. max_count; anything else is
//                                 an overflow or a fault and never a reading
//       28  192  counts           16 x { x, y, z } int32, sensor axes as in the thesis frame
//      220    2  crc              CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of bytes 0..219
//      222    5  "STOP\n"
//      227    1  '\0'
//
// The two start markers have different first letters and neither contains the other's first
// letter, and neither has a proper prefix that is also its suffix: so at any point of a byte
// stream at most one marker can be partly matched, and a mismatch restarts the match at the
// byte itself. That is what lets one decoder find both kinds and resynchronize on either.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace magloc {
namespace fw {

constexpr int kFrameSensors = 16;
constexpr size_t kFrameStartBytes = 5;                           // "START"
constexpr size_t kFrameDataBytes = 6 * kFrameSensors;            // 96
constexpr size_t kFrameStopBytes = 5;                            // "STOP\n"
constexpr size_t kFrameDataOffset = kFrameStartBytes;            // 5
constexpr size_t kFrameStopOffset = kFrameDataOffset + kFrameDataBytes;  // 101
constexpr size_t kFrameTerminatorOffset = kFrameStopOffset + kFrameStopBytes;  // 106
constexpr size_t kFrameBytes = kFrameTerminatorOffset + 1;       // 107

extern const char kFrameStart[6];  // "START"
extern const char kFrameStop[6];   // "STOP\n"

static_assert(kFrameBytes == 107, "the thesis frame is 107 bytes");

/// Writes one frame of `counts[s][a]` (sensor s, sensor axis a = x, y, z) to `out`.
/// Returns kFrameBytes.
size_t BuildFrame(const int16_t counts[kFrameSensors][3], uint8_t out[kFrameBytes]);

// --- The wide frame ----------------------------------------------------------------------
constexpr size_t kWideStartBytes = 4;  // "WIDE"
constexpr size_t kWideVersionOffset = 4;
constexpr size_t kWideKindOffset = 5;
constexpr size_t kWideSensorsOffset = 6;
constexpr size_t kWideFlagsOffset = 7;
constexpr size_t kWideSequenceOffset = 8;
constexpr size_t kWideWindowEndOffset = 12;
constexpr size_t kWideWindowOffset = 16;
constexpr size_t kWideLsbOffset = 20;
constexpr size_t kWideMaxCountOffset = 24;
constexpr size_t kWideDataOffset = 28;
constexpr size_t kWideDataBytes = 4 * 3 * kFrameSensors;                     // 192
constexpr size_t kWideCrcOffset = kWideDataOffset + kWideDataBytes;          // 220
constexpr size_t kWideStopOffset = kWideCrcOffset + 2;                       // 222
constexpr size_t kWideTerminatorOffset = kWideStopOffset + kFrameStopBytes;  // 227
constexpr size_t kWideFrameBytes = kWideTerminatorOffset + 1;                // 228
constexpr uint8_t kWideFrameVersion = 1;

extern const char kWideStart[5];  // "WIDE"

static_assert(kWideFrameBytes == 228, "the wide frame is 228 bytes");

enum class WideSensorKind : uint8_t {
  kUnknown = 0,
  kFuture = 1,  ///< Section 6.1's sensor: +-100 G, 0.05 mG LSB, 1 ms windows back to back.
};

/// Everything a wide frame carries besides its counts.
struct WideFrameHeader {
  WideSensorKind kind;
  uint32_t sequence;
  uint32_t window_end_us;
  uint32_t window_us;
  uint32_t lsb_pT;
  int32_t max_count;
};

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor) of `n` bytes;
/// "123456789" gives 0x29B1.
uint16_t Crc16Ccitt(const uint8_t* data, size_t n);

/// Writes one wide frame of `counts[s][a]` (sensor s, sensor axis a) to `out`.
/// Returns kWideFrameBytes.
size_t BuildWideFrame(const WideFrameHeader& header, const int32_t counts[kFrameSensors][3],
                      uint8_t out[kWideFrameBytes]);

}  // namespace fw
}  // namespace magloc
