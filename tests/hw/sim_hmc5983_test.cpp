// The register-level HMC5983 model, driven byte by byte over its SPI side with a manual
// clock: identification, read/auto-increment bits, register order, gain and quantization,
// saturation to -4096, DRDY timing of a single measurement, the data lock, absent chips.
#include <vector>

#include <gtest/gtest.h>

#include "magloc/hw/sim_hmc5983.h"
#include "magloc_fw/hmc5983.h"
#include "magloc_fw/sensor_board.h"

namespace magloc::hw {
namespace {

constexpr double kG = 1e-4;  // tesla per gauss

struct Chip {
  explicit Chip(Eigen::Vector3d field_T)
      : field(field_T), chip(&clock, [this](double) { return field; }) {}
  std::vector<std::uint8_t> Xfer(std::vector<std::uint8_t> tx) {
    chip.Select(true);
    std::vector<std::uint8_t> rx;
    for (std::uint8_t b : tx) rx.push_back(chip.Exchange(b));
    chip.Select(false);
    return rx;
  }
  void Write(std::uint8_t reg, std::uint8_t v) { Xfer({reg, v}); }
  std::vector<std::uint8_t> ReadBurst(std::uint8_t reg, int n) {
    std::vector<std::uint8_t> tx(static_cast<std::size_t>(n) + 1, 0);
    tx[0] = static_cast<std::uint8_t>(0x80 | 0x40 | reg);
    auto rx = Xfer(tx);
    return std::vector<std::uint8_t>(rx.begin() + 1, rx.end());
  }
  // Counts in register order X, Z, Y.
  std::vector<int> Data() {
    auto d = ReadBurst(0x03, 6);
    std::vector<int> v;
    for (int k = 0; k < 3; ++k) {
      v.push_back(static_cast<std::int16_t>((d[2 * k] << 8) | d[2 * k + 1]));
    }
    return v;
  }
  std::vector<int> Measure(std::uint8_t gain_code) {
    Write(0x01, static_cast<std::uint8_t>(gain_code << 5));
    Write(0x02, 0x01);
    clock.Advance(10e-3);
    return Data();
  }
  Eigen::Vector3d field;
  ManualClock clock;
  SimHmc5983 chip;
};

TEST(SimHmc5983, IdentificationAndAutoIncrement) {
  Chip c(Eigen::Vector3d::Zero());
  EXPECT_EQ(c.ReadBurst(0x0A, 3), (std::vector<std::uint8_t>{'H', '4', '3'}));
  // Without the auto-increment bit every byte repeats the same register.
  auto rx = c.Xfer({0x80 | 0x0A, 0, 0, 0});
  EXPECT_EQ(rx[1], 'H');
  EXPECT_EQ(rx[2], 'H');
  EXPECT_EQ(rx[3], 'H');
  // Identification is read-only.
  c.Write(0x0A, 'X');
  EXPECT_EQ(c.ReadBurst(0x0A, 1)[0], 'H');
  // A written register reads back.
  c.Write(0x00, 0x70);
  EXPECT_EQ(c.ReadBurst(0x00, 1)[0], 0x70);
}

TEST(SimHmc5983, RegisterOrderGainAndRounding) {
  // 1 G on x, -0.5 G on y, 2 G on z (chip axes).
  Chip c(Eigen::Vector3d(1.0, -0.5, 2.0) * kG);
  EXPECT_EQ(c.Measure(7), (std::vector<int>{230, 460, -115}));    // X, Z, Y at 230 LSB/G
  EXPECT_EQ(c.Measure(5), (std::vector<int>{390, 780, -195}));    // 390 LSB/G
  EXPECT_EQ(c.Measure(0), (std::vector<int>{1370, -4096, -685}));  // 2 G * 1370 overflows
  // Rounding to the nearest count: 0.4 and 0.6 LSB.
  c.field = Eigen::Vector3d(0.4 / 230.0, 0.6 / 230.0, -0.6 / 230.0) * kG;
  EXPECT_EQ(c.Measure(7), (std::vector<int>{0, -1, 1}));
}

TEST(SimHmc5983, SaturationIsMinus4096) {
  Chip c(Eigen::Vector3d(2047.4 / 230.0, -2048.0 / 230.0, 9.0) * kG);
  EXPECT_EQ(c.Measure(7), (std::vector<int>{2047, -4096, -2048}));
  c.field = Eigen::Vector3d(2047.6 / 230.0, -2048.6 / 230.0, -9.0) * kG;
  EXPECT_EQ(c.Measure(7), (std::vector<int>{-4096, -4096, -4096}));
  // The overflow clears when the field comes back in range.
  c.field = Eigen::Vector3d(1.0, 1.0, 1.0) * kG;
  EXPECT_EQ(c.Measure(7), (std::vector<int>{230, 230, 230}));
}

TEST(SimHmc5983, SingleMeasurementTiming) {
  Chip c(Eigen::Vector3d(1.0, 0.0, 0.0) * kG);
  c.Write(0x01, 0xE0);
  EXPECT_TRUE(c.chip.Drdy());
  EXPECT_EQ(c.chip.measurements(), 0);
  c.Write(0x02, 0x01);
  EXPECT_FALSE(c.chip.Drdy()) << "DRDY low while measuring";
  EXPECT_EQ(c.ReadBurst(0x02, 1)[0] & 3, 1);
  c.clock.Advance(5.9e-3);
  EXPECT_FALSE(c.chip.Drdy());
  EXPECT_EQ(c.Data()[0], 0) << "data not yet written";
  c.clock.Advance(0.2e-3);
  EXPECT_TRUE(c.chip.Drdy());
  EXPECT_EQ(c.Data()[0], 230);
  EXPECT_EQ(c.ReadBurst(0x02, 1)[0] & 3, 3) << "back to idle after a single measurement";
  EXPECT_EQ(c.ReadBurst(0x09, 1)[0] & 1, 1) << "RDY";
  // Idle: no further measurements.
  c.clock.Advance(0.1);
  EXPECT_EQ(c.chip.measurements(), 1);
}

TEST(SimHmc5983, DataLockUntilAllSixRead) {
  Chip c(Eigen::Vector3d(1.0, 1.0, 1.0) * kG);
  c.Measure(7);
  c.Write(0x02, 0x01);  // next measurement
  // Read X only (locks), let the measurement complete, then read the rest.
  c.field = Eigen::Vector3d(2.0, 2.0, 2.0) * kG;
  auto first = c.ReadBurst(0x03, 2);
  EXPECT_EQ(static_cast<std::int16_t>((first[0] << 8) | first[1]), 230);
  c.clock.Advance(10e-3);
  auto rest = c.ReadBurst(0x05, 4);
  EXPECT_EQ(static_cast<std::int16_t>((rest[0] << 8) | rest[1]), 230) << "locked: same sample";
  // All six read: the lock releases and the new sample appears.
  EXPECT_EQ(c.Data()[0], 460);
}

TEST(SimHmc5983, ContinuousModeRepeats) {
  Chip c(Eigen::Vector3d(1.0, 0.0, 0.0) * kG);
  c.Write(0x00, 0x18);  // 75 Hz
  c.Write(0x02, 0x00);
  c.clock.Advance(1.0);
  c.chip.Drdy();
  EXPECT_NEAR(c.chip.measurements(), 75, 2);
}

TEST(SimSensorBus, AbsentChipFloatsHigh) {
  ManualClock clock;
  SimSensorBus bus(&clock, [](int, double) { return Eigen::Vector3d::Zero(); }, {}, {4});
  EXPECT_EQ(bus.chip(4), nullptr);
  bus.Write(fw::kCsPins[4], false);
  const std::uint8_t tx[4] = {0xCA, 0, 0, 0};
  std::uint8_t rx[4] = {};
  bus.Transfer(tx, rx, 4);
  bus.Write(fw::kCsPins[4], true);
  EXPECT_EQ(rx[1], 0xFF);
  EXPECT_TRUE(bus.Read(fw::kDrdyPins[4]));
  // A fitted chip on the same bus answers.
  bus.Write(fw::kCsPins[5], false);
  bus.Transfer(tx, rx, 4);
  bus.Write(fw::kCsPins[5], true);
  EXPECT_EQ(rx[1], 'H');
}

}  // namespace
}  // namespace magloc::hw
