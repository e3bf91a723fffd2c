// POSIX serial transport: termios raw mode on a tty or pty.
#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "magloc/hw/transport.h"

namespace magloc::hw {

namespace {

int TimeoutMs(double timeout_s) {
  if (timeout_s <= 0.0) return 0;
  return static_cast<int>(std::ceil(timeout_s * 1e3));
}

double NowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

class SerialTransport final : public Transport {
 public:
  explicit SerialTransport(std::string path) : path_(std::move(path)) {}
  ~SerialTransport() override { Close(); }

  bool Open(std::string* error) override {
    Close();
    const int fd = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
      *error = "cannot open " + path_ + ": " + std::strerror(errno);
      return false;
    }
    termios tio{};
    if (::tcgetattr(fd, &tio) != 0) {
      *error = path_ + " is not a serial port: " + std::strerror(errno);
      ::close(fd);
      return false;
    }
    ::cfmakeraw(&tio);
    tio.c_cflag |= CLOCAL | CREAD;
    tio.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS);
    tio.c_cc[VMIN] = 0;
    tio.c_cc[VTIME] = 0;
    ::cfsetispeed(&tio, B115200);  // CDC-ACM ignores the rate; a real UART would not
    ::cfsetospeed(&tio, B115200);
    if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
      *error = "cannot configure " + path_ + ": " + std::strerror(errno);
      ::close(fd);
      return false;
    }
    int lines = TIOCM_DTR | TIOCM_RTS;
    (void)::ioctl(fd, TIOCMBIS, &lines);  // DTR tells the Due a host is there; ptys refuse it
    ::tcflush(fd, TCIOFLUSH);
    fd_ = fd;
    return true;
  }

  void Close() override {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

  bool is_open() const override { return fd_ >= 0; }

  IoStatus Read(std::uint8_t* buffer, std::size_t capacity, double timeout_s, std::size_t* n,
                std::string* error) override {
    *n = 0;
    if (fd_ < 0) {
      *error = "not open";
      return IoStatus::kLost;
    }
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, TimeoutMs(timeout_s));
    if (r < 0) {
      if (errno == EINTR) return IoStatus::kTimeout;
      return Lost("poll", error);
    }
    if (r == 0) return IoStatus::kTimeout;
    const ssize_t got = ::read(fd_, buffer, capacity);
    if (got > 0) {
      *n = static_cast<std::size_t>(got);
      return IoStatus::kOk;
    }
    if (got == 0) {
      *error = path_ + ": end of file (device gone)";
      Close();
      return IoStatus::kLost;
    }
    if (errno == EAGAIN || errno == EINTR) {
      if (p.revents & (POLLHUP | POLLERR | POLLNVAL)) {
        *error = path_ + ": hang-up (device gone)";
        Close();
        return IoStatus::kLost;
      }
      return IoStatus::kTimeout;
    }
    return Lost("read", error);
  }

  IoStatus Write(const std::uint8_t* data, std::size_t n, double timeout_s,
                 std::string* error) override {
    if (fd_ < 0) {
      *error = "not open";
      return IoStatus::kLost;
    }
    const double deadline = NowS() + timeout_s;
    std::size_t done = 0;
    while (done < n) {
      const ssize_t w = ::write(fd_, data + done, n - done);
      if (w > 0) {
        done += static_cast<std::size_t>(w);
        continue;
      }
      if (w < 0 && errno != EAGAIN && errno != EINTR) return Lost("write", error);
      const double left = deadline - NowS();
      if (left <= 0) return IoStatus::kTimeout;
      pollfd p{fd_, POLLOUT, 0};
      if (::poll(&p, 1, TimeoutMs(left)) < 0 && errno != EINTR) return Lost("poll", error);
      if (p.revents & (POLLHUP | POLLERR | POLLNVAL)) {
        *error = path_ + ": hang-up (device gone)";
        Close();
        return IoStatus::kLost;
      }
    }
    return IoStatus::kOk;
  }

  std::string Describe() const override { return "serial " + path_; }

 private:
  IoStatus Lost(const char* what, std::string* error) {
    *error = path_ + ": " + what + ": " + std::strerror(errno);
    Close();
    return IoStatus::kLost;
  }

  std::string path_;
  int fd_ = -1;
};

}  // namespace

std::unique_ptr<Transport> MakeSerialTransport(const std::string& path) {
  return std::make_unique<SerialTransport>(path);
}

std::unique_ptr<Transport> MakeTransport(const std::string& source, std::string* error) {
  if (source.rfind("serial:", 0) == 0 && source.size() > 7) {
    return MakeSerialTransport(source.substr(7));
  }
  if (source == "usb") return MakeUsbTransport();
  if (source.rfind("usb:", 0) == 0) {
    int bus = -1;
    int address = -1;
    char tail = 0;
    if (std::sscanf(source.c_str() + 4, "%d.%d%c", &bus, &address, &tail) != 2 || bus < 0 ||
        address < 0) {
      *error = "bad USB address '" + source.substr(4) + "' (want BUS.ADDR, e.g. usb:1.7)";
      return nullptr;
    }
    return MakeUsbTransport(bus, address);
  }
  *error = "unknown source '" + source + "' (want serial:PATH, usb, usb:BUS.ADDR or sim)";
  return nullptr;
}

}  // namespace magloc::hw
