// Transport selection and the failure paths that need no hardware: a missing tty, a file that
// is not a tty, an absent Due on USB (libusb), a pty whose other end goes away.
#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "magloc/hw/transport.h"
#include "magloc/hw/virtual_board.h"

namespace magloc::hw {
namespace {

TEST(Transport, SourceStrings) {
  std::string error;
  EXPECT_NE(MakeTransport("serial:/dev/ttyACM0", &error), nullptr);
  EXPECT_NE(MakeTransport("usb", &error), nullptr);
  EXPECT_NE(MakeTransport("usb:1.7", &error), nullptr);
  EXPECT_EQ(MakeTransport("usb:1", &error), nullptr);
  EXPECT_NE(error.find("BUS.ADDR"), std::string::npos) << error;
  EXPECT_EQ(MakeTransport("usb:a.b", &error), nullptr);
  EXPECT_EQ(MakeTransport("serial:", &error), nullptr);
  EXPECT_EQ(MakeTransport("tcp:1234", &error), nullptr);
  EXPECT_NE(error.find("unknown source"), std::string::npos) << error;
}

TEST(Transport, SerialFailuresAreOneLine) {
  std::string error;
  auto missing = MakeSerialTransport("/nonexistent/ttyACM9");
  EXPECT_FALSE(missing->Open(&error));
  EXPECT_NE(error.find("No such file"), std::string::npos) << error;
  char path[] = "/tmp/magloc_not_a_tty_XXXXXX";
  const int fd = ::mkstemp(path);
  ASSERT_GE(fd, 0);
  ::close(fd);
  auto file = MakeSerialTransport(path);
  EXPECT_FALSE(file->Open(&error));
  EXPECT_NE(error.find("not a serial port"), std::string::npos) << error;
  ::unlink(path);
  EXPECT_EQ(error.find('\n'), std::string::npos);
}

TEST(Transport, UsbWithoutABoardFailsCleanly) {
  auto usb = MakeUsbTransport(250, 127);  // no such bus/address
  std::string error;
  EXPECT_FALSE(usb->Open(&error));
  EXPECT_FALSE(error.empty());
  EXPECT_FALSE(usb->is_open());
  std::uint8_t b[8];
  std::size_t n = 1;
  EXPECT_EQ(usb->Read(b, sizeof b, 0.01, &n, &error), IoStatus::kLost);
  EXPECT_EQ(n, 0u);
  usb->Close();  // idempotent
}

TEST(Transport, PtyHangUpIsLoss) {
  auto pty = std::make_unique<Pty>();
  auto serial = MakeSerialTransport(pty->slave_path());
  std::string error;
  ASSERT_TRUE(serial->Open(&error)) << error;
  EXPECT_TRUE(pty->SlaveOpen());
  ASSERT_EQ(::write(pty->master_fd(), "hello", 5), 5);
  std::uint8_t b[16];
  std::size_t n = 0;
  ASSERT_EQ(serial->Read(b, sizeof b, 1.0, &n, &error), IoStatus::kOk);
  EXPECT_EQ(std::string(reinterpret_cast<char*>(b), n), "hello");
  const std::uint8_t cmd[] = {'1', '7', '\n'};
  EXPECT_EQ(serial->Write(cmd, 3, 0.5, &error), IoStatus::kOk);
  char echo[8] = {};
  for (int i = 0; i < 100 && ::read(pty->master_fd(), echo, 3) != 3; ++i) ::usleep(1000);
  EXPECT_EQ(std::string(echo, 3), "17\n") << "raw mode: no translation, no echo";
  EXPECT_EQ(serial->Read(b, sizeof b, 0.02, &n, &error), IoStatus::kTimeout);
  pty.reset();  // the device vanishes
  EXPECT_EQ(serial->Read(b, sizeof b, 1.0, &n, &error), IoStatus::kLost);
  EXPECT_FALSE(serial->is_open());
  EXPECT_FALSE(error.empty());
}

}  // namespace
}  // namespace magloc::hw
