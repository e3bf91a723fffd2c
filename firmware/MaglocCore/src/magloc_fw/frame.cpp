#include "magloc_fw/frame.h"

namespace magloc {
namespace fw {

const char kFrameStart[6] = "START";
const char kFrameStop[6] = "STOP\n";
const char kWideStart[5] = "WIDE";

namespace {
void PutU32(uint32_t v, uint8_t* out) {
  out[0] = static_cast<uint8_t>(v >> 24);
  out[1] = static_cast<uint8_t>((v >> 16) & 0xFF);
  out[2] = static_cast<uint8_t>((v >> 8) & 0xFF);
  out[3] = static_cast<uint8_t>(v & 0xFF);
}
}  // namespace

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

uint16_t Crc16Ccitt(const uint8_t* data, size_t n) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < n; ++i) {
    crc = static_cast<uint16_t>(crc ^ (static_cast<uint16_t>(data[i]) << 8));
    for (int b = 0; b < 8; ++b) {
      crc = (crc & 0x8000) != 0 ? static_cast<uint16_t>((crc << 1) ^ 0x1021)
                                : static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

size_t BuildWideFrame(const WideFrameHeader& header, const int32_t counts[kFrameSensors][3],
                      uint8_t out[kWideFrameBytes]) {
  for (size_t i = 0; i < kWideStartBytes; ++i) out[i] = static_cast<uint8_t>(kWideStart[i]);
  out[kWideVersionOffset] = kWideFrameVersion;
  out[kWideKindOffset] = static_cast<uint8_t>(header.kind);
  out[kWideSensorsOffset] = static_cast<uint8_t>(kFrameSensors);
  out[kWideFlagsOffset] = 0;
  PutU32(header.sequence, out + kWideSequenceOffset);
  PutU32(header.window_end_us, out + kWideWindowEndOffset);
  PutU32(header.window_us, out + kWideWindowOffset);
  PutU32(header.lsb_pT, out + kWideLsbOffset);
  PutU32(static_cast<uint32_t>(header.max_count), out + kWideMaxCountOffset);
  size_t k = kWideDataOffset;
  for (int s = 0; s < kFrameSensors; ++s) {
    for (int a = 0; a < 3; ++a) {
      PutU32(static_cast<uint32_t>(counts[s][a]), out + k);
      k += 4;
    }
  }
  const uint16_t crc = Crc16Ccitt(out, kWideCrcOffset);
  out[kWideCrcOffset] = static_cast<uint8_t>(crc >> 8);
  out[kWideCrcOffset + 1] = static_cast<uint8_t>(crc & 0xFF);
  for (size_t i = 0; i < kFrameStopBytes; ++i) {
    out[kWideStopOffset + i] = static_cast<uint8_t>(kFrameStop[i]);
  }
  out[kWideTerminatorOffset] = 0;
  return kWideFrameBytes;
}

}  // namespace fw
}  // namespace magloc
