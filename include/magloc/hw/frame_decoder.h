// PC side of the USB frame protocol (firmware/MaglocCore/src/magloc_fw/frame.h): a streaming
// decoder that finds 107-byte frames in an arbitrary byte stream, and the conversion of raw
// counts to a SensorFrame in tesla on board axes.
//
// Decoding: bytes are matched against "START"; the next 102 bytes are the body, which must end
// in "STOP\n" and a NUL. A body that fails is classified (a new "START" inside it: truncated
// frame; else the stop marker or the terminator is wrong) and its bytes are scanned again, so
// the decoder resynchronises on the next real "START". Every byte is accounted for in the
// counters. Bytes before the first good frame since Reset() are `preamble_bytes` (the board's
// greeting, text replies), not faults. No allocation: fixed buffers only.
//
// Conversion: counts / (LSB per gauss) * 1e-4 T/G, eq. 3-3 (board = x, -y, -z of sensor); an
// axis outside -2048..2047 (the -4096 overflow code, or a corrupted value) is marked invalid.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "magloc/sensors/sensor_array.h"
#include "magloc_fw/frame.h"

namespace magloc::hw {

constexpr int kBoardSensors = fw::kFrameSensors;

/// One frame as sent: counts[s] = sensor s's x, y, z counts on its own axes.
struct RawFrame {
  std::array<std::array<std::int16_t, 3>, kBoardSensors> counts{};
};

struct DecoderCounters {
  std::uint64_t frames = 0;            ///< Good frames decoded.
  std::uint64_t preamble_bytes = 0;    ///< Text before the first frame (greeting, replies).
  std::uint64_t garbage_bytes = 0;     ///< Bytes skipped outside any frame after sync.
  std::uint64_t truncated_frames = 0;  ///< A "START" turned up inside a frame body.
  std::uint64_t bad_stop = 0;          ///< "STOP\n" missing at offset 101.
  std::uint64_t bad_terminator = 0;    ///< NUL missing at offset 106.
  std::uint64_t faults() const {
    return garbage_bytes + truncated_frames + bad_stop + bad_terminator;
  }
};

class FrameDecoder {
 public:
  /// Feeds one byte; returns true and fills `out` when it completes a good frame.
  bool Push(std::uint8_t byte, RawFrame* out);
  /// Feeds `n` bytes, calling `on_frame(const RawFrame&)` for each good frame.
  template <typename F>
  void Feed(const std::uint8_t* data, std::size_t n, F&& on_frame) {
    RawFrame f;
    for (std::size_t i = 0; i < n; ++i) {
      if (Push(data[i], &f)) on_frame(static_cast<const RawFrame&>(f));
    }
  }
  /// Forgets any partial frame and the sync state (a new connection); keeps the counters.
  void Reset();
  const DecoderCounters& counters() const { return counters_; }
  /// Bytes held in a partial match or a partial frame (not yet counted anywhere).
  std::size_t pending_bytes() const { return in_body_ ? fw::kFrameStartBytes + body_len_ : match_; }

 private:
  static constexpr std::size_t kBodyBytes = fw::kFrameBytes - fw::kFrameStartBytes;  // 102
  bool Hunt(std::uint8_t byte);  // true when "START" has just been matched
  void Reject();
  void Skip(std::size_t n);

  DecoderCounters counters_;
  bool synced_ = false;
  bool in_body_ = false;
  std::size_t match_ = 0;  // characters of "START" matched so far
  std::size_t body_len_ = 0;
  std::array<std::uint8_t, kBodyBytes> body_{};
};

/// Counts of axes left out by the conversion.
struct ConversionCounters {
  std::uint64_t overflow_axes = 0;      ///< Exactly -4096: the chip's overflow code.
  std::uint64_t out_of_range_axes = 0;  ///< Any other value outside -2048..2047.
};

/// Writes `raw` to `frame` (16 sensors, tesla, board axes, eq. 3-3). `lsb_per_gauss` is the
/// gain (230 for gain code 7).
void ConvertFrame(const RawFrame& raw, double lsb_per_gauss, sensors::SensorFrame* frame,
                  ConversionCounters* counters);

/// Board-axis field (gauss) of sensor `s` of `raw`, and which axes are valid.
void RawToBoardGauss(const RawFrame& raw, int s, double lsb_per_gauss, double gauss[3],
                     bool valid[3]);

}  // namespace magloc::hw
