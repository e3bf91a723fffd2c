#include "magloc_fw/hmc5983.h"

namespace magloc {
namespace fw {

namespace {
const uint16_t kGainTable[8] = {1370, 1090, 820, 660, 440, 390, 330, 230};

int16_t FromBytes(uint8_t msb, uint8_t lsb) {
  return static_cast<int16_t>(static_cast<uint16_t>((static_cast<uint16_t>(msb) << 8) | lsb));
}
}  // namespace

uint16_t GainLsbPerGauss(uint8_t gain_code) { return kGainTable[gain_code & kGainCodeMax]; }

void SelfTestLimits(uint8_t gain_code, int16_t* min_count, int16_t* max_count) {
  const uint32_t g = GainLsbPerGauss(gain_code);
  const uint32_t g5 = GainLsbPerGauss(kSelfTestGainCode);
  *min_count = static_cast<int16_t>((static_cast<uint32_t>(kSelfTestMinCount) * g + g5 / 2) / g5);
  *max_count = static_cast<int16_t>((static_cast<uint32_t>(kSelfTestMaxCount) * g + g5 / 2) / g5);
}

Hmc5983::Hmc5983(SpiBus* spi, Gpio* gpio, uint8_t cs_pin, uint8_t drdy_pin)
    : spi_(spi), gpio_(gpio), cs_pin_(cs_pin), drdy_pin_(drdy_pin) {}

void Hmc5983::Begin() {
  gpio_->SetMode(cs_pin_, PinMode::kOutput);
  gpio_->Write(cs_pin_, true);
  gpio_->SetMode(drdy_pin_, PinMode::kInputPullup);
}

uint8_t Hmc5983::ReadRegister(Register reg) {
  uint8_t v = 0;
  ReadRegisters(reg, &v, 1);
  return v;
}

void Hmc5983::ReadRegisters(Register first, uint8_t* out, uint8_t n) {
  if (n > 8) n = 8;
  uint8_t tx[9] = {0};
  uint8_t rx[9] = {0};
  tx[0] = static_cast<uint8_t>((static_cast<uint8_t>(first) & kSpiAddressMask) | kSpiReadBit |
                               (n > 1 ? kSpiAutoIncrementBit : 0));
  gpio_->Write(cs_pin_, false);
  spi_->Transfer(tx, rx, static_cast<size_t>(n) + 1);
  gpio_->Write(cs_pin_, true);
  for (uint8_t i = 0; i < n; ++i) out[i] = rx[i + 1];
}

void Hmc5983::WriteRegister(Register reg, uint8_t value) {
  const uint8_t tx[2] = {static_cast<uint8_t>(static_cast<uint8_t>(reg) & kSpiAddressMask), value};
  gpio_->Write(cs_pin_, false);
  spi_->Transfer(tx, nullptr, 2);
  gpio_->Write(cs_pin_, true);
}

bool Hmc5983::Identify() {
  uint8_t id[3] = {0, 0, 0};
  ReadRegisters(Register::kIdentA, id, 3);
  return id[0] == 'H' && id[1] == '4' && id[2] == '3';
}

void Hmc5983::Configure(uint8_t config_a, uint8_t gain_code) {
  config_a_ = config_a;
  gain_code_ = static_cast<uint8_t>(gain_code & kGainCodeMax);
  WriteRegister(Register::kConfigA, config_a_);
  WriteRegister(Register::kConfigB, static_cast<uint8_t>(gain_code_ << kCrbGainShift));
  WriteRegister(Register::kMode, kModeIdle);
}

bool Hmc5983::VerifyConfiguration() {
  uint8_t r[2] = {0, 0};
  ReadRegisters(Register::kConfigA, r, 2);
  return r[0] == config_a_ && r[1] == static_cast<uint8_t>(gain_code_ << kCrbGainShift);
}

void Hmc5983::TriggerSingle() { WriteRegister(Register::kMode, kModeSingle); }

bool Hmc5983::DrdyHigh() { return gpio_->Read(drdy_pin_); }

void Hmc5983::ReadCounts(int16_t xyz[3]) {
  uint8_t d[6] = {0, 0, 0, 0, 0, 0};
  ReadRegisters(Register::kDataOutXMsb, d, 6);
  xyz[0] = FromBytes(d[0], d[1]);  // X
  xyz[1] = FromBytes(d[4], d[5]);  // Y (registers 7, 8)
  xyz[2] = FromBytes(d[2], d[3]);  // Z (registers 5, 6)
}

bool Hmc5983::MeasureBlocking(Clock* clock, uint32_t timeout_us, int16_t xyz[3]) {
  TriggerSingle();
  const uint32_t t0 = clock->Micros();
  bool seen_low = false;
  bool ok = false;
  for (;;) {
    const bool high = DrdyHigh();
    if (!high) seen_low = true;
    if (seen_low && high) {
      ok = true;
      break;
    }
    if (static_cast<uint32_t>(clock->Micros() - t0) > timeout_us) break;
    clock->DelayMicros(50);
  }
  ReadCounts(xyz);
  return ok;
}

SelfTestResult Hmc5983::SelfTest(Clock* clock, uint32_t timeout_us) {
  SelfTestResult result;
  result.ran = true;
  const uint8_t saved_a = config_a_;
  const uint8_t saved_gain = gain_code_;
  int16_t lo = 0;
  int16_t hi = 0;
  SelfTestLimits(kSelfTestGainCode, &lo, &hi);
  // Positive bias; the data registers then hold the strap's response itself. The first
  // measurement after a gain change still uses the old gain and is discarded.
  WriteRegister(Register::kConfigA, kCraAverage8 | kCraRate15Hz | kCraBiasPositive);
  WriteRegister(Register::kConfigB, static_cast<uint8_t>(kSelfTestGainCode << kCrbGainShift));
  bool ok = MeasureBlocking(clock, timeout_us, result.response);
  ok = MeasureBlocking(clock, timeout_us, result.response) && ok;
  bool in_window = true;
  for (int a = 0; a < 3; ++a) {
    const int16_t r = result.response[a];
    if (!IsValidCount(r) || r < lo || r > hi) in_window = false;
  }
  result.timed_out = !ok;
  result.passed = ok && in_window;
  Configure(saved_a, saved_gain);
  return result;
}

}  // namespace fw
}  // namespace magloc
