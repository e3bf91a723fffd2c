#include "magloc/hw/frame_decoder.h"

#include <cstdlib>
#include <cstring>

#include "magloc/core/units.h"
#include "magloc_fw/hmc5983.h"

namespace magloc::hw {

namespace {
std::uint32_t GetU32(const std::uint8_t* p) {
  return (static_cast<std::uint32_t>(p[0]) << 24) | (static_cast<std::uint32_t>(p[1]) << 16) |
         (static_cast<std::uint32_t>(p[2]) << 8) | static_cast<std::uint32_t>(p[3]);
}
std::size_t FrameBytes(FrameKind k) {
  return k == FrameKind::kWide ? fw::kWideFrameBytes : fw::kFrameBytes;
}
std::size_t StartBytes(FrameKind k) {
  return k == FrameKind::kWide ? fw::kWideStartBytes : fw::kFrameStartBytes;
}
bool HasMarker(const std::uint8_t* p, std::size_t n, const char* marker, std::size_t m) {
  for (std::size_t i = 0; i + m <= n; ++i) {
    if (std::memcmp(p + i, marker, m) == 0) return true;
  }
  return false;
}
}  // namespace

void FrameDecoder::Reset() {
  synced_ = false;
  begin_ = 0;
  len_ = 0;
  queue_head_ = 0;
  queued_ = 0;
}

void FrameDecoder::Skip(std::size_t n) {
  if (synced_) {
    counters_.garbage_bytes += n;
  } else {
    counters_.preamble_bytes += n;
  }
  Consume(n);
}

void FrameDecoder::Consume(std::size_t n) {
  begin_ += n;
  len_ -= n;
  if (len_ == 0) begin_ = 0;
}

FrameDecoder::Match FrameDecoder::MatchAt(std::size_t at) const {
  const std::uint8_t* p = &buf_[at];
  const std::size_t n = begin_ + len_ - at;
  // The markers' first letters differ, so at most one of them can match here.
  const char* marker = nullptr;
  std::size_t m = 0;
  Match full = Match::kNone;
  if (p[0] == static_cast<std::uint8_t>(fw::kFrameStart[0])) {
    marker = fw::kFrameStart;
    m = fw::kFrameStartBytes;
    full = Match::kThesis;
  } else if (p[0] == static_cast<std::uint8_t>(fw::kWideStart[0])) {
    marker = fw::kWideStart;
    m = fw::kWideStartBytes;
    full = Match::kWide;
  } else {
    return Match::kNone;
  }
  const std::size_t k = n < m ? n : m;
  if (std::memcmp(p, marker, k) != 0) return Match::kNone;
  return k < m ? Match::kPartial : full;
}

bool FrameDecoder::Check(FrameKind kind, const std::uint8_t* f) {
  const std::size_t size = FrameBytes(kind);
  const std::size_t stop = kind == FrameKind::kWide ? fw::kWideStopOffset : fw::kFrameStopOffset;
  const std::size_t term = size - 1;
  const bool stop_ok = std::memcmp(f + stop, fw::kFrameStop, fw::kFrameStopBytes) == 0;
  const bool term_ok = f[term] == 0;
  bool crc_ok = true;
  bool header_ok = true;
  if (kind == FrameKind::kWide && stop_ok && term_ok) {
    const std::uint16_t crc =
        static_cast<std::uint16_t>((f[fw::kWideCrcOffset] << 8) | f[fw::kWideCrcOffset + 1]);
    crc_ok = fw::Crc16Ccitt(f, fw::kWideCrcOffset) == crc;
    const std::uint32_t max_count = GetU32(f + fw::kWideMaxCountOffset);
    header_ok = f[fw::kWideVersionOffset] == fw::kWideFrameVersion &&
                f[fw::kWideSensorsOffset] == fw::kFrameSensors &&
                GetU32(f + fw::kWideLsbOffset) > 0 && max_count > 0 && max_count < 0x7FFFFFFFu;
  }
  if (stop_ok && term_ok && crc_ok && header_ok) return true;
  // Classify the failure. A marker inside: a frame was cut short and a new one began.
  const std::size_t m = StartBytes(kind);
  if (HasMarker(f + m, size - m, fw::kFrameStart, fw::kFrameStartBytes) ||
      HasMarker(f + m, size - m, fw::kWideStart, fw::kWideStartBytes)) {
    ++counters_.truncated_frames;
  } else if (!stop_ok) {
    ++counters_.bad_stop;
  } else if (!term_ok) {
    ++counters_.bad_terminator;
  } else if (!crc_ok) {
    ++counters_.bad_checksum;
  } else {
    ++counters_.bad_header;
  }
  return false;
}

void FrameDecoder::Emit(FrameKind kind, const std::uint8_t* f) {
  // Only a rescan after a rejected wide frame completes more than one frame per byte, and the
  // static_assert in the header bounds those; a full queue here is a programming error.
  if (queued_ == kQueue) std::abort();
  RawFrame& out = queue_[(queue_head_ + queued_) % kQueue];
  ++queued_;
  out = RawFrame{};
  out.kind = kind;
  if (kind == FrameKind::kThesis) {
    const std::uint8_t* d = f + fw::kFrameDataOffset;
    for (std::size_t s = 0; s < kBoardSensors; ++s) {
      for (std::size_t a = 0; a < 3; ++a) {
        const std::size_t k = 6 * s + 2 * a;
        out.counts[s][a] =
            static_cast<std::int16_t>(static_cast<std::uint16_t>((d[k] << 8) | d[k + 1]));
      }
    }
    ++counters_.frames;
  } else {
    out.sensor_kind = static_cast<fw::WideSensorKind>(f[fw::kWideKindOffset]);
    out.sequence = GetU32(f + fw::kWideSequenceOffset);
    out.window_end_us = GetU32(f + fw::kWideWindowEndOffset);
    out.window_us = GetU32(f + fw::kWideWindowOffset);
    out.lsb_pT = GetU32(f + fw::kWideLsbOffset);
    out.max_count = static_cast<std::int32_t>(GetU32(f + fw::kWideMaxCountOffset));
    const std::uint8_t* d = f + fw::kWideDataOffset;
    for (std::size_t s = 0; s < kBoardSensors; ++s) {
      for (std::size_t a = 0; a < 3; ++a) {
        out.counts[s][a] = static_cast<std::int32_t>(GetU32(d + 12 * s + 4 * a));
      }
    }
    ++counters_.wide_frames;
  }
  synced_ = true;
}

void FrameDecoder::Scan() {
  while (len_ > 0) {
    const Match m = MatchAt(begin_);
    if (m == Match::kNone) {
      Skip(1);
      continue;
    }
    if (m == Match::kPartial) break;
    const FrameKind kind = m == Match::kWide ? FrameKind::kWide : FrameKind::kThesis;
    const std::size_t size = FrameBytes(kind);
    if (len_ < size) break;
    if (Check(kind, &buf_[begin_])) {
      Emit(kind, &buf_[begin_]);
      Consume(size);
    } else {
      // The marker we locked on is skipped; what follows it is scanned again, so a real frame
      // that began inside the rejected one is found.
      Skip(StartBytes(kind));
    }
  }
  // Keep room for a whole frame after begin_.
  if (begin_ + kCapacity > buf_.size()) {
    std::memmove(buf_.data(), &buf_[begin_], len_);
    begin_ = 0;
  }
}

bool FrameDecoder::Pop(RawFrame* out) {
  if (queued_ == 0) return false;
  *out = queue_[queue_head_];
  queue_head_ = (queue_head_ + 1) % kQueue;
  --queued_;
  return true;
}

bool FrameDecoder::Push(std::uint8_t byte, RawFrame* out) {
  buf_[begin_ + len_] = byte;
  ++len_;
  Scan();
  return Pop(out);
}

namespace {
bool ValidCount(const RawFrame& raw, std::int32_t c) {
  if (raw.kind == FrameKind::kWide) return c >= -raw.max_count - 1 && c <= raw.max_count;
  return c >= fw::kMinValidCount && c <= fw::kMaxValidCount;
}
double GaussPerCount(const RawFrame& raw, double lsb_per_gauss) {
  // 1 G = 1e-4 T = 1e8 pT.
  return raw.kind == FrameKind::kWide ? 1e-8 * static_cast<double>(raw.lsb_pT)
                                      : 1.0 / lsb_per_gauss;
}
}  // namespace

void RawToBoardGauss(const RawFrame& raw, int s, double lsb_per_gauss, double gauss[3],
                     bool valid[3]) {
  static const double kSign[3] = {1.0, -1.0, -1.0};  // eq. 3-3
  const double scale = GaussPerCount(raw, lsb_per_gauss);
  for (int a = 0; a < 3; ++a) {
    const std::int32_t c = raw.counts[static_cast<std::size_t>(s)][static_cast<std::size_t>(a)];
    valid[a] = ValidCount(raw, c);
    // (+ 0.0 turns the -0.0 of a negated zero count into 0.0.)
    gauss[a] = valid[a] ? kSign[a] * static_cast<double>(c) * scale + 0.0 : 0.0;
  }
}

void ConvertFrame(const RawFrame& raw, double lsb_per_gauss, sensors::SensorFrame* frame,
                  ConversionCounters* counters) {
  frame->num_sensors = kBoardSensors;
  // A wide sensor's overflow code is the first value past the valid range's low end.
  const std::int32_t overflow =
      raw.kind == FrameKind::kWide ? -raw.max_count - 2 : fw::kOverflowCode;
  for (int s = 0; s < kBoardSensors; ++s) {
    double g[3];
    bool v[3];
    RawToBoardGauss(raw, s, lsb_per_gauss, g, v);
    for (int a = 0; a < 3; ++a) {
      const int k = 3 * s + a;
      frame->field_T[k] = g[a] * kTeslaPerGauss;
      frame->valid[static_cast<std::size_t>(k)] = v[a];
      if (!v[a] && counters) {
        const std::int32_t c = raw.counts[static_cast<std::size_t>(s)][static_cast<std::size_t>(a)];
        if (c == overflow) {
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
