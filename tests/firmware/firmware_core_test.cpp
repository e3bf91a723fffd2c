// The portable firmware core on the host: transition table, command parsing, frame layout,
// the HMC5983 driver's bus protocol, and the whole command interpreter over simulated chips
// with a simulated clock (deterministic, instantaneous).
#include <deque>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "magloc/hw/frame_decoder.h"
#include "magloc/hw/sim_hmc5983.h"
#include "magloc/hw/sim_wide_sensors.h"
#include "magloc_fw/firmware.h"
#include "magloc_fw/frame.h"
#include "magloc_fw/hmc5983.h"
#include "magloc_fw/sensor_board.h"

namespace magloc::fw {
namespace {

TEST(FirmwareStep, TransitionTable) {
  EXPECT_EQ(Step(State::kDisconnected, Event::kTick, -1).next, State::kDisconnected);
  EXPECT_EQ(Step(State::kDisconnected, Event::kCommand, 17).action, Action::kNone);
  const Transition greet = Step(State::kDisconnected, Event::kConnected, -1);
  EXPECT_EQ(greet.next, State::kIdle);
  EXPECT_EQ(greet.action, Action::kGreet);
  for (int c = 0; c < 16; ++c) {
    const Transition t = Step(State::kIdle, Event::kCommand, c);
    EXPECT_EQ(t.next, State::kIdle);
    EXPECT_EQ(t.action, Action::kReadSensor);
  }
  EXPECT_EQ(Step(State::kIdle, Event::kCommand, 16).action, Action::kTimingTest);
  EXPECT_EQ(Step(State::kIdle, Event::kCommand, 17).action, Action::kSnapshot);
  EXPECT_EQ(Step(State::kIdle, Event::kCommand, 19).action, Action::kSelfTest);
  EXPECT_EQ(Step(State::kIdle, Event::kCommand, 19).next, State::kIdle);
  EXPECT_EQ(Step(State::kStreaming, Event::kCommand, 19).action, Action::kNone);
  const Transition stream = Step(State::kIdle, Event::kCommand, 18);
  EXPECT_EQ(stream.next, State::kStreaming);
  EXPECT_EQ(stream.action, Action::kStartStream);
  EXPECT_EQ(Step(State::kIdle, Event::kBadCommand, -1).action, Action::kError);
  EXPECT_EQ(Step(State::kIdle, Event::kTick, -1).action, Action::kNone);
  // Streaming ignores commands (only a reset leaves it) and sends a frame per tick.
  EXPECT_EQ(Step(State::kStreaming, Event::kCommand, 17).action, Action::kNone);
  EXPECT_EQ(Step(State::kStreaming, Event::kCommand, 17).next, State::kStreaming);
  EXPECT_EQ(Step(State::kStreaming, Event::kTick, -1).action, Action::kStreamFrame);
  for (State s : {State::kIdle, State::kStreaming, State::kDisconnected}) {
    EXPECT_EQ(Step(s, Event::kDisconnected, -1).next, State::kDisconnected);
  }
}

TEST(FirmwareStep, ParseCommand) {
  EXPECT_EQ(ParseCommand("0", 1), 0);
  EXPECT_EQ(ParseCommand("15", 2), 15);
  EXPECT_EQ(ParseCommand("18", 2), 18);
  EXPECT_EQ(ParseCommand("19", 2), 19);
  EXPECT_EQ(ParseCommand("20", 2), -1);
  EXPECT_EQ(ParseCommand("-1", 2), -1);
  EXPECT_EQ(ParseCommand("1a", 2), -1);
  EXPECT_EQ(ParseCommand("", 0), -1);
  EXPECT_EQ(ParseCommand("017", 3), -1);
  EXPECT_EQ(ParseCommand(" 1", 2), -1);
}

TEST(Frame, LayoutByHand) {
  int16_t counts[16][3] = {};
  counts[0][0] = 0x1234;
  counts[0][1] = -2;       // 0xFFFE
  counts[0][2] = 0x0102;
  counts[15][2] = -4096;   // 0xF000
  uint8_t out[kFrameBytes];
  ASSERT_EQ(BuildFrame(counts, out), 107u);
  EXPECT_EQ(std::string(reinterpret_cast<char*>(out), 5), "START");
  const uint8_t s0[6] = {0x12, 0x34, 0xFF, 0xFE, 0x01, 0x02};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(out[5 + i], s0[i]) << i;
  EXPECT_EQ(out[5 + 6 * 15 + 4], 0xF0);
  EXPECT_EQ(out[5 + 6 * 15 + 5], 0x00);
  EXPECT_EQ(std::string(reinterpret_cast<char*>(out + 101), 5), "STOP\n");
  EXPECT_EQ(out[106], 0);
}

TEST(PinMap, Table33) {
  const uint8_t cs[16] = {22, 26, 30, 34, 23, 27, 31, 35, 39, 43, 47, 51, 38, 42, 46, 50};
  const uint8_t drdy[16] = {24, 28, 32, 36, 25, 29, 33, 37, 41, 45, 49, 53, 40, 44, 48, 52};
  for (int i = 0; i < 16; ++i) {
    EXPECT_EQ(kCsPins[i], cs[i]);
    EXPECT_EQ(kDrdyPins[i], drdy[i]);
  }
}

TEST(Gain, Table) {
  EXPECT_EQ(GainLsbPerGauss(0), 1370);
  EXPECT_EQ(GainLsbPerGauss(5), 390);
  EXPECT_EQ(GainLsbPerGauss(7), 230);
  EXPECT_TRUE(IsValidCount(-2048));
  EXPECT_TRUE(IsValidCount(2047));
  EXPECT_FALSE(IsValidCount(-4096));
  EXPECT_FALSE(IsValidCount(2048));
}

// Records every SPI transaction (bytes between CS low and CS high) on the way to a real bus.
class SpyBus final : public SpiBus, public Gpio {
 public:
  explicit SpyBus(hw::SimSensorBus* bus) : bus_(bus) {}
  void Transfer(const uint8_t* tx, uint8_t* rx, size_t n) override {
    for (size_t i = 0; i < n; ++i) current_.push_back(tx[i]);
    bus_->Transfer(tx, rx, n);
  }
  void SetMode(uint8_t pin, PinMode m) override { bus_->SetMode(pin, m); }
  void Write(uint8_t pin, bool high) override {
    if (high && !current_.empty()) {
      transactions.push_back(current_);
      current_.clear();
    }
    bus_->Write(pin, high);
  }
  bool Read(uint8_t pin) override { return bus_->Read(pin); }
  std::vector<std::vector<uint8_t>> transactions;

 private:
  hw::SimSensorBus* bus_;
  std::vector<uint8_t> current_;
};

// Chip field: sensor s sees (s+1, -2(s+1), 3(s+1)) * 10 LSB worth of field on its own axes.
Eigen::Vector3d ChipField(int s) {
  const double lsb_T = 1e-4 / 230.0;
  return Eigen::Vector3d(10.0 * (s + 1), -20.0 * (s + 1), 30.0 * (s + 1)) * lsb_T;
}

TEST(Hmc5983Driver, BusProtocol) {
  hw::ManualClock clock;
  hw::SimSensorBus bus(&clock, [](int s, double) { return ChipField(s); });
  SpyBus spy(&bus);
  Hmc5983 chip(&spy, &spy, kCsPins[2], kDrdyPins[2]);
  chip.Begin();
  EXPECT_TRUE(chip.Identify());
  ASSERT_EQ(spy.transactions.size(), 1u);
  EXPECT_EQ(spy.transactions[0][0], 0x80 | 0x40 | 0x0A);  // read, auto-increment, IRA
  EXPECT_EQ(spy.transactions[0].size(), 4u);
  chip.Configure(kCraAverage1 | kCraRate220Hz, 7);
  ASSERT_EQ(spy.transactions.size(), 4u);
  EXPECT_EQ(spy.transactions[2], (std::vector<uint8_t>{0x01, 0xE0}));  // CRB: gain 7 in 7:5
  EXPECT_EQ(spy.transactions[3], (std::vector<uint8_t>{0x02, 0x03}));  // idle
  EXPECT_TRUE(chip.VerifyConfiguration());
  int16_t xyz[3];
  ASSERT_TRUE(chip.MeasureBlocking(&clock, 20000, xyz));
  // Trigger = write 1 to the mode register.
  bool saw_trigger = false;
  for (const auto& t : spy.transactions) saw_trigger |= t == std::vector<uint8_t>{0x02, 0x01};
  EXPECT_TRUE(saw_trigger);
  EXPECT_EQ(spy.transactions.back()[0], 0x80 | 0x40 | 0x03);  // burst from DXRA
  EXPECT_EQ(spy.transactions.back().size(), 7u);
  // Reordered from X, Z, Y to x, y, z.
  EXPECT_EQ(xyz[0], 30);
  EXPECT_EQ(xyz[1], -60);
  EXPECT_EQ(xyz[2], 90);
  // ~6 ms single-measurement latency.
  EXPECT_NEAR(clock.Now_s(), 6e-3, 0.2e-3);
}

TEST(Hmc5983Driver, SelfTestPassesAndFails) {
  hw::ManualClock clock;
  hw::SimSensorBus good(&clock, [](int s, double) { return ChipField(s); });
  Hmc5983 chip(&good, &good, kCsPins[0], kDrdyPins[0]);
  chip.Begin();
  chip.Configure(kCraAverage1 | kCraRate220Hz, 7);
  SelfTestResult r = chip.SelfTest(&clock, 50000);
  EXPECT_TRUE(r.passed);
  EXPECT_FALSE(r.timed_out);
  EXPECT_EQ(r.response[0], 452);  // 1.16 G * 390 LSB/G
  EXPECT_EQ(r.response[1], 452);
  EXPECT_EQ(r.response[2], 421);  // 1.08 G * 390
  EXPECT_TRUE(chip.VerifyConfiguration()) << "self-test must restore CRA/CRB";
  // A chip whose bias strap is dead fails.
  hw::SimChipOptions dead;
  dead.bias_gauss.setZero();
  hw::SimSensorBus bad(&clock, [](int s, double) { return ChipField(s); }, dead);
  Hmc5983 chip2(&bad, &bad, kCsPins[0], kDrdyPins[0]);
  chip2.Begin();
  chip2.Configure(kCraAverage1 | kCraRate220Hz, 7);
  EXPECT_FALSE(chip2.SelfTest(&clock, 50000).passed);
  // A weak one (30 %: 136 LSB) too, and one just inside the window passes.
  bad.chip(0)->set_bias_gauss(Eigen::Vector3d(0.348, 0.348, 0.324));
  EXPECT_FALSE(chip2.SelfTest(&clock, 50000).passed);
  bad.chip(0)->set_bias_gauss(Eigen::Vector3d(0.63, 0.63, 0.63));  // 246 LSB
  EXPECT_TRUE(chip2.SelfTest(&clock, 50000).passed);
  bad.chip(0)->set_bias_gauss(Eigen::Vector3d(0.60, 0.60, 0.60));  // 234 LSB
  EXPECT_FALSE(chip2.SelfTest(&clock, 50000).passed);
}

TEST(Hmc5983Driver, SelfTestResponseIgnoresTheExternalField) {
  // The chip reports the strap's response alone; a strong external field (here 0.6 G on x,
  // -0.5 G on z, as near the magnet) must neither be subtracted nor added.
  hw::ManualClock clock;
  hw::SimSensorBus bus(&clock, [](int, double) { return Eigen::Vector3d(0.6e-4, 0.0, -0.5e-4); });
  Hmc5983 chip(&bus, &bus, kCsPins[0], kDrdyPins[0]);
  chip.Begin();
  chip.Configure(kCraAverage1 | kCraRate220Hz, 7);
  const SelfTestResult r = chip.SelfTest(&clock, 50000);
  EXPECT_TRUE(r.passed);
  EXPECT_NEAR(r.response[0], 452, 1);
  EXPECT_NEAR(r.response[1], 452, 1);  // sensor y = chip Y
  EXPECT_NEAR(r.response[2], 421, 1);
}

TEST(Hmc5983Driver, SelfTestLimitsScaleWithTheGain) {
  int16_t lo = 0, hi = 0;
  SelfTestLimits(5, &lo, &hi);
  EXPECT_EQ(lo, 243);
  EXPECT_EQ(hi, 575);
  SelfTestLimits(7, &lo, &hi);  // 230 LSB/Ga
  EXPECT_EQ(lo, 143);
  EXPECT_EQ(hi, 339);
}

// A serial port made of two byte queues.
class FakeSerial final : public SerialPort {
 public:
  bool Connected() override { return connected; }
  int ReadByte() override {
    if (in.empty()) return -1;
    const int b = static_cast<unsigned char>(in.front());
    in.pop_front();
    return b;
  }
  size_t Write(const uint8_t* data, size_t n) override {
    out.append(reinterpret_cast<const char*>(data), n);
    return n;
  }
  void Send(const std::string& s) { in.insert(in.end(), s.begin(), s.end()); }
  std::string Take() {
    std::string s;
    s.swap(out);
    return s;
  }
  bool connected = false;
  std::deque<char> in;
  std::string out;
};

struct Rig {
  explicit Rig(std::vector<int> absent = {}, bool watch_connection = true)
      : bus(&clock, [](int s, double) { return ChipField(s); }, {}, absent) {
    hal = {&bus, &bus, &clock, &serial};
    config.check_connection_while_streaming = watch_connection;
    config.board.self_test = true;
    config.board.poll_interval_us = 100;
    firmware.reset(new Firmware(hal, config));
    firmware->Setup();
  }
  hw::ManualClock clock;
  hw::SimSensorBus bus;
  FakeSerial serial;
  Hal hal{};
  FirmwareConfig config;
  std::unique_ptr<Firmware> firmware;
  void Poll(int n = 1) {
    for (int i = 0; i < n; ++i) firmware->Poll();
  }
};

TEST(FirmwareInterpreter, GreetingOnConnectOnly) {
  Rig r;
  r.Poll(3);
  EXPECT_TRUE(r.serial.Take().empty()) << "nothing before a host connects";
  r.serial.connected = true;
  r.Poll();
  const std::string g = r.serial.Take();
  EXPECT_NE(g.find("sensors present: 16/16"), std::string::npos) << g;
  EXPECT_NE(g.find("self-test (bias strap, 243..575 LSB): pass"), std::string::npos) << g;
  EXPECT_NE(g.find("17 one 107-byte snapshot"), std::string::npos) << g;
  EXPECT_EQ(g.substr(g.size() - 6), "ready\n");
  r.Poll(3);
  EXPECT_TRUE(r.serial.Take().empty());
}

TEST(FirmwareInterpreter, Commands) {
  Rig r;
  r.serial.connected = true;
  r.Poll();
  r.serial.Take();
  // 0..15: one human-readable line, sensor axes.
  r.serial.Send("5\n");
  r.Poll();
  EXPECT_EQ(r.serial.Take(), "sensor 5: x 60 y -120 z 180 counts (sensor axes, 230 LSB/Ga)\n");
  r.serial.Send("15\r\n");
  r.Poll();
  EXPECT_EQ(r.serial.Take().rfind("sensor 15: x 160 y -320 z 480", 0), 0u);
  // 17: exactly one frame.
  r.serial.Send("17\n");
  r.Poll();
  std::string f = r.serial.Take();
  ASSERT_EQ(f.size(), 107u);
  EXPECT_EQ(f.substr(0, 5), "START");
  EXPECT_EQ(f.substr(101), std::string("STOP\n") + '\0');
  // Sensor 3 (x = 40 = 0x0028, y = -80 = 0xFFB0, z = 120 = 0x0078).
  EXPECT_EQ(static_cast<unsigned char>(f[5 + 18 + 1]), 0x28);
  EXPECT_EQ(static_cast<unsigned char>(f[5 + 18 + 2]), 0xFF);
  EXPECT_EQ(static_cast<unsigned char>(f[5 + 18 + 3]), 0xB0);
  EXPECT_EQ(static_cast<unsigned char>(f[5 + 18 + 5]), 0x78);
  // Anything else: one error line each.
  for (const char* bad : {"abc\n", "20\n", "-1\n", "1234567890123456789\n"}) {
    r.serial.Send(bad);
    r.Poll();
    const std::string e = r.serial.Take();
    EXPECT_EQ(e.rfind("error: unknown command", 0), 0u) << bad << " -> " << e;
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  }
  r.serial.Send("\n\r\n");  // empty lines are ignored
  r.Poll();
  EXPECT_TRUE(r.serial.Take().empty());
  // 16: timing test, ends with its terminator line, reports ~160 Hz.
  r.serial.Send("16\n");
  r.Poll();
  const std::string t = r.serial.Take();
  EXPECT_NE(t.find("timing test done\n"), std::string::npos) << t;
  const auto eq = t.find(" Hz");
  ASSERT_NE(eq, std::string::npos);
  const double hz = std::atof(t.c_str() + t.rfind("= ", eq) + 2);
  EXPECT_GT(hz, 140.0) << t;
  EXPECT_LT(hz, 170.0) << t;
  // 18: frames back to back; commands are then ignored.
  r.serial.Send("18\n");
  r.Poll(10);
  r.serial.Send("17\n0\n");
  r.Poll(10);
  const std::string s = r.serial.Take();
  ASSERT_EQ(s.size(), 20u * 107u);
  for (int k = 0; k < 20; ++k) EXPECT_EQ(s.substr(107 * k, 5), "START") << k;
  EXPECT_EQ(r.firmware->state(), State::kStreaming);
  // A disconnect (unplug) returns to waiting; the next host is greeted.
  r.serial.connected = false;
  r.clock.Advance(1.0);
  r.Poll(2);
  EXPECT_EQ(r.firmware->state(), State::kDisconnected);
  r.serial.Take();
  r.serial.connected = true;
  r.Poll();
  EXPECT_NE(r.serial.Take().find("ready\n"), std::string::npos);
}

TEST(FirmwareInterpreter, DueDefaultStreamsUntilReset) {
  Rig r({}, false);  // the Due's configuration: streaming never polls the connection
  r.serial.connected = true;
  r.Poll();
  r.serial.Send("18\n");
  r.Poll();
  r.serial.connected = false;
  r.clock.Advance(1.0);
  r.Poll(3);
  EXPECT_EQ(r.firmware->state(), State::kStreaming);
}

TEST(FirmwareInterpreter, StreamRateIsAbout160Hz) {
  Rig r;
  r.serial.connected = true;
  r.Poll();
  r.serial.Take();
  r.serial.Send("18\n");
  r.Poll();
  const double t0 = r.clock.Now_s();
  r.Poll(160);
  const double hz = 160.0 / (r.clock.Now_s() - t0);
  EXPECT_GT(hz, 145.0);
  EXPECT_LT(hz, 170.0);
}

TEST(FirmwareInterpreter, SelfTestCommandReportsEveryChip) {
  Rig r({7});
  r.bus.chip(5)->set_bias_gauss(Eigen::Vector3d(0.348, 0.348, 0.324));
  r.serial.connected = true;
  r.Poll();
  r.serial.Take();
  r.serial.Send("19\n");
  r.Poll();
  const std::string out = r.serial.Take();
  std::vector<std::string> lines;
  for (size_t pos = 0; pos < out.size();) {
    const size_t nl = out.find('\n', pos);
    ASSERT_NE(nl, std::string::npos) << out;
    lines.push_back(out.substr(pos, nl - pos));
    pos = nl + 1;
  }
  ASSERT_EQ(lines.size(), 18u) << out;
  EXPECT_EQ(lines[0], "self-test: bias strap, gain 5 (390 LSB/Ga), pass 243..575 LSB on every axis");
  EXPECT_EQ(lines[1], "self-test sensor 0: pass x 452 y 452 z 421");
  EXPECT_EQ(lines[6], "self-test sensor 5: fail x 135 y 135 z 127");
  EXPECT_EQ(lines[8], "self-test sensor 7: absent");
  EXPECT_EQ(lines[17], "self-test done: 14 pass, 1 fail, 1 absent");
  // The board goes on measuring at its own gain afterwards.
  r.serial.Send("0\n");
  r.Poll();
  EXPECT_EQ(r.serial.Take(), "sensor 0: x 10 y -20 z 30 counts (sensor axes, 230 LSB/Ga)\n");
}

TEST(FirmwareInterpreter, AbsentChipReadsOverflow) {
  Rig r({3});
  r.serial.connected = true;
  r.Poll();
  const std::string g = r.serial.Take();
  EXPECT_NE(g.find("sensors present: 15/16 (missing: 3;"), std::string::npos) << g;
  r.serial.Send("3\n17\n");
  r.Poll(2);
  const std::string out = r.serial.Take();
  EXPECT_EQ(out.rfind("sensor 3: absent", 0), 0u) << out;
  const std::string f = out.substr(out.find("START"));
  ASSERT_EQ(f.size(), 107u);
  for (int a = 0; a < 3; ++a) {
    EXPECT_EQ(static_cast<unsigned char>(f[5 + 18 + 2 * a]), 0xF0);
    EXPECT_EQ(static_cast<unsigned char>(f[5 + 18 + 2 * a + 1]), 0x00);
  }
  EXPECT_EQ(static_cast<unsigned char>(f[5 + 24 + 1]), 50);  // sensor 4 still reads
}

}  // namespace
}  // namespace magloc::fw

namespace magloc::fw {
namespace {

// A wide-frame board: the same interpreter over 16 simulated future sensors (no noise, so the
// counts are exact) reading a field that ramps linearly in time: a window's mean is the
// field at its centre.
Eigen::Vector3d RampField(int s, double t_s) {
  return Eigen::Vector3d(1e-4 * (s + 1), -2e-4 + 3e-3 * t_s, 5e-5 * s);
}

struct WideRig {
  WideRig() : bus(&clock, [](int, double) { return Eigen::Vector3d::Zero(); }) {
    hw::SimWideOptions o;
    o.spec = sensors::FutureSensor();
    o.spec.noise_floor_T = 0.0;
    o.sample_interval_s = 100e-6;
    sensors_.reset(new hw::SimWideSensors(&clock, RampField, o));
    hal = {&bus, &bus, &clock, &serial};
    config.board.poll_interval_us = 50;
    firmware.reset(new Firmware(hal, config, sensors_.get()));
    firmware->Setup();
    serial.connected = true;
    firmware->Poll();
  }
  hw::ManualClock clock;
  hw::SimSensorBus bus;
  FakeSerial serial;
  Hal hal{};
  FirmwareConfig config;
  std::unique_ptr<hw::SimWideSensors> sensors_;
  std::unique_ptr<Firmware> firmware;
};

TEST(WideBoard, GreetsSnapshotsStreamsAndRefusesTheHmcCommands) {
  WideRig r;
  const std::string g = r.serial.Take();
  EXPECT_NE(g.find("wide frames: 228 bytes, 5000 pT/LSB, valid counts up to +-2000000"),
            std::string::npos)
      << g;
  EXPECT_EQ(g.substr(g.size() - 6), "ready\n");
  for (const char* hmc_only : {"16\n", "19\n"}) {
    r.serial.Send(hmc_only);
    r.firmware->Poll();
    EXPECT_EQ(r.serial.Take().rfind("error: command '", 0), 0u) << hmc_only;
  }
  r.serial.Send("17\n");
  r.firmware->Poll();
  const std::string f = r.serial.Take();
  ASSERT_EQ(f.size(), 228u);
  EXPECT_EQ(f.substr(0, 4), "WIDE");
  EXPECT_EQ(f.substr(222), std::string("STOP\n") + '\0');
  // Stream and decode: consecutive conversions, 1 ms windows, counts of the window's mean.
  r.serial.Send("18\n");
  for (int i = 0; i < 40; ++i) r.firmware->Poll();
  const std::string s = r.serial.Take();
  hw::FrameDecoder dec;
  std::vector<hw::RawFrame> frames;
  dec.Feed(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(),
           [&](const hw::RawFrame& x) { frames.push_back(x); });
  ASSERT_GE(frames.size(), 30u);
  EXPECT_EQ(dec.counters().faults(), 0u);
  for (std::size_t k = 1; k < frames.size(); ++k) {
    EXPECT_EQ(frames[k].sequence, frames[k - 1].sequence + 1) << "no conversion lost";
    EXPECT_EQ(frames[k].window_end_us - frames[k - 1].window_end_us, 1000u);
  }
  for (const hw::RawFrame& x : frames) {
    EXPECT_EQ(x.window_us, 1000u);
    const double centre_s = 1e-6 * (static_cast<double>(x.window_end_us) - 500.0);
    for (int sensor : {0, 7, 15}) {
      const Eigen::Vector3d b = RampField(sensor, centre_s);
      const double lsb = 5e-9;
      // Sensor axes: x, -y, -z of the board; one count for rounding.
      EXPECT_NEAR(x.counts[sensor][0], b.x() / lsb, 1.0);
      EXPECT_NEAR(x.counts[sensor][1], -b.y() / lsb, 1.0);
      EXPECT_NEAR(x.counts[sensor][2], -b.z() / lsb, 1.0);
    }
  }
}

}  // namespace
}  // namespace magloc::fw
