// LcmCurrentMonitor over udpm on loopback: a MAGLOC_CURRENTS_MEASURED sample with a non-finite
// value, a coil beyond the monitor's limit or the wrong number of coils is rejected and counted,
// never put in the history the localizers subtract.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <thread>

#include "magloc/bus/lcm_bus.h"
#include "magloc/bus/recording.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/runtime/lcm_devices.h"

namespace magloc::runtime {
namespace {

const std::string kUrl =
    "udpm://239.255.76.72:" + std::to_string(20000 + (::getpid() + 11) % 20000) + "?ttl=0";

TEST(LcmCurrentMonitorTest, RejectsAndCountsNonFiniteBeyondLimitAndWrongSizeSamples) {
  LcmCurrentMonitor monitor(kUrl, 3);
  monitor.set_max_abs_A(5.0);
  bus::LcmBus out(kUrl);
  auto send = [&](const Eigen::VectorXd& c, std::int64_t utime) {
    magloc::lcmt_coil_currents m;
    bus::CurrentsToLcm(c, utime, true, &m);
    out.Publish(bus::channels::kCurrentsMeasured, m);
  };
  send(Eigen::Vector3d(1.0, 2.0, 3.0), 1000);
  send(Eigen::Vector3d(std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0), 2000);
  send(Eigen::Vector3d(1e30, 0.0, 0.0), 3000);
  send(Eigen::Vector3d(0.0, -5.5, 0.0), 4000);
  send(Eigen::Vector2d(0.0, 0.0), 5000);
  send(Eigen::Vector3d(-1.0, -2.0, 4.9), 6000);
  for (int k = 0; k < 200 && monitor.received() + monitor.rejected() < 6; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    monitor.newest_utime();  // pumps the bus
  }
  EXPECT_EQ(monitor.received(), 2);
  EXPECT_EQ(monitor.rejected(), 4);
  EXPECT_EQ(monitor.newest_utime(), 6000);
  Eigen::VectorXd c;
  ASSERT_TRUE(monitor.Currents(3500, 3500, &c));  // halfway between the two good samples
  EXPECT_TRUE(c.allFinite());
  EXPECT_NEAR(c[0], 0.0, 1e-9);  // linear between (1, 2, 3) at 1000 and (-1, -2, 4.9) at 6000
  EXPECT_LT(c.cwiseAbs().maxCoeff(), 5.0);
}

}  // namespace
}  // namespace magloc::runtime
