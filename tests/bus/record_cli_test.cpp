// `magloc record --source lcm:URL` through the real binary, over udpm on loopback: a clean stop
// (SIGINT) replaces the existing --out with the complete recording and leaves no temporary; a
// run that recorded nothing exits 1 and leaves --out untouched.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>

#include "magloc/bus/recording.h"

extern char** environ;

namespace {

// A group and a port of this test process's own, so no other run on the machine mixes in.
const std::string kUrl =
    "udpm://239.255.76.71:" + std::to_string(20000 + ::getpid() % 20000) + "?ttl=0";

std::string Tmp(const std::string& name) {
  return "/tmp/magloc_record_cli_test_" + std::to_string(::getpid()) + "_" + name;
}

std::string Contents(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Runs `magloc record ...` as a child; SIGINT after `stop_after`, unless it is zero.
/// Returns the exit status (-1 on a signal or a hang past 60 s).
int Record(std::vector<std::string> args, std::chrono::milliseconds stop_after,
           const std::string& err_path) {
  args.insert(args.begin(), {MAGLOC_BIN, "record"});
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  ::posix_spawn_file_actions_init(&fa);
  ::posix_spawn_file_actions_addopen(&fa, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ::posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const bool ok = ::posix_spawn(&pid, MAGLOC_BIN, &fa, nullptr, argv.data(), environ) == 0;
  ::posix_spawn_file_actions_destroy(&fa);
  if (!ok) return -1;
  const auto t0 = std::chrono::steady_clock::now();
  bool signalled = false;
  for (;;) {
    int st = 0;
    if (::waitpid(pid, &st, WNOHANG) == pid) return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    const auto waited = std::chrono::steady_clock::now() - t0;
    if (!signalled && stop_after.count() > 0 && waited >= stop_after) {
      ::kill(pid, SIGINT);
      signalled = true;
    }
    if (waited > std::chrono::seconds(60)) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &st, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

/// Files in /tmp whose names start with `prefix` other than `except`.
int Leftovers(const std::string& prefix, const std::string& except) {
  const std::string cmd = "ls -d '" + prefix + "'* 2>/dev/null | grep -v -x -F '" + except +
                          "' | wc -l";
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
  const std::string why = Contents(err);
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
  const int status = Record(
      {"--source", "lcm:" + kUrl, "--duration", "0.5", "--out", out},
      std::chrono::milliseconds(0), err);
  const std::string why = Contents(err);
  EXPECT_EQ(status, 1) << why;
  EXPECT_NE(why.find("nothing recorded"), std::string::npos) << why;
  EXPECT_EQ(Contents(out), "an older recording");
  EXPECT_EQ(Leftovers(out, out), 0);
  std::remove(out.c_str());
  std::remove(err.c_str());
}

}  // namespace
