// Hardware abstraction of the magloc sensor-array firmware: the four things the portable core
// needs from a board. The Arduino Due sketch implements them over SPI.h, digitalRead/Write,
// micros() and SerialUSB; the host build implements them over simulated HMC5983 chips and a pty.
//
// C++11 and freestanding-friendly on purpose (the Arduino SAM toolchain is gcc 4.8, gnu++11):
// no exceptions, no RTTI, no heap, no standard library beyond <stdint.h>/<stddef.h>.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace magloc {
namespace fw {

enum class PinMode : uint8_t { kOutput = 0, kInputPullup = 1 };

/// One SPI bus, mode 3 (CPOL 1, CPHA 1), MSB first, up to 8 MHz. Chip select is a GPIO that
/// the caller drives around Transfer().
class SpiBus {
 public:
  virtual ~SpiBus() = default;
  /// Full-duplex transfer of `n` bytes: tx[i] is clocked out while rx[i] is clocked in.
  /// `rx` may be null (the bytes read are dropped).
  virtual void Transfer(const uint8_t* tx, uint8_t* rx, size_t n) = 0;
};

/// Digital pins by Arduino pin number.
class Gpio {
 public:
  virtual ~Gpio() = default;
  virtual void SetMode(uint8_t pin, PinMode mode) = 0;
  virtual void Write(uint8_t pin, bool high) = 0;
  virtual bool Read(uint8_t pin) = 0;
};

/// Microsecond clock. Micros() wraps at 2^32 (71 minutes): compare differences only.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual uint32_t Micros() = 0;
  virtual void DelayMicros(uint32_t us) = 0;
};

/// The USB serial link to the PC (SerialUSB on the Due's native port, a pty on the host).
class SerialPort {
 public:
  virtual ~SerialPort() = default;
  /// True while a host has the port open (DTR asserted on the Due).
  virtual bool Connected() = 0;
  /// Next received byte, or -1 when none is waiting.
  virtual int ReadByte() = 0;
  /// Writes up to `n` bytes; returns how many were accepted.
  virtual size_t Write(const uint8_t* data, size_t n) = 0;
};

/// Everything the firmware talks to. Pointers are borrowed and must outlive the firmware.
struct Hal {
  SpiBus* spi;
  Gpio* gpio;
  Clock* clock;
  SerialPort* serial;
};

}  // namespace fw
}  // namespace magloc
