// PC side of the USB frame protocol (firmware/MaglocCore/src/magloc_fw/frame.h): a streaming
// decoder that finds the two kinds of frame in an arbitrary byte stream (the thesis board's
// 107-byte "START" frames and the wide board's 228-byte "WIDE" frames), and the conversion of
// raw counts to a SensorFrame in tesla on board axes.
//
// Decoding: unclassified bytes wait in a buffer. A byte that cannot begin either start marker
// is skipped. Once a marker is matched, the decoder waits for that kind's whole frame and
// checks it: "STOP\n" and the NUL at their offsets and, for a wide frame, the CRC and the
// header (version 1, 16 sensors, a non-zero LSB and count limit). A frame that fails is
// classified (another start marker inside it: truncated; else which check failed), its start
// marker is skipped, and the bytes after it are scanned again, so the decoder resynchronizes
// on the next real marker of either kind; a rejected wide frame can hold up to two whole
// thesis frames, which are delivered. Every byte is accounted for in the counters:
//   bytes fed = 107 frames + 228 wide_frames + preamble_bytes + garbage_bytes + pending_bytes()
// (plus what Reset() dropped). Bytes before the first good frame since Reset() are
// `preamble_bytes` (the board's greeting, text replies), not faults. No allocation: fixed
// buffers only.
//
// Conversion: counts x LSB, eq. 3-3 (board = x, -y, -z of sensor). Thesis frames: the LSB is
// the caller's (1/230 G at gain code 7) and an axis outside -2048..2047 (the -4096 overflow
// code, or a corrupted value) is invalid. Wide frames carry their LSB and count limit; an axis
// outside -max_count-1..max_count is invalid.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "magloc/sensors/sensor_array.h"
#include "magloc_fw/frame.h"

namespace magloc::hw {

constexpr int kBoardSensors = fw::kFrameSensors;

enum class FrameKind : std::uint8_t {
  kThesis,  ///< 107 bytes, int16 HMC5983 counts, no timing.
  kWide,    ///< 228 bytes, int32 counts, LSB, conversion window and board time.
};

/// One frame as sent: counts[s] = sensor s's x, y, z counts on its own axes.
struct RawFrame {
  FrameKind kind = FrameKind::kThesis;
  std::array<std::array<std::int32_t, 3>, kBoardSensors> counts{};
  /// Wide frames only (zero for thesis frames): the header of magloc_fw/frame.h.
  fw::WideSensorKind sensor_kind = fw::WideSensorKind::kUnknown;
  std::uint32_t sequence = 0;
  std::uint32_t window_end_us = 0;  ///< Board clock, wraps at 2^32.
  std::uint32_t window_us = 0;
  std::uint32_t lsb_pT = 0;
  std::int32_t max_count = 0;
};

struct DecoderCounters {
  std::uint64_t frames = 0;            ///< Good thesis (107-byte) frames decoded.
  std::uint64_t wide_frames = 0;       ///< Good wide (228-byte) frames decoded.
  std::uint64_t preamble_bytes = 0;    ///< Text before the first frame (greeting, replies).
  std::uint64_t garbage_bytes = 0;     ///< Bytes skipped outside any frame after sync.
  std::uint64_t truncated_frames = 0;  ///< A start marker turned up inside a frame.
  std::uint64_t bad_stop = 0;          ///< "STOP\n" missing at its offset.
  std::uint64_t bad_terminator = 0;    ///< NUL missing at its offset.
  std::uint64_t bad_checksum = 0;      ///< Wide frame: CRC mismatch.
  std::uint64_t bad_header = 0;        ///< Wide frame: CRC good, header impossible.
  std::uint64_t good_frames() const { return frames + wide_frames; }
  std::uint64_t faults() const {
    return garbage_bytes + truncated_frames + bad_stop + bad_terminator + bad_checksum + bad_header;
  }
};

class FrameDecoder {
 public:
  /// Feeds one byte; returns true and fills `out` when a good frame is ready. One byte can
  /// complete two frames (after a rejected wide frame): call Pop() until it returns false.
  bool Push(std::uint8_t byte, RawFrame* out);
  /// The next good frame already decoded and not yet returned.
  bool Pop(RawFrame* out);
  /// Feeds `n` bytes, calling `on_frame(const RawFrame&)` for each good frame.
  template <typename F>
  void Feed(const std::uint8_t* data, std::size_t n, F&& on_frame) {
    RawFrame f;
    for (std::size_t i = 0; i < n; ++i) {
      if (!Push(data[i], &f)) continue;
      do {
        on_frame(static_cast<const RawFrame&>(f));
      } while (Pop(&f));
    }
  }
  /// Forgets any partial frame, undelivered frames and the sync state (a new connection);
  /// keeps the counters.
  void Reset();
  const DecoderCounters& counters() const { return counters_; }
  /// Bytes held in a partial match or a partial frame (not yet counted anywhere).
  std::size_t pending_bytes() const { return len_; }

 private:
  enum class Match { kNone, kPartial, kThesis, kWide };
  Match MatchAt(std::size_t at) const;
  void Scan();
  bool Check(FrameKind kind, const std::uint8_t* f);
  void Emit(FrameKind kind, const std::uint8_t* f);
  void Skip(std::size_t n);
  void Consume(std::size_t n);

  static constexpr std::size_t kCapacity = fw::kWideFrameBytes;
  static constexpr std::size_t kQueue = 2;  // thesis frames inside one rejected wide frame
  static_assert(kQueue * fw::kFrameBytes <= fw::kWideFrameBytes - fw::kWideStartBytes &&
                    (kQueue + 1) * fw::kFrameBytes > fw::kWideFrameBytes - fw::kWideStartBytes,
                "the queue holds every frame one rescan can find");

  DecoderCounters counters_;
  bool synced_ = false;
  std::array<std::uint8_t, 2 * kCapacity> buf_{};
  std::size_t begin_ = 0;
  std::size_t len_ = 0;
  std::array<RawFrame, kQueue> queue_{};
  std::size_t queue_head_ = 0;
  std::size_t queued_ = 0;
};

/// Counts of axes left out by the conversion.
struct ConversionCounters {
  /// Exactly the overflow code: -4096 (HMC5983), -max_count-2 (wide frames).
  std::uint64_t overflow_axes = 0;
  /// Any other value outside the valid range (-2048..2047; wide: -max_count-1..max_count).
  std::uint64_t out_of_range_axes = 0;
};

/// Writes `raw` to `frame` (16 sensors, tesla, board axes, eq. 3-3). `lsb_per_gauss` is the
/// gain of a thesis frame (230 for gain code 7); a wide frame carries its own. Leaves the
/// frame's times alone.
void ConvertFrame(const RawFrame& raw, double lsb_per_gauss, sensors::SensorFrame* frame,
                  ConversionCounters* counters);

/// Board-axis field (gauss) of sensor `s` of `raw`, and which axes are valid (`lsb_per_gauss`
/// as in ConvertFrame).
void RawToBoardGauss(const RawFrame& raw, int s, double lsb_per_gauss, double gauss[3],
                     bool valid[3]);

}  // namespace magloc::hw
