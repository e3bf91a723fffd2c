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

// A full disk (here a file-size limit: `ulimit -f` with SIGXFSZ ignored, so write(2) returns
// EFBIG as it returns ENOSPC on a full disk): the recording ends at once with exit 1 and the
// failing write's own reason, and LCM tears down cleanly (it used to abort with liblcm's
// lcm_ringbuf_dealloc assertion, exit 134: the write error unwound through its dispatch).
TEST(RecordCliTest, AFullDiskEndsTheRecordingWithTheRealError) {
  const std::string out = Tmp("full.lcmlog"), err = Tmp("full.err");
  std::atomic<bool> stop{false};
  std::atomic<long> published{0};
  std::thread publisher([&] {
    lcm::LCM lc(kUrl);
    if (!lc.good()) return;
    const std::vector<char> payload(2000, 7);
    while (!stop) {
      if (lc.publish("MAGLOC_TEST_FULL", payload.data(), static_cast<unsigned>(payload.size())) ==
          0) {
        ++published;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  });
  // 64 blocks of 512 bytes (dash's unit): 32 KiB, about 16 events' worth.
  magloc::test::ChildProcess child(
      {"/bin/sh", "-c",
       "ulimit -f 64 && trap '' XFSZ && exec " MAGLOC_BIN " record --source lcm:" + kUrl +
           " --duration 600 --out " + out},
      err);
  ASSERT_TRUE(child.ok());
  const auto t0 = std::chrono::steady_clock::now();
  const int status = child.Wait(std::chrono::seconds(30));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  stop = true;
  publisher.join();
  const std::string why = ReadFile(err);
  ASSERT_GT(published.load(), 0) << "the test could not publish on " << kUrl;
  EXPECT_EQ(status, 1) << why;
  EXPECT_LT(s, 20.0) << "the recording did not end at the write error";
  EXPECT_NE(why.find("write failed: File too large"), std::string::npos) << why;
  EXPECT_EQ(why.find("Success"), std::string::npos) << why;
  EXPECT_EQ(why.find("ssertion"), std::string::npos) << why;
  // What was recorded before the disk filled is kept beside the target.
  EXPECT_TRUE(magloc::test::PathExists(out + ".partial")) << why;
  std::remove((out + ".partial").c_str());
  std::remove(out.c_str());
  std::remove(err.c_str());
}

// A recording killed with SIGKILL leaves its temporary (NAME.tmp-XXXXXX): the next recording
// into that folder names it (path and size), and `record --recover` makes it a log again,
// cutting a torn last event.
TEST(RecordCliTest, AKilledRecordingIsNamedNextTimeAndRecovers) {
  magloc::test::TempDir dir("magloc_record_recover_");
  ASSERT_TRUE(dir.ok());
  const std::string out = dir.Path("killed.lcmlog"), err = dir.Path("killed.err");
  std::atomic<bool> stop{false};
  std::thread publisher([&] {
    lcm::LCM lc(kUrl);
    if (!lc.good()) return;
    const char payload[64] = {1, 2, 3};
    while (!stop) {
      lc.publish("MAGLOC_TEST_KILLED", payload, sizeof payload);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  });
  {
    magloc::test::ChildProcess child(
        {MAGLOC_BIN, "record", "--source", "lcm:" + kUrl, "--duration", "600", "--out", out}, err);
    ASSERT_TRUE(child.ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // two flushes at least
    child.Signal(SIGKILL);
    child.Wait(std::chrono::seconds(10));
  }
  stop = true;
  publisher.join();
  // The temporary it left.
  std::string tmp;
  {
    FILE* p = ::popen(("ls -d '" + out + "'.tmp-* 2>/dev/null").c_str(), "r");
    ASSERT_NE(p, nullptr);
    char line[4096] = {0};
    if (std::fgets(line, sizeof line, p) != nullptr) tmp = line;
    ::pclose(p);
    while (!tmp.empty() && tmp.back() == '\n') tmp.pop_back();
  }
  ASSERT_FALSE(tmp.empty()) << "no temporary beside " << out << ": " << ReadFile(err);
  ASSERT_FALSE(magloc::test::PathExists(out));
  // A torn last event: a header's first bytes, as a write cut by the kill would leave.
  const std::string whole = ReadFile(tmp);
  ASSERT_GT(whole.size(), 100u);
  {
    std::ofstream f(tmp, std::ios::app | std::ios::binary);
    f.write(whole.data(), 17);
  }
  const std::size_t torn_size = whole.size() + 17;
  // The next recording into the folder names it (this one records nothing: exit 1).
  const std::string err2 = dir.Path("next.err");
  const int status =
      Record({"--source", "lcm:" + kUrl, "--duration", "0.3", "--out", dir.Path("next.lcmlog")},
             std::chrono::milliseconds(0), err2);
  const std::string why = ReadFile(err2);
  EXPECT_EQ(status, 1) << why;
  EXPECT_NE(why.find("warning: " + tmp + " (" + std::to_string(torn_size) + " bytes)"),
            std::string::npos)
      << why;
  EXPECT_NE(why.find("magloc record --recover " + tmp), std::string::npos) << why;
  // Recovered: a whole log under the target's name, the torn bytes cut.
  magloc::test::CliResult r =
      magloc::test::RunShell(std::string(MAGLOC_BIN) + " record --recover " + tmp + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_FALSE(magloc::test::PathExists(tmp));
  ASSERT_TRUE(magloc::test::PathExists(out));
  // What is left is what the killed run wrote, up to its last whole event (the kill may have
  // torn one of its own before the 17 bytes added here).
  const std::string recovered = ReadFile(out);
  EXPECT_GE(torn_size - recovered.size(), 17u);
  EXPECT_NE(r.out.find("\"torn_bytes_cut\": " + std::to_string(torn_size - recovered.size())),
            std::string::npos)
      << r.out;
  EXPECT_TRUE(whole.compare(0, recovered.size(), recovered) == 0)
      << "the recovered log is not the start of what was recorded";
  magloc::bus::LogReader reader(out);
  magloc::bus::LogEventView ev;
  long events = 0;
  while (reader.Next(&ev)) ++events;
  EXPECT_GT(events, 10);
  EXPECT_TRUE(reader.report().complete);
  // Not a log: refused, untouched.
  const std::string junk = dir.Path("junk.lcmlog.tmp-abcdef");
  std::ofstream(junk) << "not a log at all";
  r = magloc::test::RunShell(std::string(MAGLOC_BIN) + " record --recover " + junk);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("not an LCM log"), std::string::npos) << r.err;
  EXPECT_TRUE(magloc::test::PathExists(junk));
}

}  // namespace
