// `magloc record --source lcm:URL` through the real binary, over udpm on loopback: a clean stop
// (SIGINT) replaces the existing --out with the complete recording and leaves no temporary; a
// run that recorded nothing exits 1 and leaves --out untouched.
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>

#include "../support/magloc_cli.h"
#include "magloc/bus/recording.h"

namespace {

// A group and a port of this test process's own, so no other run on the machine mixes in.
const std::string kUrl =
    "udpm://239.255.76.71:" + std::to_string(20000 + ::getpid() % 20000) + "?ttl=0";

std::string Tmp(const std::string& name) {
  return "/tmp/magloc_record_cli_test_" + std::to_string(::getpid()) + "_" + name;
}

using magloc::test::ReadFile;

/// Runs `magloc record ARGS` as a child, stderr to `err_path`; SIGINT after `stop_after` unless
/// it is zero. Returns the exit status (-1 on a signal or a hang past 60 s).
int Record(std::vector<std::string> args, std::chrono::milliseconds stop_after,
           const std::string& err_path) {
  args.insert(args.begin(), {MAGLOC_BIN, "record"});
  magloc::test::ChildProcess child(args, err_path);
  if (!child.ok()) return -1;
  if (stop_after.count() > 0) {
    std::this_thread::sleep_for(stop_after);
    child.Signal(SIGINT);
  }
  return child.Wait(std::chrono::seconds(60));
}

/// Files in /tmp whose names start with `prefix` other than `except`.
int Leftovers(const std::string& prefix, const std::string& except) {
  const std::string cmd =
      "ls -d '" + prefix + "'* 2>/dev/null | grep -v -x -F '" + except + "' | wc -l";
  FILE* p = ::popen(cmd.c_str(), "r");
  int n = -1;
  if (p != nullptr) {
    if (std::fscanf(p, "%d", &n) != 1) n = -1;
    ::pclose(p);
  }
  return n;
}

TEST(RecordCliTest, SigintEndsALiveRecordingCleanlyAndReplacesTheOldLog) {
  const std::string out = Tmp("bus.lcmlog"), err = Tmp("bus.err");
  std::ofstream(out) << "an older recording";
  // Something on the bus: a MAGLOC_ channel every 5 ms from this process.
  std::atomic<bool> stop{false};
  std::atomic<long> published{0};
  std::thread publisher([&] {
    lcm::LCM lc(kUrl);
    if (!lc.good()) return;
    const char payload[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    while (!stop) {
      if (lc.publish("MAGLOC_TEST_RECORD", payload, sizeof payload) == 0) ++published;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  });
  const int status = Record({"--source", "lcm:" + kUrl, "--duration", "600", "--out", out},
                            std::chrono::milliseconds(1500), err);
  stop = true;
  publisher.join();
  const std::string why = ReadFile(err);
  ASSERT_GT(published.load(), 0) << "the test could not publish on " << kUrl;
  EXPECT_EQ(status, 0) << why;
  // The complete recording replaced the old one: a log of MAGLOC_TEST_RECORD events.
  magloc::bus::LogReader reader(out);
  magloc::bus::LogEventView ev;
  long events = 0;
  while (reader.Next(&ev)) {
    EXPECT_EQ(ev.channel, "MAGLOC_TEST_RECORD");
    ++events;
  }
  EXPECT_GT(events, 10) << why;
  EXPECT_TRUE(reader.report().complete);
  EXPECT_EQ(Leftovers(out, out), 0) << "a temporary or .partial was left beside " << out;
  std::remove(out.c_str());
  std::remove(err.c_str());
}

TEST(RecordCliTest, NothingRecordedExitsOneAndLeavesTheOldLogUntouched) {
  const std::string out = Tmp("quiet.lcmlog"), err = Tmp("quiet.err");
  std::ofstream(out) << "an older recording";
  const int status = Record({"--source", "lcm:" + kUrl, "--duration", "0.5", "--out", out},
                            std::chrono::milliseconds(0), err);
  const std::string why = ReadFile(err);
  EXPECT_EQ(status, 1) << why;
  EXPECT_NE(why.find("nothing recorded"), std::string::npos) << why;
  EXPECT_EQ(ReadFile(out), "an older recording");
  EXPECT_EQ(Leftovers(out, out), 0);
  std::remove(out.c_str());
  std::remove(err.c_str());
}

}  // namespace
