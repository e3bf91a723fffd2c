// The firmware's timing budget (magloc_fw/timing_budget.h) against the portable core running on
// 16 simulated HMC5983 on a simulated clock that charges what the Due pays for each bus
// operation: the SPI bytes per frame are counted on the bus, the loop time of every command is
// measured, and the worst case is printed (with the host CPU time of the same loops).
//
// Cost model of the Due (simulated time): an SPI byte takes budget::kSpiByteNs on the wire plus
// kSpiByteSoftwareNs of SPI.transfer(); a Transfer() call adds kTransactionNs
// (beginTransaction/endTransaction, the virtual call); a digitalWrite (chip select) kGpioWriteNs,
// a digitalRead (DRDY poll) kGpioReadNs; one SerialUSB.write budget::kUsbWriteUs. The software
// costs are estimates for an 84 MHz Cortex-M3, not measurements on a Due.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <deque>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "magloc/hw/sim_hmc5983.h"
#include "magloc_fw/firmware.h"
#include "magloc_fw/timing_budget.h"

namespace magloc::fw {
namespace {

constexpr double kSpiByteSoftwareNs = 300.0;
constexpr double kTransactionNs = 1000.0;
constexpr double kGpioWriteNs = 1000.0;
constexpr double kGpioReadNs = 500.0;

// The simulated chips' bus, charging the Due's cost of every operation to the clock.
class DueCostBus final : public SpiBus, public Gpio {
 public:
  DueCostBus(hw::ManualClock* clock, hw::SimSensorBus* bus) : clock_(clock), bus_(bus) {}
  void Transfer(const uint8_t* tx, uint8_t* rx, size_t n) override {
    clock_->Advance(1e-9 * (kTransactionNs +
                            static_cast<double>(n) * (budget::kSpiByteNs + kSpiByteSoftwareNs)));
    bus_->Transfer(tx, rx, n);
  }
  void SetMode(uint8_t pin, PinMode mode) override { bus_->SetMode(pin, mode); }
  void Write(uint8_t pin, bool high) override {
    clock_->Advance(1e-9 * kGpioWriteNs);
    bus_->Write(pin, high);
  }
  bool Read(uint8_t pin) override {
    clock_->Advance(1e-9 * kGpioReadNs);
    return bus_->Read(pin);
  }

 private:
  hw::ManualClock* clock_;
  hw::SimSensorBus* bus_;
};

class UsbSerial final : public SerialPort {
 public:
  explicit UsbSerial(hw::ManualClock* clock) : clock_(clock) {}
  bool Connected() override { return true; }
  int ReadByte() override {
    if (in.empty()) return -1;
    const int b = static_cast<unsigned char>(in.front());
    in.pop_front();
    return b;
  }
  size_t Write(const uint8_t* data, size_t n) override {
    clock_->Advance(1e-6 * budget::kUsbWriteUs);
    out.append(reinterpret_cast<const char*>(data), n);
    ++writes;
    return n;
  }
  void Send(const std::string& s) { in.insert(in.end(), s.begin(), s.end()); }
  std::deque<char> in;
  std::string out;
  int writes = 0;

 private:
  hw::ManualClock* clock_;
};

Eigen::Vector3d ChipField(int s) {
  return Eigen::Vector3d(0.2 + 0.01 * s, -0.1, 0.4) * 1e-4;  // a few tenths of a gauss
}

struct DueOnSimulatedChips {
  DueOnSimulatedChips()
      : bus(&clock, [](int s, double) { return ChipField(s); }), cost(&clock, &bus),
        serial(&clock) {
    // The sketch's configuration (magloc_due.ino): busy-poll DRDY, self-test at power-up, no
    // connection checks while streaming.
    config.board.poll_interval_us = 0;
    config.board.self_test = true;
    config.check_connection_while_streaming = false;
    hal = {&cost, &cost, &clock, &serial};
    firmware.reset(new Firmware(hal, config));
  }
  hw::ManualClock clock;
  hw::SimSensorBus bus;
  DueCostBus cost;
  UsbSerial serial;
  FirmwareConfig config;
  Hal hal{};
  std::unique_ptr<Firmware> firmware;
};

struct LoopTimes {
  double worst_sim_us = 0.0;
  double total_sim_us = 0.0;
  double worst_host_us = 0.0;
  int loops = 0;
  void Add(double sim_us, double host_us) {
    worst_sim_us = std::max(worst_sim_us, sim_us);
    worst_host_us = std::max(worst_host_us, host_us);
    total_sim_us += sim_us;
    ++loops;
  }
};

// One loop() (Firmware::Poll), timed on the simulated clock and on the host CPU.
void TimedPoll(DueOnSimulatedChips* due, LoopTimes* times) {
  const double t0 = due->clock.Now_s();
  const auto h0 = std::chrono::steady_clock::now();
  due->firmware->Poll();
  const auto h1 = std::chrono::steady_clock::now();
  times->Add(1e6 * (due->clock.Now_s() - t0),
             std::chrono::duration<double, std::micro>(h1 - h0).count());
}

TEST(FirmwareTimingBudget, NumbersAreConsistent) {
  EXPECT_EQ(budget::kSpiDivider, 11u);
  EXPECT_EQ(budget::kSpiClockHz, 7636363u);
  EXPECT_EQ(budget::kSpiByteNs, 1428u);  // (8 x 11 + 32) / 84 MHz
  EXPECT_EQ(budget::kBytesPerFrame, 144u);
  EXPECT_EQ(budget::kSpiWireUsPerFrame, 205u);
  EXPECT_EQ(budget::kFramePeriodUs, 6250u);
  EXPECT_EQ(budget::kUsbBytesPerSecond, 17120u);
}

TEST(FirmwareTimingBudget, StreamingLoopOnSimulatedChips) {
  DueOnSimulatedChips due;
  const double s0 = due.clock.Now_s();
  due.firmware->Setup();
  const double setup_ms = 1e3 * (due.clock.Now_s() - s0);
  due.firmware->Poll();  // greeting
  due.serial.out.clear();

  struct Case {
    const char* name;
    std::string command;
    int polls;
  };
  const std::vector<Case> cases = {
      {"0..15 read one sensor", "", 16},
      {"16 timing test", "16\n", 1},
      {"17 snapshot", "17\n", 1},
      {"19 self-test", "19\n", 1},
  };
  std::vector<std::pair<std::string, LoopTimes>> report;
  for (const Case& c : cases) {
    LoopTimes t;
    for (int k = 0; k < c.polls; ++k) {
      due.serial.Send(c.command.empty() ? std::to_string(k) + "\n" : c.command);
      TimedPoll(&due, &t);
    }
    report.emplace_back(c.name, t);
  }

  // 18: stream; the first frames settle the pipeline, then 200 frames are timed.
  due.serial.Send("18\n");
  for (int k = 0; k < 5; ++k) due.firmware->Poll();
  due.serial.out.clear();
  due.serial.writes = 0;
  const uint64_t bytes0 = due.bus.spi_bytes();
  const int kFrames = 200;
  LoopTimes stream;
  for (int k = 0; k < kFrames; ++k) TimedPoll(&due, &stream);
  report.emplace_back("18 stream, one frame", stream);

  // Bytes per frame on the SPI bus and on USB: exactly the budget's.
  EXPECT_EQ((due.bus.spi_bytes() - bytes0) / kFrames, budget::kBytesPerFrame);
  EXPECT_EQ((due.bus.spi_bytes() - bytes0) % kFrames, 0u);
  EXPECT_EQ(due.serial.out.size(), static_cast<size_t>(kFrames) * kFrameBytes);
  EXPECT_EQ(due.serial.writes, kFrames) << "one SerialUSB.write per frame";
  EXPECT_EQ(due.firmware->board().ready_timeouts(), 0u);

  const double mean_us = stream.total_sim_us / stream.loops;
  std::printf("firmware timing budget: SPI %u Hz (84 MHz / %u), %u ns per byte, %u bytes and %u "
              "transactions per frame = %u us on the wire; frame period at %u Hz = %u us; "
              "USB %u B/s of ~%u B/s\n",
              budget::kSpiClockHz, budget::kSpiDivider, budget::kSpiByteNs,
              budget::kBytesPerFrame, budget::kTransactionsPerFrame, budget::kSpiWireUsPerFrame,
              budget::kFrameRateHz, budget::kFramePeriodUs, budget::kUsbBytesPerSecond,
              budget::kUsbCdcBytesPerSecond);
  std::printf("setup() (identify, configure, self-test of 16 chips): %.1f ms simulated Due time\n",
              setup_ms);
  std::printf("%-24s %14s %14s %14s\n", "loop() doing", "worst Due us", "mean Due us",
              "worst host us");
  for (const auto& [name, t] : report) {
    std::printf("%-24s %14.1f %14.1f %14.1f\n", name.c_str(), t.worst_sim_us,
                t.total_sim_us / t.loops, t.worst_host_us);
  }
  std::printf("stream: %.1f Hz (worst loop %.1f us against the %u us period)\n", 1e6 / mean_us,
              stream.worst_sim_us, budget::kFramePeriodUs);

  // The streamed loop is the conversion plus the read-out of 16 chips: it must stay within 5 %
  // of the 160 Hz period and cannot be shorter than the chip's conversion.
  EXPECT_GE(stream.worst_sim_us, budget::kConversionUs);
  EXPECT_LE(stream.worst_sim_us, 1.05 * budget::kFramePeriodUs);
  EXPECT_GE(1e6 / mean_us, 152.0);
}

}  // namespace
}  // namespace magloc::fw
