#include "magloc_fw/frame.h"

namespace magloc {
namespace fw {

const char kFrameStart[6] = "START";
const char kFrameStop[6] = "STOP\n";

size_t BuildFrame(const int16_t counts[kFrameSensors][3], uint8_t out[kFrameBytes]) {
  size_t k = 0;
  for (size_t i = 0; i < kFrameStartBytes; ++i) out[k++] = static_cast<uint8_t>(kFrameStart[i]);
  for (int s = 0; s < kFrameSensors; ++s) {
    for (int a = 0; a < 3; ++a) {
      const uint16_t v = static_cast<uint16_t>(counts[s][a]);
      out[k++] = static_cast<uint8_t>(v >> 8);
      out[k++] = static_cast<uint8_t>(v & 0xFF);
    }
  }
  for (size_t i = 0; i < kFrameStopBytes; ++i) out[k++] = static_cast<uint8_t>(kFrameStop[i]);
  out[k++] = 0;
  return k;
}

}  // namespace fw
}  // namespace magloc
