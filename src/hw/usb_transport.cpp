// libusb transport for the Arduino Due's native USB port (a CDC-ACM device).
//
// Open: find VID 0x2341 PID 0x003e (optionally at BUS.ADDR), find the CDC communication
// interface (class 0x02) and the data interface (class 0x0A) with its bulk IN/OUT endpoints,
// detach the kernel's cdc_acm driver from both where it is bound (remembering which, to
// reattach on Close), claim both, send SET_LINE_CODING (115200 8N1) and
// SET_CONTROL_LINE_STATE (DTR | RTS: the Due's SerialUSB reports "connected" on DTR).
// Close: drop DTR, release, reattach the kernel driver, close.
#include <libusb-1.0/libusb.h>

#include <cmath>
#include <cstring>
#include <string>

#include "magloc/hw/transport.h"

namespace magloc::hw {

namespace {

constexpr std::uint8_t kCdcCommClass = 0x02;
constexpr std::uint8_t kCdcDataClass = 0x0A;
constexpr std::uint8_t kSetLineCoding = 0x20;
constexpr std::uint8_t kSetControlLineState = 0x22;
constexpr std::uint8_t kClassInterfaceOut = 0x21;  // host-to-device, class, interface
constexpr std::uint16_t kDtrRts = 0x03;

unsigned TimeoutMs(double timeout_s) {
  if (timeout_s <= 0.0) return 1;  // 0 means "forever" to libusb
  return static_cast<unsigned>(std::ceil(timeout_s * 1e3));
}

std::string UsbError(int code) { return libusb_error_name(code); }

bool IsLoss(int code) {
  return code == LIBUSB_ERROR_NO_DEVICE || code == LIBUSB_ERROR_IO ||
         code == LIBUSB_ERROR_PIPE || code == LIBUSB_ERROR_OVERFLOW ||
         code == LIBUSB_ERROR_OTHER || code == LIBUSB_ERROR_ACCESS ||
         code == LIBUSB_ERROR_NOT_FOUND;
}

class UsbTransport final : public Transport {
 public:
  UsbTransport(int bus, int address) : bus_(bus), address_(address) {}
  ~UsbTransport() override {
    Close();
    if (ctx_) libusb_exit(ctx_);
  }

  bool Open(std::string* error) override {
    Close();
    if (!ctx_) {
      const int r = libusb_init(&ctx_);
      if (r != 0) {
        ctx_ = nullptr;
        *error = "libusb_init failed: " + UsbError(r);
        return false;
      }
    }
    libusb_device** list = nullptr;
    const ssize_t count = libusb_get_device_list(ctx_, &list);
    if (count < 0) {
      *error = "cannot list USB devices: " + UsbError(static_cast<int>(count));
      return false;
    }
    libusb_device* found = nullptr;
    for (ssize_t i = 0; i < count; ++i) {
      libusb_device_descriptor d{};
      if (libusb_get_device_descriptor(list[i], &d) != 0) continue;
      if (d.idVendor != kDueVendorId || d.idProduct != kDueNativeProductId) continue;
      if (bus_ >= 0 && libusb_get_bus_number(list[i]) != bus_) continue;
      if (address_ >= 0 && libusb_get_device_address(list[i]) != address_) continue;
      found = libusb_ref_device(list[i]);
      break;
    }
    libusb_free_device_list(list, 1);
    if (!found) {
      *error = "no Arduino Due native USB port (2341:003e)" +
               (bus_ >= 0 ? " at " + std::to_string(bus_) + "." + std::to_string(address_)
                          : std::string()) +
               " found";
      return false;
    }
    at_ = std::to_string(libusb_get_bus_number(found)) + "." +
          std::to_string(libusb_get_device_address(found));
    const bool ok = OpenDevice(found, error);
    libusb_unref_device(found);
    if (!ok) Close();
    return ok;
  }

  void Close() override {
    if (!handle_) return;
    // Drop DTR so the board sees the host leave; ignore errors (the device may be gone).
    libusb_control_transfer(handle_, kClassInterfaceOut, kSetControlLineState, 0,
                            comm_interface_, nullptr, 0, 100);
    for (int k = 0; k < 2; ++k) {
      const int iface = k == 0 ? comm_interface_ : data_interface_;
      if (iface < 0) continue;
      if (claimed_[k]) libusb_release_interface(handle_, iface);
      if (detached_[k]) libusb_attach_kernel_driver(handle_, iface);
      claimed_[k] = detached_[k] = false;
    }
    libusb_close(handle_);
    handle_ = nullptr;
  }

  bool is_open() const override { return handle_ != nullptr; }

  IoStatus Read(std::uint8_t* buffer, std::size_t capacity, double timeout_s, std::size_t* n,
                std::string* error) override {
    *n = 0;
    if (!handle_) {
      *error = "not open";
      return IoStatus::kLost;
    }
    int got = 0;
    const int r = libusb_bulk_transfer(handle_, ep_in_, buffer, static_cast<int>(capacity), &got,
                                       TimeoutMs(timeout_s));
    if (got > 0) *n = static_cast<std::size_t>(got);
    if (r == 0 || (r == LIBUSB_ERROR_TIMEOUT && got > 0)) return IoStatus::kOk;
    if (r == LIBUSB_ERROR_TIMEOUT || r == LIBUSB_ERROR_INTERRUPTED) return IoStatus::kTimeout;
    *error = "usb " + at_ + ": bulk read: " + UsbError(r);
    if (IsLoss(r)) Close();
    return IoStatus::kLost;
  }

  IoStatus Write(const std::uint8_t* data, std::size_t n, double timeout_s,
                 std::string* error) override {
    if (!handle_) {
      *error = "not open";
      return IoStatus::kLost;
    }
    int sent = 0;
    const int r = libusb_bulk_transfer(handle_, ep_out_, const_cast<std::uint8_t*>(data),
                                       static_cast<int>(n), &sent, TimeoutMs(timeout_s));
    if (r == 0 && static_cast<std::size_t>(sent) == n) return IoStatus::kOk;
    if (r == LIBUSB_ERROR_TIMEOUT) return IoStatus::kTimeout;
    *error = "usb " + at_ + ": bulk write: " + UsbError(r);
    if (IsLoss(r)) Close();
    return IoStatus::kLost;
  }

  std::string Describe() const override {
    return "usb " + (at_.empty() ? std::string("(any)") : at_) + " (2341:003e)";
  }

 private:
  bool OpenDevice(libusb_device* device, std::string* error) {
    libusb_config_descriptor* config = nullptr;
    int r = libusb_get_active_config_descriptor(device, &config);
    if (r != 0) {
      *error = "usb " + at_ + ": no configuration: " + UsbError(r);
      return false;
    }
    comm_interface_ = data_interface_ = -1;
    ep_in_ = ep_out_ = 0;
    for (int i = 0; i < config->bNumInterfaces; ++i) {
      const libusb_interface& itf = config->interface[i];
      if (itf.num_altsetting < 1) continue;
      const libusb_interface_descriptor& alt = itf.altsetting[0];
      if (alt.bInterfaceClass == kCdcCommClass && comm_interface_ < 0) {
        comm_interface_ = alt.bInterfaceNumber;
      } else if (alt.bInterfaceClass == kCdcDataClass && data_interface_ < 0) {
        for (int e = 0; e < alt.bNumEndpoints; ++e) {
          const libusb_endpoint_descriptor& ep = alt.endpoint[e];
          if ((ep.bmAttributes & LIBUSB_TRANSFER_TYPE_MASK) != LIBUSB_TRANSFER_TYPE_BULK) continue;
          if (ep.bEndpointAddress & LIBUSB_ENDPOINT_IN) {
            ep_in_ = ep.bEndpointAddress;
          } else {
            ep_out_ = ep.bEndpointAddress;
          }
        }
        data_interface_ = alt.bInterfaceNumber;
      }
    }
    libusb_free_config_descriptor(config);
    if (data_interface_ < 0 || ep_in_ == 0 || ep_out_ == 0) {
      *error = "usb " + at_ + ": no CDC data interface with bulk endpoints";
      return false;
    }
    r = libusb_open(device, &handle_);
    if (r != 0) {
      handle_ = nullptr;
      *error = "usb " + at_ + ": cannot open: " + UsbError(r) +
               (r == LIBUSB_ERROR_ACCESS ? " (permissions: add a udev rule or run as root)" : "");
      return false;
    }
    for (int k = 0; k < 2; ++k) {
      const int iface = k == 0 ? comm_interface_ : data_interface_;
      if (iface < 0) continue;
      if (libusb_kernel_driver_active(handle_, iface) == 1) {
        r = libusb_detach_kernel_driver(handle_, iface);
        if (r != 0) {
          *error = "usb " + at_ + ": cannot detach kernel driver: " + UsbError(r);
          return false;
        }
        detached_[k] = true;
      }
      r = libusb_claim_interface(handle_, iface);
      if (r != 0) {
        *error = "usb " + at_ + ": cannot claim interface " + std::to_string(iface) + ": " +
                 UsbError(r);
        return false;
      }
      claimed_[k] = true;
    }
    if (comm_interface_ >= 0) {
      // 115200 baud, 1 stop bit, no parity, 8 data bits (ignored by the Due, expected by CDC).
      std::uint8_t coding[7] = {0x00, 0xC2, 0x01, 0x00, 0, 0, 8};
      libusb_control_transfer(handle_, kClassInterfaceOut, kSetLineCoding, 0,
                              static_cast<std::uint16_t>(comm_interface_), coding, sizeof coding,
                              1000);
      r = libusb_control_transfer(handle_, kClassInterfaceOut, kSetControlLineState, kDtrRts,
                                  static_cast<std::uint16_t>(comm_interface_), nullptr, 0, 1000);
      if (r < 0) {
        *error = "usb " + at_ + ": SET_CONTROL_LINE_STATE failed: " + UsbError(r);
        return false;
      }
    }
    return true;
  }

  int bus_;
  int address_;
  std::string at_;
  libusb_context* ctx_ = nullptr;
  libusb_device_handle* handle_ = nullptr;
  int comm_interface_ = -1;
  int data_interface_ = -1;
  std::uint8_t ep_in_ = 0;
  std::uint8_t ep_out_ = 0;
  bool detached_[2] = {false, false};
  bool claimed_[2] = {false, false};
};

}  // namespace

std::unique_ptr<Transport> MakeUsbTransport(int bus, int address) {
  return std::make_unique<UsbTransport>(bus, address);
}

}  // namespace magloc::hw
