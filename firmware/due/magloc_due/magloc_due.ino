// magloc sensor-array firmware for the Arduino Due (native USB port), thesis section 3.6.1.
//
// A thin shell: it only adapts the Due's SPI, pins, clock and SerialUSB to the interfaces of
// the portable core (library MaglocCore, firmware/MaglocCore), which holds the HMC5983
// driver, the 16-chip single-read sequencing (Table 3-3 pins), the command interpreter
// (0..15, 16, 17, 18) and the 107-byte frame builder. Build and flash: firmware/README.md.
#include <SPI.h>

#include <magloc_fw/firmware.h>
#include <magloc_fw/timing_budget.h>

namespace {

namespace budget = magloc::fw::budget;
// The timing budget (magloc_fw/timing_budget.h, firmware/README.md) assumes this clock tree.
static_assert(F_CPU == budget::kCpuHz, "the budget assumes the Due's 84 MHz master clock");
static_assert(F_CPU / (budget::kSpiRequestedHz + 1) + 1 == budget::kSpiDivider,
              "the SAM SPI library's divider for the HMC5983 clock changed");

// HMC5983: SPI mode 3, MSB first, up to 8 MHz (7.64 MHz after the SAM's divider).
const SPISettings kHmc5983Spi(budget::kSpiRequestedHz, MSBFIRST, SPI_MODE3);

class DueSpi : public magloc::fw::SpiBus {
 public:
  void Transfer(const uint8_t* tx, uint8_t* rx, size_t n) override {
    SPI.beginTransaction(kHmc5983Spi);
    for (size_t i = 0; i < n; ++i) {
      const uint8_t b = SPI.transfer(tx[i]);
      if (rx) rx[i] = b;
    }
    SPI.endTransaction();
  }
};

class DueGpio : public magloc::fw::Gpio {
 public:
  void SetMode(uint8_t pin, magloc::fw::PinMode mode) override {
    pinMode(pin, mode == magloc::fw::PinMode::kOutput ? OUTPUT : INPUT_PULLUP);
  }
  void Write(uint8_t pin, bool high) override { digitalWrite(pin, high ? HIGH : LOW); }
  bool Read(uint8_t pin) override { return digitalRead(pin) == HIGH; }
};

class DueClock : public magloc::fw::Clock {
 public:
  uint32_t Micros() override { return micros(); }
  void DelayMicros(uint32_t us) override {
    if (us > 0) delayMicroseconds(us);
  }
};

class DueSerial : public magloc::fw::SerialPort {
 public:
  // SerialUSB's operator bool is true while the host holds DTR (port open). It costs 10 ms
  // in the SAM core, so the firmware polls it only every 100 ms and not while streaming.
  bool Connected() override { return static_cast<bool>(SerialUSB); }
  int ReadByte() override { return SerialUSB.available() > 0 ? SerialUSB.read() : -1; }
  size_t Write(const uint8_t* data, size_t n) override { return SerialUSB.write(data, n); }
};

DueSpi g_spi;
DueGpio g_gpio;
DueClock g_clock;
DueSerial g_serial;

magloc::fw::FirmwareConfig MakeConfig() {
  magloc::fw::FirmwareConfig c;
  c.board.gain_code = magloc::fw::kDefaultGainCode;  // +-8.1 G, 230 LSB/G
  c.board.poll_interval_us = 0;                      // busy-poll DRDY
  c.board.self_test = true;                          // bias strap at power-up
  c.check_connection_while_streaming = false;        // as the thesis: stream until reset
  return c;
}

magloc::fw::Hal g_hal = {&g_spi, &g_gpio, &g_clock, &g_serial};
magloc::fw::Firmware g_firmware(g_hal, MakeConfig());

}  // namespace

void setup() {
  SerialUSB.begin(115200);  // the rate is ignored on the native port
  SPI.begin();
  g_firmware.Setup();
}

void loop() { g_firmware.Poll(); }
