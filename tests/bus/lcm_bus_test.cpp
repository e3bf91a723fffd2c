// LcmBus on the in-memory provider: typed messages arrive; a hostile message on a subscribed
// channel (a negative array count, which makes lcm-gen's decode throw) and a handler that
// throws are counted, never unwound through LCM's C dispatch.
#include <cstring>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "magloc/bus/lcm_bus.h"
#include "magloc/lcmt_coil_currents.hpp"

namespace magloc::bus {
namespace {

magloc::lcmt_coil_currents Currents(int n) {
  magloc::lcmt_coil_currents m;
  m.utime = 42;
  m.num_coils = static_cast<std::int16_t>(n);
  m.current_A.assign(static_cast<std::size_t>(n), 1.5);
  m.feasible = true;
  return m;
}

TEST(LcmBusTest, TypedMessagesArrive) {
  LcmBus bus("memq://");
  std::vector<double> got;
  bus.Subscribe<magloc::lcmt_coil_currents>(
      "MAGLOC_CURRENTS", [&](const magloc::lcmt_coil_currents& m) { got = m.current_A; });
  bus.Publish("MAGLOC_CURRENTS", Currents(3));
  EXPECT_EQ(bus.Handle(0.0), 1);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_DOUBLE_EQ(got[2], 1.5);
  EXPECT_EQ(bus.bad_messages(), 0);
}

TEST(LcmBusTest, NegativeArrayCountIsCountedNotThrownThroughLcm) {
  LcmBus bus("memq://");
  int calls = 0;
  bus.Subscribe<magloc::lcmt_coil_currents>("MAGLOC_CURRENTS",
                                            [&](const magloc::lcmt_coil_currents&) { ++calls; });
  const magloc::lcmt_coil_currents good = Currents(2);
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(good.getEncodedSize()));
  ASSERT_GT(good.encode(buf.data(), 0, static_cast<int>(buf.size())), 0);
  // Layout: 8-byte fingerprint, int64 utime, int16 num_coils (big-endian) at byte 16.
  buf[16] = 0x80;
  buf[17] = 0x01;  // num_coils = -32767
  bus.raw().publish("MAGLOC_CURRENTS", buf.data(), static_cast<unsigned int>(buf.size()));
  buf.resize(5);  // truncated
  bus.raw().publish("MAGLOC_CURRENTS", buf.data(), static_cast<unsigned int>(buf.size()));
  bus.Publish("MAGLOC_CURRENTS", good);
  bus.Handle(0.0);
  EXPECT_EQ(bus.bad_messages(), 2);
  EXPECT_EQ(calls, 1);  // the good one still arrives
}

TEST(LcmBusTest, AThrowingHandlerIsCounted) {
  LcmBus bus("memq://");
  bus.Subscribe<magloc::lcmt_coil_currents>(
      "MAGLOC_CURRENTS",
      [](const magloc::lcmt_coil_currents&) { throw std::runtime_error("handler bug"); });
  bus.Publish("MAGLOC_CURRENTS", Currents(1));
  bus.Publish("MAGLOC_CURRENTS", Currents(1));
  bus.Handle(0.0);
  EXPECT_EQ(bus.handler_failures(), 2);
}

}  // namespace
}  // namespace magloc::bus
