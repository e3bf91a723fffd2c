// Byte transports between the PC and the sensor-array board: POSIX serial (termios raw mode on
// /dev/ttyACM*, ptys, the virtual board's link) and libusb (the Arduino Due's native USB port
// as a CDC-ACM device: bulk endpoints of its data interface, the kernel's cdc_acm driver
// detached while we hold it and reattached on Close()).
//
// Contract: Read() and Write() never block longer than asked and never throw; a lost device
// (EIO, EOF, hang-up, unplug) is reported as kLost with a reason, after which the transport is
// closed and may be opened again.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace magloc::hw {

enum class IoStatus { kOk, kTimeout, kLost };

class Transport {
 public:
  virtual ~Transport() = default;
  /// Opens the device. On failure returns false with a one-line reason in `error`.
  virtual bool Open(std::string* error) = 0;
  virtual void Close() = 0;
  virtual bool is_open() const = 0;
  /// Reads up to `capacity` bytes, waiting up to `timeout_s` for the first. `*n` = bytes read.
  virtual IoStatus Read(std::uint8_t* buffer, std::size_t capacity, double timeout_s,
                        std::size_t* n, std::string* error) = 0;
  /// Writes all of `data` within `timeout_s`.
  virtual IoStatus Write(const std::uint8_t* data, std::size_t n, double timeout_s,
                         std::string* error) = 0;
  /// "serial /tmp/due", "usb 1.7 (2341:003e)".
  virtual std::string Describe() const = 0;
};

/// A tty or pty at `path` in raw mode (8N1, no flow control, no echo), DTR/RTS raised.
std::unique_ptr<Transport> MakeSerialTransport(const std::string& path);

/// Arduino Due native USB port (VID 0x2341, PID 0x003e) over libusb. `bus`/`address` < 0 take
/// the first Due found.
std::unique_ptr<Transport> MakeUsbTransport(int bus = -1, int address = -1);
constexpr std::uint16_t kDueVendorId = 0x2341;
constexpr std::uint16_t kDueNativeProductId = 0x003e;

/// Parses "serial:PATH", "usb", "usb:BUS.ADDR" into a transport. Returns nullptr and sets
/// `error` for anything else (the caller handles "sim" itself).
std::unique_ptr<Transport> MakeTransport(const std::string& source, std::string* error);

}  // namespace magloc::hw
