// Honeywell HMC5983 three-axis magnetometer over 4-wire SPI (datasheet "3-Axis Digital Compass
// IC HMC5983", and thesis section 3.6.1).
//
// SPI framing: the first byte of a transaction is the register address (bits 5:0) with bit 7
// set for a read and bit 6 set to auto-increment the address over the following bytes; the
// rest of the transaction are data bytes (written, or clocked out by the chip for a read).
// Data registers hold 12-bit two's-complement values in 16 bits, in the chip's order
// X MSB, X LSB, Z MSB, Z LSB, Y MSB, Y LSB; a value of -4096 flags an ADC overflow on that axis
// (the thesis text says "4096"; the datasheet and PX4/ArduPilot use -4096).
//
// The driver separates bus access (ReadRegisters/WriteRegister, CS handling) from device logic
// (Identify, Configure, TriggerSingle, ReadCounts, SelfTest).
#pragma once

#include <stdint.h>

#include "magloc_fw/hal.h"

namespace magloc {
namespace fw {

/// Register map (datasheet names).
enum class Register : uint8_t {
  kConfigA = 0x00,       ///< CRA: TS(7) MA1:0(6:5) DO2:0(4:2) MS1:0(1:0)
  kConfigB = 0x01,       ///< CRB: GN2:0(7:5), bits 4:0 must be 0
  kMode = 0x02,          ///< MR: HS(7) LP(5) SIM(2) MD1:0(1:0)
  kDataOutXMsb = 0x03,
  kDataOutXLsb = 0x04,
  kDataOutZMsb = 0x05,
  kDataOutZLsb = 0x06,
  kDataOutYMsb = 0x07,
  kDataOutYLsb = 0x08,
  kStatus = 0x09,        ///< SR: DOW(4) LOCK(1) RDY(0)
  kIdentA = 0x0A,        ///< 'H'
  kIdentB = 0x0B,        ///< '4'
  kIdentC = 0x0C,        ///< '3'
  kTemperatureMsb = 0x31,
  kTemperatureLsb = 0x32,
};

constexpr uint8_t kSpiReadBit = 0x80;
constexpr uint8_t kSpiAutoIncrementBit = 0x40;
constexpr uint8_t kSpiAddressMask = 0x3F;

// Configuration register A.
constexpr uint8_t kCraTemperatureCompensation = 0x80;
constexpr uint8_t kCraAverage1 = 0x00;
constexpr uint8_t kCraAverage8 = 0x60;
constexpr uint8_t kCraRate15Hz = 0x10;   ///< DO = 100
constexpr uint8_t kCraRate220Hz = 0x1C;  ///< DO = 111 (continuous mode only)
constexpr uint8_t kCraBiasMask = 0x03;
constexpr uint8_t kCraBiasNormal = 0x00;
constexpr uint8_t kCraBiasPositive = 0x01;
constexpr uint8_t kCraBiasNegative = 0x02;

// Configuration register B: gain code in bits 7:5.
constexpr uint8_t kCrbGainShift = 5;
constexpr uint8_t kGainCodeMax = 7;
/// Gain code 7: +-8.1 Ga, 230 LSB/Ga (the thesis board's setting).
constexpr uint8_t kDefaultGainCode = 7;

// Mode register.
constexpr uint8_t kModeMask = 0x03;
constexpr uint8_t kModeContinuous = 0x00;
constexpr uint8_t kModeSingle = 0x01;
constexpr uint8_t kModeIdle = 0x03;  ///< 10 and 11 are both idle; the chip reports 11.

// Status register.
constexpr uint8_t kStatusDataOverwritten = 0x10;
constexpr uint8_t kStatusLock = 0x02;
constexpr uint8_t kStatusReady = 0x01;

// Output range.
constexpr int16_t kOverflowCode = -4096;
constexpr int16_t kMinValidCount = -2048;
constexpr int16_t kMaxValidCount = 2047;

// Self-test (datasheet "Self Test Operation"): with CRA's measurement bits at positive bias the
// chip makes two acquisitions per measurement, the second with its offset strap driven (~1.16 Ga
// on X and Y, 1.08 Ga on Z), and puts their difference in the data registers. The datasheet's
// pass window, specified at gain 5 (390 LSB/Ga), is 243..575 LSB on every axis (nominal
// 452/452/421); the window scales with the gain, so the test runs at gain 5.
constexpr uint8_t kSelfTestGainCode = 5;
constexpr int16_t kSelfTestMinCount = 243;
constexpr int16_t kSelfTestMaxCount = 575;

/// Sensitivity (LSB per gauss) of gain code 0..7: 1370 1090 820 660 440 390 330 230.
uint16_t GainLsbPerGauss(uint8_t gain_code);

/// The self-test pass window at gain code 0..7: the gain-5 window 243..575 LSB scaled by the
/// gain's sensitivity (equal to it at gain 5).
void SelfTestLimits(uint8_t gain_code, int16_t* min_count, int16_t* max_count);

/// True for a value the chip can report as a reading (-2048..2047); -4096 and anything else
/// outside that range is an overflow or a bus error, never a reading.
inline bool IsValidCount(int16_t v) { return v >= kMinValidCount && v <= kMaxValidCount; }

struct SelfTestResult {
  bool ran = false;
  bool passed = false;
  bool timed_out = false;           ///< A measurement's DRDY never toggled.
  int16_t response[3] = {0, 0, 0};  ///< Bias-strap response (counts), sensor axes x, y, z.
};

class Hmc5983 {
 public:
  Hmc5983() = default;
  Hmc5983(SpiBus* spi, Gpio* gpio, uint8_t cs_pin, uint8_t drdy_pin);

  /// Sets pin modes and deasserts chip select.
  void Begin();

  // Bus access.
  uint8_t ReadRegister(Register reg);
  /// Reads `n` (<= 8) consecutive registers starting at `first` in one auto-increment burst.
  void ReadRegisters(Register first, uint8_t* out, uint8_t n);
  void WriteRegister(Register reg, uint8_t value);

  // Device logic.
  /// Reads the identification registers and checks them against "H43".
  bool Identify();
  /// Writes CRA and CRB (gain code 0..7) and puts the chip in idle mode.
  void Configure(uint8_t config_a, uint8_t gain_code);
  /// Re-reads CRA and CRB and compares them with what Configure() wrote (catches a chip that
  /// was power-cycled or a corrupted bus).
  bool VerifyConfiguration();
  /// Starts one measurement (mode register := single). The chip measures, updates its data
  /// registers, raises DRDY, and returns to idle.
  void TriggerSingle();
  /// Level of the chip's DRDY pin.
  bool DrdyHigh();
  /// Reads the six data registers in one burst and reorders them from the chip's X, Z, Y to
  /// sensor axes x, y, z.
  void ReadCounts(int16_t xyz[3]);
  /// Bias-strap self-test: positive-bias measurements at gain 5, 8-sample average (the first,
  /// still at the previous gain, discarded); passes when every axis's response lies in
  /// SelfTestLimits(kSelfTestGainCode). Restores the configuration afterwards.
  SelfTestResult SelfTest(Clock* clock, uint32_t timeout_us);
  /// Triggers one measurement and waits for DRDY to toggle; false on timeout.
  bool MeasureBlocking(Clock* clock, uint32_t timeout_us, int16_t xyz[3]);

  uint8_t cs_pin() const { return cs_pin_; }
  uint8_t drdy_pin() const { return drdy_pin_; }
  uint8_t gain_code() const { return gain_code_; }

 private:
  SpiBus* spi_ = nullptr;
  Gpio* gpio_ = nullptr;
  uint8_t cs_pin_ = 0;
  uint8_t drdy_pin_ = 0;
  uint8_t config_a_ = kCraAverage1 | kCraRate220Hz;
  uint8_t gain_code_ = kDefaultGainCode;
};

}  // namespace fw
}  // namespace magloc
