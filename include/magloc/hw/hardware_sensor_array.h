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
// The lower-level calls (Connect, SendCommand, ReadFrame, ReadLine) serve `magloc sensors`
// for the one-shot commands 0..17.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "magloc/hw/frame_decoder.h"
#include "magloc/hw/transport.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::hw {

struct HardwareArrayOptions {
  double lsb_per_gauss = 230.0;   ///< Gain code 7 (the firmware's default).
  double backoff_initial_s = 0.1;
  double backoff_max_s = 2.0;
  double stall_timeout_s = 2.0;   ///< No frame this long while streaming = device lost.
  bool stream = true;             ///< Send command 18 on every (re)connect.
};

struct HardwareCounters {
  std::uint64_t connects = 0;
  std::uint64_t connect_failures = 0;
  std::uint64_t losses = 0;       ///< Device lost after a connection (EIO, EOF, unplug, stall).
  std::uint64_t stalls = 0;       ///< Of the losses: no frame for stall_timeout_s.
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
  std::array<std::uint8_t, 4096> buffer_{};
  std::size_t buffer_pos_ = 0;
  std::size_t buffer_len_ = 0;
  std::string line_accumulator_;
};

}  // namespace magloc::hw
