// The sensor-array firmware: a command interpreter over the USB serial link (thesis section
// 3.6.1, "Arduino Program"), as an explicit state machine.
//
// States and transitions (Step() is the whole table; Firmware::Poll() only feeds it events
// and carries out the action it returns):
//
//   kDisconnected --connected--> kIdle           (action: send the greeting)
//   kIdle --line "0".."15"-->    kIdle           (read that sensor, reply one text line)
//   kIdle --line "16"-->         kIdle           (timing test, a few text lines)
//   kIdle --line "17"-->         kIdle           (one 107-byte snapshot)
//   kIdle --line "18"-->         kStreaming      (snapshots back to back)
//   kIdle --line "19"-->         kIdle           (bias-strap self-test of every chip, a line
//                                                 per chip)
//   kIdle --any other line-->    kIdle           (one-line error)
//   kStreaming --tick-->         kStreaming      (next snapshot; input is ignored: only a
//                                                 reset leaves this state, as in the thesis)
//   any --disconnected-->        kDisconnected   (only when connection checks are enabled)
//
// A line is the bytes up to '\n' or '\r'; empty lines are ignored; lines longer than
// kMaxLineLength are answered with the error.
//
// Two boards, one interpreter. By default the firmware drives the thesis board (16 HMC5983 on
// SPI) and its snapshots are the 107-byte frames. Given a WideSensors (a wide-frame board,
// magloc_fw/wide_sensors.h), snapshots are wide frames (228 bytes, with the sensors' LSB and
// each conversion's window and board time), the greeting says so, 0..15 print that sensor's
// counts of the next conversion, and 16 and 19 (HMC5983 timing and bias-strap self-test) are
// answered with an error line. The state table is the same for both.
#pragma once

#include <stdint.h>

#include "magloc_fw/hal.h"
#include "magloc_fw/sensor_board.h"
#include "magloc_fw/wide_sensors.h"

namespace magloc {
namespace fw {

enum class State : uint8_t { kDisconnected = 0, kIdle = 1, kStreaming = 2 };

enum class Event : uint8_t {
  kConnected = 0,
  kDisconnected = 1,
  kCommand = 2,     ///< A complete line holding a number 0..19 (`command`).
  kBadCommand = 3,  ///< A complete line that is not one.
  kTick = 4,        ///< Nothing received: time passes.
};

enum class Action : uint8_t {
  kNone = 0,
  kGreet,
  kForget,       ///< Drop partial input (lost host).
  kReadSensor,   ///< Command 0..15.
  kTimingTest,   ///< Command 16.
  kSnapshot,     ///< Command 17.
  kStartStream,  ///< Command 18: first snapshot of the stream.
  kStreamFrame,  ///< Next snapshot of the stream.
  kSelfTest,     ///< Command 19.
  kError,
};

struct Transition {
  State next;
  Action action;
};

constexpr int kCommandTimingTest = 16;
constexpr int kCommandSnapshot = 17;
constexpr int kCommandStream = 18;
constexpr int kCommandSelfTest = 19;
constexpr int kMaxCommand = kCommandSelfTest;
constexpr int kMaxLineLength = 15;

/// The transition table. `command` is used only with Event::kCommand.
Transition Step(State state, Event event, int command);

/// Parses a command line ("0".."19", decimal digits only). -1 for anything else.
int ParseCommand(const char* line, int length);

struct FirmwareConfig {
  SensorBoardConfig board;
  /// Watch Connected() while streaming (host: a closed pty is an unplug). On the Due it is
  /// off: SerialUSB's operator bool costs 10 ms, and the thesis board streams until reset.
  bool check_connection_while_streaming = false;
  /// How often Connected() is polled in the other states (us).
  uint32_t connection_check_interval_us = 100000;
  /// Snapshots timed by the timing test.
  int timing_test_frames = 50;
};

class Firmware {
 public:
  /// `wide` (borrowed, may be null): the board's sensors are wide-frame sensors, not the
  /// HMC5983 chips on hal.spi.
  Firmware(const Hal& hal, const FirmwareConfig& config, WideSensors* wide = nullptr);

  /// Initializes the chips (Arduino setup()).
  void Setup();
  /// Handles input and does at most one unit of work (Arduino loop()).
  void Poll();

  State state() const { return state_; }
  SensorBoard& board() { return board_; }
  uint32_t frames_sent() const { return frames_sent_; }
  uint32_t bytes_dropped() const { return bytes_dropped_; }

 private:
  Action Handle(Event event, int command);
  void Do(Action action, int command);
  void SendGreeting();
  void SendSensor(int i);
  void SendTimingTest();
  void SendSelfTest();
  void SendFrame(const int16_t counts[kNumSensors][3]);
  /// Waits (polling every board.poll_interval_us) for the next wide conversion.
  bool WaitWide();
  void SendWideFrame();
  void SendWideSensor(int i);
  void SendWideGreeting();
  void SendError();
  void WriteText(const char* s);
  void WriteInt(int32_t v);
  void WriteBytes(const uint8_t* data, size_t n);

  Hal hal_;
  FirmwareConfig config_;
  SensorBoard board_;
  State state_ = State::kDisconnected;
  char line_[kMaxLineLength + 1];
  int line_length_ = 0;
  bool line_overflow_ = false;
  uint32_t last_connection_check_us_ = 0;
  bool connected_ = false;
  uint32_t frames_sent_ = 0;
  uint32_t bytes_dropped_ = 0;
  int16_t counts_[kNumSensors][3];
  uint8_t frame_[kFrameBytes];
  WideSensors* wide_;
  WideReading wide_reading_;
  uint8_t wide_frame_[kWideFrameBytes];
};

}  // namespace fw
}  // namespace magloc
