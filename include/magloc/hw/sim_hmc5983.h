// A register-level model of the HMC5983 on the firmware's abstract SPI/GPIO, and the simulated
// 16-chip bus of the thesis board (Table 3-3 pins). With the portable firmware core on top it
// is the *virtual board*.
//
// The chip model: registers CRA, CRB, MR, six data registers (X, Z, Y, MSB first), SR, the
// identification "H43", temperature; SPI first byte = address | 0x80 (read) | 0x40
// (auto-increment). Writing MR = single starts a measurement that completes `latency_s` later
// (6 ms by default): the field is sampled then,
// scaled by the gain of CRB, rounded to counts, and an axis outside -2048..2047 reads -4096;
// with a bias selected in CRA the data are the bias strap's response alone (the self-test).
// DRDY follows the thesis's description (low from the trigger until the data are written,
// high otherwise). Continuous mode repeats measurements at the CRA output rate. Data
// registers are locked from the first data read until all six are read (the datasheet's LOCK).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "magloc_fw/hal.h"

namespace magloc::hw {

/// A clock that the simulated chips and the firmware core share.
class SimClock : public fw::Clock {
 public:
  /// Seconds since the clock's start (double: no wrap).
  virtual double Now_s() = 0;
  std::uint32_t Micros() override;
};

/// Wall time (std::chrono::steady_clock); DelayMicros sleeps.
class RealTimeClock final : public SimClock {
 public:
  RealTimeClock();
  double Now_s() override;
  void DelayMicros(std::uint32_t us) override;

 private:
  std::int64_t start_ns_;
};

/// Simulated time that advances only in DelayMicros (and by `spi_byte_s` per SPI byte when
/// the bus is given one): deterministic and instantaneous, for unit tests.
class ManualClock final : public SimClock {
 public:
  double Now_s() override { return now_s_; }
  void DelayMicros(std::uint32_t us) override { now_s_ += 1e-6 * us; }
  void Advance(double dt_s) { now_s_ += dt_s; }

 private:
  double now_s_ = 0.0;
};

/// Field seen by one chip, in tesla, on the *chip's own* axes, at time t_s.
using ChipFieldFn = std::function<Eigen::Vector3d(double t_s)>;

struct SimChipOptions {
  double latency_s = 6.0e-3;  ///< Trigger to data ready (datasheet: 6 ms single measurement).
  /// Bias-strap field (gauss) of positive bias (negated for negative), chip axes. With a bias
  /// selected the chip reports the strap's response alone (biased minus unbiased acquisition).
  Eigen::Vector3d bias_gauss{1.16, 1.16, 1.08};
};

class SimHmc5983 {
 public:
  SimHmc5983(SimClock* clock, ChipFieldFn field, SimChipOptions options = {});

  // SPI side.
  void Select(bool selected);
  std::uint8_t Exchange(std::uint8_t mosi);
  // Pin side.
  bool Drdy();

  std::uint8_t reg(std::uint8_t address) const { return regs_[address & 0x3F]; }
  /// Changes the bias-strap field (a weak or broken strap fails the self-test).
  void set_bias_gauss(const Eigen::Vector3d& bias_gauss) { options_.bias_gauss = bias_gauss; }
  int measurements() const { return measurements_; }
  /// The counts the last completed measurement wrote (chip axes X, Y, Z), for tests.
  const std::array<std::int16_t, 3>& last_counts() const { return last_counts_; }

 private:
  void Update();
  void Complete(double t_s);
  void WriteRegister(std::uint8_t address, std::uint8_t value);
  void StartMeasurement(double t_s);
  void LatchPending();

  SimClock* clock_;
  ChipFieldFn field_;
  SimChipOptions options_;
  std::array<std::uint8_t, 64> regs_{};
  bool selected_ = false;
  int byte_index_ = 0;
  bool reading_ = false;
  bool auto_increment_ = false;
  std::uint8_t pointer_ = 0;
  bool measuring_ = false;
  double done_at_s_ = 0.0;
  double next_continuous_s_ = 0.0;
  bool locked_ = false;
  std::uint8_t read_mask_ = 0;
  bool pending_ = false;
  std::array<std::uint8_t, 6> pending_data_{};
  std::array<std::int16_t, 3> last_counts_{};
  int measurements_ = 0;
};

/// The board's SPI bus and GPIO with 16 simulated chips on the pins of Table 3-3. A chip
/// listed in `absent` is not fitted: its MISO floats high (0xFF) and its DRDY is pulled up.
class SimSensorBus final : public fw::SpiBus, public fw::Gpio {
 public:
  /// `field(sensor, t_s)`: the field (T) on chip `sensor`'s own axes.
  SimSensorBus(SimClock* clock, std::function<Eigen::Vector3d(int, double)> chip_field,
               SimChipOptions options = {}, std::vector<int> absent = {});

  void Transfer(const std::uint8_t* tx, std::uint8_t* rx, std::size_t n) override;
  void SetMode(std::uint8_t pin, fw::PinMode mode) override;
  void Write(std::uint8_t pin, bool high) override;
  bool Read(std::uint8_t pin) override;

  SimHmc5983* chip(int i) { return chips_[static_cast<std::size_t>(i)].get(); }
  std::uint64_t spi_bytes() const { return spi_bytes_; }

 private:
  std::vector<std::unique_ptr<SimHmc5983>> chips_;  // nullptr = absent
  std::array<int, 256> cs_owner_{};
  std::array<int, 256> drdy_owner_{};
  std::uint64_t spi_bytes_ = 0;
};

/// Sensor-frame axes of a chip on the thesis board (eq. 3-3): board = (x, -y, -z) of sensor,
/// so a chip sees (Bx, -By, -Bz) of the board-frame field.
inline Eigen::Vector3d BoardToChip(const Eigen::Vector3d& b_board) {
  return {b_board.x(), -b_board.y(), -b_board.z()};
}

}  // namespace magloc::hw
