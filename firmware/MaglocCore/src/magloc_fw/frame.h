// The 107-byte USB snapshot of the thesis firmware (section 3.6.1, "Arduino Program"):
//
//   "START" | 16 x { xM xL yM yL zM zL } | "STOP\n" | '\0'
//
// Values are the chips' 16-bit two's-complement counts, MSB first, in *sensor* axes x, y, z
// (reordered from the chip's register order X, Z, Y). The PC applies eq. 3-3 to reach board
// axes. Shared by the firmware (builder) and the PC (decoder) so both agree on every offset.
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

}  // namespace fw
}  // namespace magloc
