#include "magloc/hw/hardware_sensor_array.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include <fmt/format.h>

namespace magloc::hw {

namespace {
double NowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
std::int64_t WallUtime() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}
constexpr double kWriteTimeout_s = 0.5;
}  // namespace

std::int64_t BoardClockMap::Observe(std::uint32_t board_us, std::int64_t arrival_utime,
                                    std::int64_t* delay_us) {
  std::int64_t board = 0;
  if (have_) {
    const auto step = static_cast<std::int32_t>(board_us - last_raw_);
    if (step < 0 || step > 10000000) {
      have_ = false;
      ++restarts_;
    } else {
      board = last_board_us_ + step;
    }
  }
  const double bound = static_cast<double>(arrival_utime - board);
  if (!have_) {
    offset_us_ = bound;
    have_ = true;
  } else {
    const double risen =
        offset_us_ + 1e-6 * drift_ppm_ * static_cast<double>(board - last_board_us_);
    offset_us_ = std::min(risen, bound);
  }
  last_raw_ = board_us;
  last_board_us_ = board;
  const std::int64_t mapped = board + std::llround(offset_us_);
  if (delay_us != nullptr) *delay_us = arrival_utime - mapped;
  return mapped;
}

nlohmann::json LinkFiguresJson(const HardwareSensorArray& array) {
  const DecoderCounters& d = array.decoder_counters();
  const ConversionCounters& c = array.conversion_counters();
  const HardwareCounters& h = array.counters();
  const std::uint64_t wide = d.wide_frames;
  return {{"frames", d.frames},
          {"wide_frames", wide},
          {"preamble_bytes", d.preamble_bytes},
          {"garbage_bytes", d.garbage_bytes},
          {"truncated_frames", d.truncated_frames},
          {"bad_stop", d.bad_stop},
          {"bad_terminator", d.bad_terminator},
          {"bad_checksum", d.bad_checksum},
          {"bad_header", d.bad_header},
          {"overflow_axes", c.overflow_axes},
          {"out_of_range_axes", c.out_of_range_axes},
          {"losses", h.losses},
          {"unexpected_kind", h.unexpected_kind},
          {"missed_conversions", h.missed_conversions},
          {"delay_mean_us", wide > 0 ? h.delay_sum_us / static_cast<double>(wide) : 0.0},
          {"delay_max_us", h.delay_max_us}};
}

HardwareArrayOptions HardwareArrayOptionsFor(const std::string& sensor_name) {
  HardwareArrayOptions o;
  if (sensor_name == "hmc5983") o.expect = ExpectFrames::kThesis;
  if (sensor_name == "future") o.expect = ExpectFrames::kWide;
  return o;
}

HardwareSensorArray::HardwareSensorArray(std::unique_ptr<Transport> transport,
                                         HardwareArrayOptions options)
    : transport_(std::move(transport)), options_(options), status_("not connected") {
  backoff_s_ = options_.backoff_initial_s;
  line_accumulator_.reserve(256);
}

HardwareSensorArray::~HardwareSensorArray() { transport_->Close(); }

bool HardwareSensorArray::Connect(std::string* error) {
  if (!transport_->Open(error)) {
    ++counters_.connect_failures;
    status_ = *error;
    return false;
  }
  ++counters_.connects;
  decoder_.Reset();
  clock_map_.Reset();
  have_wide_sequence_ = false;
  buffer_pos_ = buffer_len_ = 0;
  line_accumulator_.clear();
  last_frame_s_ = NowS();
  backoff_s_ = options_.backoff_initial_s;
  status_ = "connected";
  if (options_.stream && !SendCommand(18, error)) {
    Lose(*error, false);
    return false;
  }
  return true;
}

bool HardwareSensorArray::SendCommand(int command, std::string* error) {
  const std::string text = std::to_string(command) + "\n";
  const IoStatus s = transport_->Write(reinterpret_cast<const std::uint8_t*>(text.data()),
                                       text.size(), kWriteTimeout_s, error);
  if (s == IoStatus::kOk) return true;
  if (s == IoStatus::kTimeout) *error = transport_->Describe() + ": write timed out";
  return false;
}

void HardwareSensorArray::Lose(const std::string& why, bool stall) {
  transport_->Close();
  ++counters_.losses;
  if (stall) ++counters_.stalls;
  next_attempt_s_ = NowS() + backoff_s_;
  status_ = fmt::format("device lost ({}); reconnecting in {:.1f} s", why, backoff_s_);
}

bool HardwareSensorArray::Reconnect() {
  const double now = NowS();
  if (now < next_attempt_s_) return false;
  std::string error;
  if (Connect(&error)) return true;
  next_attempt_s_ = now + backoff_s_;
  status_ = fmt::format("{}; retrying in {:.1f} s", error, backoff_s_);
  backoff_s_ = std::min(options_.backoff_max_s, 2.0 * backoff_s_);
  return false;
}

sensors::ReadStatus HardwareSensorArray::Pump(Want want, RawFrame* raw, std::string* line,
                                              double timeout_s) {
  const double deadline = NowS() + timeout_s;
  for (;;) {
    if (!transport_->is_open() && !Reconnect()) {
      // Down: wait for the next attempt or the deadline, whichever comes first.
      const double now = NowS();
      if (now >= deadline) return sensors::ReadStatus::kFault;
      const double wait = std::max(1e-3, std::min(deadline, next_attempt_s_) - now);
      std::this_thread::sleep_for(std::chrono::duration<double>(wait));
      continue;
    }
    // Frames already decoded, then what is buffered.
    if (want == Want::kFrame && decoder_.Pop(raw)) {
      last_frame_s_ = NowS();
      return sensors::ReadStatus::kOk;
    }
    while (buffer_pos_ < buffer_len_) {
      const std::uint8_t b = buffer_[buffer_pos_++];
      if (want == Want::kFrame) {
        if (decoder_.Push(b, raw)) {
          last_frame_s_ = NowS();
          return sensors::ReadStatus::kOk;
        }
      } else {
        if (b == '\n') {
          *line = line_accumulator_;
          line_accumulator_.clear();
          return sensors::ReadStatus::kOk;
        }
        if (b != '\r' && line_accumulator_.size() < 1024) {
          line_accumulator_.push_back(static_cast<char>(b));
        }
      }
    }
    const double now = NowS();
    if (want == Want::kFrame && options_.stream && now - last_frame_s_ > options_.stall_timeout_s) {
      Lose(fmt::format("no frame for {:.1f} s", now - last_frame_s_), true);
      return sensors::ReadStatus::kFault;
    }
    const double left = deadline - now;
    if (left <= 0) return sensors::ReadStatus::kTimeout;
    std::size_t n = 0;
    std::string error;
    const IoStatus s =
        transport_->Read(buffer_.data(), buffer_.size(), std::min(left, 0.1), &n, &error);
    if (s == IoStatus::kLost) {
      Lose(error, false);
      return sensors::ReadStatus::kFault;
    }
    buffer_pos_ = 0;
    buffer_len_ = n;
  }
}

sensors::ReadStatus HardwareSensorArray::ReadRawFrame(RawFrame* raw, double timeout_s) {
  return Pump(Want::kFrame, raw, nullptr, timeout_s);
}

sensors::ReadStatus HardwareSensorArray::ReadLine(std::string* line, double timeout_s) {
  return Pump(Want::kLine, nullptr, line, timeout_s);
}

sensors::ReadStatus HardwareSensorArray::Read(sensors::SensorFrame* frame, double timeout_s) {
  RawFrame raw;
  const double deadline = NowS() + timeout_s;
  for (;;) {
    const sensors::ReadStatus s =
        Pump(Want::kFrame, &raw, nullptr, std::max(0.0, deadline - NowS()));
    if (s != sensors::ReadStatus::kOk) return s;
    const std::int64_t arrival = WallUtime();
    const bool wide = raw.kind == FrameKind::kWide;
    if ((options_.expect == ExpectFrames::kThesis && wide) ||
        (options_.expect == ExpectFrames::kWide && !wide)) {
      ++counters_.unexpected_kind;
      status_ = wide ? "dropping wide frames (expected the thesis board's)"
                     : "dropping thesis frames (expected wide frames)";
      continue;
    }
    ConvertFrame(raw, options_.lsb_per_gauss, frame, &conversion_);
    if (wide) {
      if (have_wide_sequence_) {
        const std::uint32_t gap = raw.sequence - last_wide_sequence_;
        if (gap > 1 && gap < 0x80000000u) counters_.missed_conversions += gap - 1;
      }
      have_wide_sequence_ = true;
      last_wide_sequence_ = raw.sequence;
      std::int64_t delay = 0;
      std::int64_t end = 0;
      if (options_.board_clock_is_host) {
        const auto behind =
            static_cast<std::int32_t>(static_cast<std::uint32_t>(arrival) - raw.window_end_us);
        end = arrival - behind;
        delay = behind;
      } else {
        end = clock_map_.Observe(raw.window_end_us, arrival, &delay);
      }
      counters_.delay_sum_us += static_cast<double>(delay);
      counters_.delay_max_us = std::max(counters_.delay_max_us, delay);
      frame->window_us = raw.window_us;
      frame->utime_sample =
          end - static_cast<std::int64_t>(raw.window_us / 2) + options_.frame_time_offset_us;
    } else {
      frame->window_us = 0;
      frame->utime_sample = arrival;
    }
    frame->sequence = sequence_++;
    status_ = "receiving frames";
    return s;
  }
}

std::string HardwareSensorArray::Describe() const {
  const DecoderCounters& d = decoder_.counters();
  if (d.wide_frames > 0 && d.frames == 0) {
    return fmt::format(
        "wide x16 via {}: {}; wide frames {}, missed conversions {}, faults: garbage {} B, "
        "truncated {}, bad stop {}, bad terminator {}, bad crc {}, bad header {}, overflow "
        "axes {}, losses {}",
        transport_->Describe(), status_, d.wide_frames, counters_.missed_conversions,
        d.garbage_bytes, d.truncated_frames, d.bad_stop, d.bad_terminator, d.bad_checksum,
        d.bad_header, conversion_.overflow_axes, counters_.losses);
  }
  return fmt::format(
      "hmc5983 x16 via {}: {}; frames {}, faults: garbage {} B, truncated {}, bad stop {}, "
      "bad terminator {}, overflow axes {}, losses {}",
      transport_->Describe(), status_, d.frames, d.garbage_bytes, d.truncated_frames, d.bad_stop,
      d.bad_terminator, conversion_.overflow_axes, counters_.losses);
}

}  // namespace magloc::hw
