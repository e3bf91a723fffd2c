// ScopedThreadFifo: a thread started inside the scope inherits SCHED_FIFO, the caller returns to
// its policy after it; and the reason the LCM devices are built inside one: liblcm's udpm
// reader thread is started while subscribing, so it inherits the scope's policy (udpm on
// loopback; the thread is found as the one /proc/self/task gained).
#include "magloc/runtime/scoped_fifo.h"

#include <dirent.h>
#include <pthread.h>
#include <sched.h>

#include <gtest/gtest.h>

#include <memory>
#include <set>
#include <thread>

#include "magloc/runtime/lcm_devices.h"
#include "magloc/runtime/realtime.h"

namespace magloc::runtime {
namespace {

int PolicyOfThisThread() {
  int policy = -1;
  sched_param p{};
  pthread_getschedparam(pthread_self(), &policy, &p);
  return policy;
}

std::set<int> Tasks() {
  std::set<int> out;
  if (DIR* d = opendir("/proc/self/task")) {
    while (dirent* e = readdir(d)) {
      if (e->d_name[0] != '.') out.insert(std::atoi(e->d_name));
    }
    closedir(d);
  }
  return out;
}

TEST(ScopedThreadFifo, PriorityZeroDoesNothing) {
  const int before = PolicyOfThisThread();
  {
    ScopedThreadFifo s(0);
    EXPECT_FALSE(s.active());
    EXPECT_EQ(s.why(), "");
    EXPECT_EQ(PolicyOfThisThread(), before);
  }
  EXPECT_EQ(PolicyOfThisThread(), before);
}

TEST(ScopedThreadFifo, ThreadsStartedInsideInheritItAndTheCallerGetsItsPolicyBack) {
  const int before = PolicyOfThisThread();
  ASSERT_NE(before, SCHED_FIFO);
  int child_policy = -1;
  {
    ScopedThreadFifo s(10);
    if (!s.active()) GTEST_SKIP() << "SCHED_FIFO not permitted here: " << s.why();
    EXPECT_EQ(PolicyOfThisThread(), SCHED_FIFO);
    std::thread t([&child_policy] { child_policy = PolicyOfThisThread(); });
    t.join();
  }
  EXPECT_EQ(child_policy, SCHED_FIFO);
  EXPECT_EQ(PolicyOfThisThread(), before);
  // A thread started after the scope is back to the caller's policy.
  std::thread t([&child_policy] { child_policy = PolicyOfThisThread(); });
  t.join();
  EXPECT_EQ(child_policy, before);
}

TEST(ScopedThreadFifo, LcmDevicesBuiltInsideGetRealTimeReaderThreads) {
  const char* url = "udpm://239.255.76.98:7698?ttl=0";
  std::unique_ptr<LcmCurrentMonitor> monitor;
  const std::set<int> before = Tasks();
  bool active = false;
  std::string why;
  {
    ScopedThreadFifo s(20);
    active = s.active();
    why = s.why();
    monitor = std::make_unique<LcmCurrentMonitor>(url, 27);
  }
  if (!active) GTEST_SKIP() << "SCHED_FIFO not permitted here: " << why;
  const std::set<int> after = Tasks();
  int started = 0, fifo = 0;
  for (int tid : after) {
    if (before.count(tid) > 0) continue;
    ++started;
    fifo += sched_getscheduler(tid) == SCHED_FIFO ? 1 : 0;
  }
  EXPECT_GE(started, 1) << "liblcm started no reader thread while subscribing";
  EXPECT_EQ(fifo, started) << "a reader thread started outside the scope's policy";
  // Built outside a scope: the control, SCHED_OTHER readers.
  const std::set<int> before2 = Tasks();
  LcmCurrentMonitor plain(url, 27);
  int plain_fifo = 0, plain_started = 0;
  for (int tid : Tasks()) {
    if (before2.count(tid) > 0) continue;
    ++plain_started;
    plain_fifo += sched_getscheduler(tid) == SCHED_FIFO ? 1 : 0;
  }
  EXPECT_GE(plain_started, 1);
  EXPECT_EQ(plain_fifo, 0);
}

}  // namespace
}  // namespace magloc::runtime
