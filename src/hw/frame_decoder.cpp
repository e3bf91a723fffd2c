#include "magloc/hw/frame_decoder.h"

#include <cstring>

#include "magloc/core/units.h"
#include "magloc_fw/hmc5983.h"

namespace magloc::hw {

namespace {
constexpr std::size_t kStopInBody = fw::kFrameStopOffset - fw::kFrameStartBytes;        // 96
constexpr std::size_t kTerminatorInBody = fw::kFrameTerminatorOffset - fw::kFrameStartBytes;  // 101
}  // namespace

void FrameDecoder::Reset() {
  synced_ = false;
  in_body_ = false;
  match_ = 0;
  body_len_ = 0;
}

void FrameDecoder::Skip(std::size_t n) {
  if (synced_) {
    counters_.garbage_bytes += n;
  } else {
    counters_.preamble_bytes += n;
  }
}

bool FrameDecoder::Hunt(std::uint8_t byte) {
  // "START" has no proper prefix that is also a suffix, so a mismatch restarts the match at
  // this byte (which counts as 'S' if it is one).
  if (byte == static_cast<std::uint8_t>(fw::kFrameStart[match_])) {
    if (++match_ == fw::kFrameStartBytes) {
      match_ = 0;
      return true;
    }
    return false;
  }
  Skip(match_);
  if (byte == static_cast<std::uint8_t>('S')) {
    match_ = 1;
  } else {
    match_ = 0;
    Skip(1);
  }
  return false;
}

bool FrameDecoder::Push(std::uint8_t byte, RawFrame* out) {
  if (!in_body_) {
    if (Hunt(byte)) {
      in_body_ = true;
      body_len_ = 0;
    }
    return false;
  }
  body_[body_len_++] = byte;
  if (body_len_ < kBodyBytes) return false;
  in_body_ = false;
  const bool stop_ok = std::memcmp(&body_[kStopInBody], fw::kFrameStop, fw::kFrameStopBytes) == 0;
  const bool term_ok = body_[kTerminatorInBody] == 0;
  if (stop_ok && term_ok) {
    for (int s = 0; s < kBoardSensors; ++s) {
      for (int a = 0; a < 3; ++a) {
        const std::size_t k = static_cast<std::size_t>(6 * s + 2 * a);
        out->counts[static_cast<std::size_t>(s)][static_cast<std::size_t>(a)] =
            static_cast<std::int16_t>(static_cast<std::uint16_t>((body_[k] << 8) | body_[k + 1]));
      }
    }
    ++counters_.frames;
    synced_ = true;
    return true;
  }
  Reject();
  return false;
}

void FrameDecoder::Reject() {
  // Classify, then rescan the body: the "START" we locked on is 5 skipped bytes, and the body
  // goes through the hunt again so a real frame that began inside it is found.
  bool restart_inside = false;
  for (std::size_t i = 0; i + fw::kFrameStartBytes <= kBodyBytes; ++i) {
    if (std::memcmp(&body_[i], fw::kFrameStart, fw::kFrameStartBytes) == 0) {
      restart_inside = true;
      break;
    }
  }
  if (restart_inside) {
    ++counters_.truncated_frames;
  } else if (std::memcmp(&body_[kStopInBody], fw::kFrameStop, fw::kFrameStopBytes) != 0) {
    ++counters_.bad_stop;
  } else {
    ++counters_.bad_terminator;
  }
  Skip(fw::kFrameStartBytes);
  // The rescanned bytes cannot complete a frame on their own (fewer than 107 follow any
  // "START" among them), so this recursion is one level deep at most.
  std::array<std::uint8_t, kBodyBytes> copy = body_;
  RawFrame unused;
  for (std::size_t i = 0; i < kBodyBytes; ++i) Push(copy[i], &unused);
}

void RawToBoardGauss(const RawFrame& raw, int s, double lsb_per_gauss, double gauss[3],
                     bool valid[3]) {
  static const double kSign[3] = {1.0, -1.0, -1.0};  // eq. 3-3
  for (int a = 0; a < 3; ++a) {
    const std::int16_t c = raw.counts[static_cast<std::size_t>(s)][static_cast<std::size_t>(a)];
    valid[a] = fw::IsValidCount(c);
    // (+ 0.0 turns the -0.0 of a negated zero count into 0.0.)
    gauss[a] = valid[a] ? kSign[a] * static_cast<double>(c) / lsb_per_gauss + 0.0 : 0.0;
  }
}

void ConvertFrame(const RawFrame& raw, double lsb_per_gauss, sensors::SensorFrame* frame,
                  ConversionCounters* counters) {
  frame->num_sensors = kBoardSensors;
  for (int s = 0; s < kBoardSensors; ++s) {
    double g[3];
    bool v[3];
    RawToBoardGauss(raw, s, lsb_per_gauss, g, v);
    for (int a = 0; a < 3; ++a) {
      const int k = 3 * s + a;
      frame->field_T[k] = g[a] * kTeslaPerGauss;
      frame->valid[static_cast<std::size_t>(k)] = v[a];
      if (!v[a] && counters) {
        const std::int16_t c = raw.counts[static_cast<std::size_t>(s)][static_cast<std::size_t>(a)];
        if (c == fw::kOverflowCode) {
          ++counters->overflow_axes;
        } else {
          ++counters->out_of_range_axes;
        }
      }
    }
  }
  for (int k = 3 * kBoardSensors; k < sensors::kMaxAxes; ++k) {
    frame->field_T[k] = 0.0;
    frame->valid[static_cast<std::size_t>(k)] = false;
  }
}

}  // namespace magloc::hw
