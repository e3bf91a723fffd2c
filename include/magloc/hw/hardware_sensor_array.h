// HardwareSensorArray: the thesis board (16 HMC5983, Arduino Due) as a SensorArray, over any
// Transport. Localizers run on it unchanged.
//
// Read() connects on demand, sends command 18 (continuous snapshots), decodes frames and
// converts them (FrameDecoder, ConvertFrame). Device loss (the transport reports kLost, or no
// frame for `stall_timeout_s` while streaming) closes the transport, counts it, and returns
// ReadStatus::kFault with the reason in Describe(); later calls reconnect with exponential
// backoff (backoff_initial_s doubling up to backoff_max_s). Nothing here blocks longer than
// the caller's timeout, and nothing throws in Read().
//
// Frames of either kind (frame_decoder.h). A thesis frame has no timing: it is stamped when it
// arrives (utime_sample = arrival, window_us = 0). A wide frame carries the end of its
// conversion window on the board's clock and the window's length; BoardClockMap turns the
// board time into the host's, so utime_sample is the window's centre on the host clock and
// window_us its length (what the maglev localizer's window-averaged coil subtraction needs).
// `expect` rejects frames of the other kind (counted), so a run configured for one sensor
// never localizes the other's frames.
//
// The lower-level calls (Connect, SendCommand, ReadFrame, ReadLine) serve `magloc sensors`
// for the one-shot commands 0..17.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "magloc/hw/frame_decoder.h"
#include "magloc/hw/transport.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::hw {

/// Maps a board's microsecond clock (uint32, wraps at 2^32) to the host's utime from frames
/// stamped with board time. Each frame gives an upper bound on the offset:
///   arrival (host) = board time + offset + delay, delay >= 0  =>  offset <= arrival - board
/// The estimate is the smallest bound seen, allowed to rise by `drift_ppm` of the board time
/// elapsed (the two clocks drift apart), so it follows a drift and sits at the smallest delay
/// seen: mapped times are early by that minimum transport delay (tens of us on a pty; about
/// 0.1-1 ms over USB), and `delay_us` of each frame is its delay beyond that minimum.
/// A board time that jumps back or more than 10 s ahead (a reset board) restarts the map.
class BoardClockMap {
 public:
  explicit BoardClockMap(double drift_ppm = 100.0) : drift_ppm_(drift_ppm) {}
  void Reset() { have_ = false; }
  /// Host utime of board time `board_us`, given that a frame stamped with it arrived at
  /// `arrival_utime`. `delay_us` (optional): arrival minus the mapped time.
  std::int64_t Observe(std::uint32_t board_us, std::int64_t arrival_utime,
                       std::int64_t* delay_us = nullptr);
  std::uint64_t restarts() const { return restarts_; }

 private:
  double drift_ppm_;
  bool have_ = false;
  std::uint32_t last_raw_ = 0;
  std::int64_t last_board_us_ = 0;  // unwrapped
  double offset_us_ = 0.0;
  std::uint64_t restarts_ = 0;
};

enum class ExpectFrames { kAny, kThesis, kWide };

struct HardwareArrayOptions {
  double lsb_per_gauss = 230.0;  ///< Thesis frames: gain code 7 (the firmware's default).
  ExpectFrames expect = ExpectFrames::kAny;
  /// Added to every wide frame's sample time (us): a diagnostic for the timing the
  /// window-averaged coil subtraction depends on; 0 in use.
  std::int64_t frame_time_offset_us = 0;
  /// Wide frames: the board's clock is this host's CLOCK_REALTIME (low 32 bits of its
  /// microseconds; a board synchronized to the host, or the virtual board with
  /// VirtualBoardOptions::wide_host_clock), so no BoardClockMap is needed.
  bool board_clock_is_host = false;
  double backoff_initial_s = 0.1;
  double backoff_max_s = 2.0;
  double stall_timeout_s = 2.0;   ///< No frame this long while streaming = device lost.
  bool stream = true;             ///< Send command 18 on every (re)connect.
};

/// The link's figures as JSON: frames of each kind, decoder faults, conversion counters,
/// device losses, and for wide frames the missed conversions and the arrival delay beyond the
/// smallest one (mean, max, us).
nlohmann::json LinkFiguresJson(const class HardwareSensorArray& array);

/// The options for a board of sensor `sensor_name`: "hmc5983" expects thesis frames, "future"
/// wide frames, anything else either kind.
HardwareArrayOptions HardwareArrayOptionsFor(const std::string& sensor_name);

struct HardwareCounters {
  std::uint64_t connects = 0;
  std::uint64_t connect_failures = 0;
  std::uint64_t losses = 0;       ///< Device lost after a connection (EIO, EOF, unplug, stall).
  std::uint64_t stalls = 0;       ///< Of the losses: no frame for stall_timeout_s.
  std::uint64_t unexpected_kind = 0;  ///< Frames dropped: not the kind `expect` asks for.
  /// Wide frames: conversions the board did not send (gaps in the sequence), and each
  /// frame's arrival after its window ended beyond the smallest such delay (BoardClockMap).
  std::uint64_t missed_conversions = 0;
  double delay_sum_us = 0.0;
  std::int64_t delay_max_us = 0;
};

class HardwareSensorArray final : public sensors::SensorArray {
 public:
  HardwareSensorArray(std::unique_ptr<Transport> transport, HardwareArrayOptions options = {});
  ~HardwareSensorArray() override;

  int num_sensors() const override { return kBoardSensors; }
  sensors::ReadStatus Read(sensors::SensorFrame* frame, double timeout_s) override;
  std::string Describe() const override;

  /// Opens the transport now (and, when streaming, sends command 18). False with `error`.
  bool Connect(std::string* error);
  bool connected() const { return transport_->is_open(); }
  /// Sends a decimal command and a newline.
  bool SendCommand(int command, std::string* error);
  /// Waits up to `timeout_s` for the next decoded frame (no conversion).
  sensors::ReadStatus ReadRawFrame(RawFrame* raw, double timeout_s);
  /// Waits up to `timeout_s` for the next text line (without the newline).
  sensors::ReadStatus ReadLine(std::string* line, double timeout_s);

  const DecoderCounters& decoder_counters() const { return decoder_.counters(); }
  const ConversionCounters& conversion_counters() const { return conversion_; }
  const HardwareCounters& counters() const { return counters_; }
  const std::string& status() const { return status_; }

 private:
  enum class Want { kFrame, kLine };
  sensors::ReadStatus Pump(Want want, RawFrame* raw, std::string* line, double timeout_s);
  void Lose(const std::string& why, bool stall);
  bool Reconnect();

  std::unique_ptr<Transport> transport_;
  HardwareArrayOptions options_;
  FrameDecoder decoder_;
  ConversionCounters conversion_;
  HardwareCounters counters_;
  std::string status_;
  double next_attempt_s_ = 0.0;
  double backoff_s_ = 0.0;
  double last_frame_s_ = 0.0;
  std::uint32_t sequence_ = 0;
  BoardClockMap clock_map_;
  bool have_wide_sequence_ = false;
  std::uint32_t last_wide_sequence_ = 0;
  std::array<std::uint8_t, 4096> buffer_{};
  std::size_t buffer_pos_ = 0;
  std::size_t buffer_len_ = 0;
  std::string line_accumulator_;
};

}  // namespace magloc::hw
