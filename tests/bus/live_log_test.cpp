// bus::LiveLog: a live recording replaces an existing log only when it finishes, keeps what
// it recorded beside the target when the run ends early, and reports a full disk.
#include "magloc/bus/live_log.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "magloc/bus/recording.h"
#include "magloc/lcmt_magnet_pose.hpp"

namespace magloc::bus {
namespace {

class LiveLogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/magloc_livelog_XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    const std::string cmd = "rm -rf '" + dir_ + "'";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
  }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  static std::string Contents(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static int Events(const std::string& path) {
    LogReader r(path);
    LogEventView ev;
    int n = 0;
    while (r.Next(&ev)) ++n;
    return n;
  }
  static void WritePoses(LogWriter* w, int n) {
    lcmt_magnet_pose p;
    PoseToLcm(MagnetPose{}, 0, 0, "optotrak", &p);
    for (int k = 0; k < n; ++k) w->Write(PoseChannel("optotrak"), k, p);
  }
  /// Files in the folder other than `except` (left-over temporaries).
  int OtherFiles(const std::string& except) const {
    int n = 0;
    const std::string cmd = "ls -A '" + dir_ + "' | grep -v -x -F '" + except + "' | wc -l";
    FILE* p = ::popen(cmd.c_str(), "r");
    if (p == nullptr) return -1;
    if (std::fscanf(p, "%d", &n) != 1) n = -1;
    ::pclose(p);
    return n;
  }
  std::string dir_;
};

TEST_F(LiveLogTest, FinishReplacesTheTargetWithTheCompleteLog) {
  const std::string out = Path("run.lcmlog");
  { std::ofstream(out) << "an older recording"; }
  {
    LiveLog log(out, {}, "--out");
    WritePoses(&log.writer(), 5);
    // While recording, the target still holds the older recording.
    EXPECT_EQ(Contents(out), "an older recording");
    log.Finish();
    EXPECT_TRUE(log.finished());
  }
  EXPECT_EQ(Events(out), 5);
  EXPECT_EQ(OtherFiles("run.lcmlog"), 0);  // no temporary left behind
}

TEST_F(LiveLogTest, ARunThatEndsEarlyKeepsItsEventsBesideAnUntouchedTarget) {
  const std::string out = Path("run.lcmlog");
  { std::ofstream(out) << "an older recording"; }
  try {
    LiveLog log(out, {}, "--out");
    WritePoses(&log.writer(), 7);
    throw std::runtime_error("device lost");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(Contents(out), "an older recording");
  ASSERT_EQ(Events(LiveLog::PartialPath(out)), 7);
}

TEST_F(LiveLogTest, AnEarlyEndWithNothingRecordedLeavesNoFile) {
  const std::string out = Path("run.lcmlog");
  { LiveLog log(out, {}, "--out"); }
  struct stat st {};
  EXPECT_NE(::stat(out.c_str(), &st), 0);
  EXPECT_NE(::stat(LiveLog::PartialPath(out).c_str(), &st), 0);
  EXPECT_EQ(OtherFiles(""), 0);
}

TEST_F(LiveLogTest, AnOutputThatIsAnInputIsRefusedBeforeAnythingIsWritten) {
  const std::string in = Path("rig.yaml");
  { std::ofstream(in) << "magnet: {}"; }
  EXPECT_THROW(LiveLog(in, {in}, "--out"), io::FileError);
  EXPECT_EQ(Contents(in), "magnet: {}");
}

TEST_F(LiveLogTest, AFullDiskIsReportedByFinish) {
  struct stat st {};
  if (::stat("/dev/full", &st) != 0) GTEST_SKIP() << "no /dev/full here";
  LiveLog log("/dev/full", {}, "--out");
  bool threw = false;
  try {
    WritePoses(&log.writer(), 2000);  // more than stdio buffers: a write or flush fails
    log.Finish();
  } catch (const std::exception& e) {
    threw = true;
    EXPECT_NE(std::string(e.what()).find("/dev/full"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(threw);
}

}  // namespace
}  // namespace magloc::bus
