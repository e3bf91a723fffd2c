#include "magloc_fw/firmware.h"

namespace magloc {
namespace fw {

Transition Step(State state, Event event, int command) {
  Transition t = {state, Action::kNone};
  if (event == Event::kDisconnected) {
    t.next = State::kDisconnected;
    t.action = Action::kForget;
    return t;
  }
  switch (state) {
    case State::kDisconnected:
      if (event == Event::kConnected) {
        t.next = State::kIdle;
        t.action = Action::kGreet;
      }
      break;
    case State::kIdle:
      if (event == Event::kBadCommand) {
        t.action = Action::kError;
      } else if (event == Event::kCommand) {
        if (command >= 0 && command < kNumSensors) {
          t.action = Action::kReadSensor;
        } else if (command == kCommandTimingTest) {
          t.action = Action::kTimingTest;
        } else if (command == kCommandSnapshot) {
          t.action = Action::kSnapshot;
        } else if (command == kCommandStream) {
          t.next = State::kStreaming;
          t.action = Action::kStartStream;
        } else if (command == kCommandSelfTest) {
          t.action = Action::kSelfTest;
        } else {
          t.action = Action::kError;
        }
      }
      break;
    case State::kStreaming:
      if (event == Event::kTick) t.action = Action::kStreamFrame;
      break;
  }
  return t;
}

int ParseCommand(const char* line, int length) {
  if (length <= 0 || length > 2) return -1;
  int v = 0;
  for (int i = 0; i < length; ++i) {
    if (line[i] < '0' || line[i] > '9') return -1;
    v = v * 10 + (line[i] - '0');
  }
  return v <= kMaxCommand ? v : -1;
}

Firmware::Firmware(const Hal& hal, const FirmwareConfig& config, WideSensors* wide)
    : hal_(hal), config_(config), board_(hal.spi, hal.gpio, hal.clock, config.board), wide_(wide) {
  line_[0] = '\0';
}

void Firmware::Setup() {
  if (wide_ != nullptr) {
    wide_->Begin();
  } else {
    board_.Begin();
  }
}

void Firmware::Poll() {
  const bool check = state_ != State::kStreaming || config_.check_connection_while_streaming;
  const uint32_t now = hal_.clock->Micros();
  if (check && (state_ == State::kDisconnected ||
                static_cast<uint32_t>(now - last_connection_check_us_) >=
                    config_.connection_check_interval_us)) {
    last_connection_check_us_ = now;
    const bool c = hal_.serial->Connected();
    if (c != connected_) {
      connected_ = c;
      Handle(c ? Event::kConnected : Event::kDisconnected, -1);
    }
  }
  if (state_ == State::kDisconnected) {
    hal_.clock->DelayMicros(1000);
    return;
  }
  bool handled_line = false;
  int b;
  while ((b = hal_.serial->ReadByte()) >= 0) {
    const char c = static_cast<char>(b);
    if (c == '\n' || c == '\r') {
      if (line_length_ == 0 && !line_overflow_) continue;
      line_[line_length_] = '\0';
      const int cmd = line_overflow_ ? -1 : ParseCommand(line_, line_length_);
      const Action done = Handle(cmd >= 0 ? Event::kCommand : Event::kBadCommand, cmd);
      line_length_ = 0;
      line_overflow_ = false;
      handled_line = handled_line || done != Action::kNone;
      if (state_ != State::kIdle) break;
    } else if (line_length_ < kMaxLineLength) {
      line_[line_length_++] = c;
    } else {
      line_overflow_ = true;
    }
  }
  // One unit of work per call: a handled command or a tick.
  if (!handled_line) Handle(Event::kTick, -1);
  if (state_ == State::kIdle) hal_.clock->DelayMicros(config_.board.poll_interval_us);
}

Action Firmware::Handle(Event event, int command) {
  const Transition t = Step(state_, event, command);
  state_ = t.next;
  Do(t.action, command);
  return t.action;
}

void Firmware::Do(Action action, int command) {
  switch (action) {
    case Action::kNone:
      break;
    case Action::kGreet:
      line_length_ = 0;
      line_overflow_ = false;
      SendGreeting();
      break;
    case Action::kForget:
      line_length_ = 0;
      line_overflow_ = false;
      break;
    case Action::kReadSensor:
      if (wide_ != nullptr) {
        SendWideSensor(command);
      } else {
        SendSensor(command);
      }
      break;
    case Action::kTimingTest:
      if (wide_ != nullptr) {
        SendError();
      } else {
        SendTimingTest();
      }
      break;
    case Action::kSnapshot:
      if (wide_ != nullptr) {
        if (WaitWide()) SendWideFrame();
        break;
      }
      board_.Snapshot(counts_);
      SendFrame(counts_);
      break;
    case Action::kStartStream:
      if (wide_ != nullptr) {
        // Drop a conversion that completed before the command: the stream starts fresh.
        wide_->Take(&wide_reading_);
        if (WaitWide()) SendWideFrame();
        break;
      }
      board_.TriggerAll();
      // Fall through to the first frame of the stream.
      board_.WaitAllReady();
      board_.ReadAll(counts_, true);
      SendFrame(counts_);
      break;
    case Action::kStreamFrame:
      if (wide_ != nullptr) {
        if (WaitWide()) SendWideFrame();
        break;
      }
      board_.WaitAllReady();
      board_.ReadAll(counts_, true);
      SendFrame(counts_);
      break;
    case Action::kSelfTest:
      if (wide_ != nullptr) {
        SendError();
      } else {
        SendSelfTest();
      }
      break;
    case Action::kError:
      SendError();
      break;
  }
}

void Firmware::SendGreeting() {
  if (wide_ != nullptr) {
    SendWideGreeting();
    return;
  }
  WriteText("magloc sensor array: 16 x HMC5983 on SPI, firmware 0.1\n");
  WriteText("sensors present: ");
  int n = 0;
  for (int i = 0; i < kNumSensors; ++i) n += board_.present(i) ? 1 : 0;
  WriteInt(n);
  WriteText("/16");
  if (n < kNumSensors) {
    WriteText(" (missing:");
    for (int i = 0; i < kNumSensors; ++i) {
      if (board_.present(i)) continue;
      WriteText(" ");
      WriteInt(i);
    }
    WriteText("; their axes read -4096)");
  }
  WriteText("\n");
  if (board_.config().self_test) {
    WriteText("self-test (bias strap, 243..575 LSB):");
    int failed = 0;
    for (int i = 0; i < kNumSensors; ++i) {
      if (board_.present(i) && !board_.self_test(i).passed) {
        WriteText(" fail ");
        WriteInt(i);
        ++failed;
      }
    }
    if (failed == 0) WriteText(" pass");
    WriteText("\n");
  }
  WriteText("gain code ");
  WriteInt(board_.config().gain_code);
  WriteText(", ");
  WriteInt(GainLsbPerGauss(board_.config().gain_code));
  WriteText(" LSB/Ga\n");
  WriteText("commands (decimal + newline): 0..15 read one sensor; 16 timing test; "
            "17 one 107-byte snapshot; 18 continuous snapshots until reset; 19 self-test\n");
  WriteText("ready\n");
}

void Firmware::SendSensor(int i) {
  int16_t xyz[3];
  WriteText("sensor ");
  WriteInt(i);
  if (!board_.present(i)) {
    WriteText(": absent (identification failed)\n");
    return;
  }
  const bool ok = board_.ReadOne(i, xyz);
  WriteText(": x ");
  WriteInt(xyz[0]);
  WriteText(" y ");
  WriteInt(xyz[1]);
  WriteText(" z ");
  WriteInt(xyz[2]);
  WriteText(" counts (sensor axes, ");
  WriteInt(GainLsbPerGauss(board_.config().gain_code));
  WriteText(" LSB/Ga)");
  if (!ok) WriteText(" [drdy timeout]");
  WriteText("\n");
}

void Firmware::SendTimingTest() {
  Clock* clock = hal_.clock;
  WriteText("timing test\n");
  const uint32_t t0 = clock->Micros();
  board_.TriggerAll();
  const uint32_t t1 = clock->Micros();
  const uint16_t timeouts = board_.WaitAllReady();
  const uint32_t t2 = clock->Micros();
  board_.ReadAll(counts_, false);
  const uint32_t t3 = clock->Micros();
  WriteText("trigger all: ");
  WriteInt(static_cast<int32_t>(t1 - t0));
  WriteText(" us\nwait for drdy: ");
  WriteInt(static_cast<int32_t>(t2 - t1));
  WriteText(" us\nread all: ");
  WriteInt(static_cast<int32_t>(t3 - t2));
  WriteText(" us\ndrdy timeouts: ");
  WriteInt(__builtin_popcount(timeouts));
  WriteText("\n");
  const int n = config_.timing_test_frames;
  const uint32_t s0 = clock->Micros();
  board_.TriggerAll();
  for (int k = 0; k < n; ++k) {
    board_.WaitAllReady();
    board_.ReadAll(counts_, true);
    BuildFrame(counts_, frame_);  // built, not sent: measures the sensor side alone
  }
  board_.WaitAllReady();
  const uint32_t elapsed = clock->Micros() - s0;
  WriteText("pipelined snapshots: ");
  WriteInt(n);
  WriteText(" in ");
  WriteInt(static_cast<int32_t>(elapsed));
  WriteText(" us = ");
  const uint32_t centi_hz =
      elapsed > 0
          ? static_cast<uint32_t>((100ull * 1000000ull * static_cast<uint32_t>(n)) / elapsed)
          : 0;
  WriteInt(static_cast<int32_t>(centi_hz / 100));
  WriteText(".");
  if (centi_hz % 100 < 10) WriteText("0");
  WriteInt(static_cast<int32_t>(centi_hz % 100));
  WriteText(" Hz\ntiming test done\n");
}

void Firmware::SendSelfTest() {
  int16_t lo = 0;
  int16_t hi = 0;
  SelfTestLimits(kSelfTestGainCode, &lo, &hi);
  WriteText("self-test: bias strap, gain ");
  WriteInt(kSelfTestGainCode);
  WriteText(" (");
  WriteInt(GainLsbPerGauss(kSelfTestGainCode));
  WriteText(" LSB/Ga), pass ");
  WriteInt(lo);
  WriteText("..");
  WriteInt(hi);
  WriteText(" LSB on every axis\n");
  board_.RunSelfTest();
  int pass = 0;
  int fail = 0;
  int absent = 0;
  for (int i = 0; i < kNumSensors; ++i) {
    WriteText("self-test sensor ");
    WriteInt(i);
    if (!board_.present(i)) {
      WriteText(": absent\n");
      ++absent;
      continue;
    }
    const SelfTestResult& r = board_.self_test(i);
    WriteText(r.passed ? ": pass x " : ": fail x ");
    WriteInt(r.response[0]);
    WriteText(" y ");
    WriteInt(r.response[1]);
    WriteText(" z ");
    WriteInt(r.response[2]);
    if (r.timed_out) WriteText(" [drdy timeout]");
    WriteText("\n");
    if (r.passed) {
      ++pass;
    } else {
      ++fail;
    }
  }
  WriteText("self-test done: ");
  WriteInt(pass);
  WriteText(" pass, ");
  WriteInt(fail);
  WriteText(" fail, ");
  WriteInt(absent);
  WriteText(" absent\n");
}

void Firmware::SendFrame(const int16_t counts[kNumSensors][3]) {
  BuildFrame(counts, frame_);
  WriteBytes(frame_, kFrameBytes);
  ++frames_sent_;
}

void Firmware::SendError() {
  if (wide_ != nullptr) {
    WriteText("error: command '");
    WriteText(line_overflow_ ? "(too long)" : line_);
    WriteText("' is not available on this board; send 0..15, 17 or 18 and a newline\n");
    return;
  }
  WriteText("error: unknown command '");
  WriteText(line_overflow_ ? "(too long)" : line_);
  WriteText("'; send 0..15, 16, 17, 18 or 19 and a newline\n");
}

bool Firmware::WaitWide() {
  const WideSensorInfo info = wide_->Info();
  // Three periods and the HMC5983 path's 20 ms DRDY allowance: a stopped sensor, not a slow one.
  const uint32_t timeout_us = 3 * info.period_us + 20000;
  const uint32_t t0 = hal_.clock->Micros();
  while (!wide_->Take(&wide_reading_)) {
    if (static_cast<uint32_t>(hal_.clock->Micros() - t0) > timeout_us) return false;
    hal_.clock->DelayMicros(config_.board.poll_interval_us);
  }
  return true;
}

void Firmware::SendWideFrame() {
  const WideSensorInfo info = wide_->Info();
  WideFrameHeader h;
  h.kind = info.kind;
  h.sequence = wide_reading_.sequence;
  h.window_end_us = wide_reading_.window_end_us;
  h.window_us = wide_reading_.window_us;
  h.lsb_pT = info.lsb_pT;
  h.max_count = info.max_count;
  BuildWideFrame(h, wide_reading_.counts, wide_frame_);
  WriteBytes(wide_frame_, kWideFrameBytes);
  ++frames_sent_;
}

void Firmware::SendWideSensor(int i) {
  WriteText("sensor ");
  WriteInt(i);
  if (!WaitWide()) {
    WriteText(": no conversion [timeout]\n");
    return;
  }
  WriteText(": x ");
  WriteInt(wide_reading_.counts[i][0]);
  WriteText(" y ");
  WriteInt(wide_reading_.counts[i][1]);
  WriteText(" z ");
  WriteInt(wide_reading_.counts[i][2]);
  WriteText(" counts (sensor axes, ");
  WriteInt(static_cast<int32_t>(wide_->Info().lsb_pT));
  WriteText(" pT/LSB)\n");
}

void Firmware::SendWideGreeting() {
  const WideSensorInfo info = wide_->Info();
  WriteText("magloc sensor array: 16 wide-frame sensors (kind ");
  WriteInt(static_cast<int32_t>(info.kind));
  WriteText("), firmware 0.1\n");
  WriteText("sensors present: 16/16\n");
  WriteText("wide frames: ");
  WriteInt(static_cast<int32_t>(kWideFrameBytes));
  WriteText(" bytes, ");
  WriteInt(static_cast<int32_t>(info.lsb_pT));
  WriteText(" pT/LSB, valid counts up to +-");
  WriteInt(info.max_count);
  WriteText(", a conversion every ");
  WriteInt(static_cast<int32_t>(info.period_us));
  WriteText(" us\n");
  WriteText(
      "commands (decimal + newline): 0..15 read one sensor; 17 one wide snapshot; "
      "18 continuous wide snapshots until reset\n");
  WriteText("ready\n");
}

void Firmware::WriteBytes(const uint8_t* data, size_t n) {
  const size_t w = hal_.serial->Write(data, n);
  if (w < n) bytes_dropped_ += static_cast<uint32_t>(n - w);
}

void Firmware::WriteText(const char* s) {
  size_t n = 0;
  while (s[n] != '\0') ++n;
  WriteBytes(reinterpret_cast<const uint8_t*>(s), n);
}

void Firmware::WriteInt(int32_t v) {
  char buf[12];
  int k = 0;
  uint32_t u = v < 0 ? static_cast<uint32_t>(-(static_cast<int64_t>(v))) : static_cast<uint32_t>(v);
  do {
    buf[k++] = static_cast<char>('0' + u % 10);
    u /= 10;
  } while (u > 0);
  if (v < 0) buf[k++] = '-';
  char out[12];
  for (int i = 0; i < k; ++i) out[i] = buf[k - 1 - i];
  WriteBytes(reinterpret_cast<const uint8_t*>(out), static_cast<size_t>(k));
}

}  // namespace fw
}  // namespace magloc
