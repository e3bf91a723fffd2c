// Hostile LCM logs through the real binary: `export` and `replay` end with a message and an
// exit status, never a signal; a payload that does not decode is a counted corrupt event.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>

#include "magloc/bus/recording.h"
#include "magloc/lcmt_sensor_frame.hpp"

#include "../support/magloc_cli.h"

namespace {

using Result = magloc::test::CliResult;
using magloc::test::RunMagloc;

std::string Tmp(const std::string& name) {
  return "/tmp/magloc_log_cli_test_" + std::to_string(::getpid()) + "_" + name;
}

void PutBigEndian(std::string* out, std::uint64_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}

TEST(LogCliTest, HugeDataLengthInTheFirstHeaderIsAMessageNotASegfault) {
  // Sync word, event number and timestamp 0, channel length 12, data length 0x7fffffff,
  // "MAGLOC_TRUTH", then zeros to 48 bytes.
  std::string bytes;
  PutBigEndian(&bytes, 0xEDA1DA01u, 4);
  PutBigEndian(&bytes, 0, 16);
  PutBigEndian(&bytes, 12, 4);
  PutBigEndian(&bytes, 0x7fffffff, 4);
  bytes += "MAGLOC_TRUTH";
  bytes.resize(48, '\0');
  const std::string log = Tmp("huge.lcmlog"), csv = Tmp("huge.csv");
  std::ofstream(log, std::ios::binary) << bytes;
  for (const std::string& cmd : {"export " + log + " --csv " + csv, "replay " + log + " --fast"}) {
    const Result r = RunMagloc(cmd);
    EXPECT_TRUE(r.status == 1 || r.status == 2) << cmd << ": status " << r.status << "\n" << r.err;
    EXPECT_NE(r.err.find(log), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("stopped at byte 0 of 48"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("Log event has"), std::string::npos) << r.err;  // no liblcm lines
  }
  std::remove(log.c_str());
  std::remove(csv.c_str());
}

TEST(LogCliTest, ThrowingDecodeIsACountedCorruptEventAndExportGoesOn) {
  const std::string log = Tmp("neg.lcmlog"), csv = Tmp("neg.csv");
  {
    magloc::bus::LogWriter w(log);
    magloc::lcmt_sensor_frame f;
    for (int k = 0; k < 10; ++k) {
      magloc::sensors::SensorFrame fr;
      fr.Reset(16, 1000 * k);
      magloc::bus::FrameToLcm(fr, 1000 * k, "test", 0, &f);
      std::string b(static_cast<std::size_t>(f.getEncodedSize()), '\0');
      f.encode(b.data(), 0, static_cast<int>(b.size()));
      if (k == 4) {  // num_axes = -1: lcm-gen's decode throws std::length_error
        b[8 + 8 + 8 + 4] = '\xFF';
        b[8 + 8 + 8 + 4 + 1] = '\xFF';
      }
      w.WriteRaw(magloc::bus::kChannelFrameRaw, 1000 * k, b.data(), static_cast<int>(b.size()));
    }
  }
  Result r = RunMagloc("export " + log + " --csv " + csv + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("\"rows\": 9"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("1 event(s) failed to decode"), std::string::npos) << r.err;
  r = RunMagloc("replay " + log + " --fast --json");
  EXPECT_TRUE(r.status == 0 || r.status == 1) << r.status << "\n" << r.err;
  EXPECT_NE(r.err.find("1 event(s) failed to decode"), std::string::npos) << r.err;
  std::remove(log.c_str());
  std::remove(csv.c_str());
}

}  // namespace
