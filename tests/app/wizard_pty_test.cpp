// The wizard as a person uses it: the real magloc binary on a real pty, answers typed at the
// prompts (including wrong ones), along several paths of Table 3-5.
#include <poll.h>
#include <pty.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <csignal>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace {

class PtySession {
 public:
  explicit PtySession(const std::vector<std::string>& args) {
    pid_ = forkpty(&fd_, nullptr, nullptr, nullptr);
    if (pid_ == 0) {
      std::vector<char*> argv;
      argv.push_back(const_cast<char*>(MAGLOC_BIN));
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(MAGLOC_BIN, argv.data());
      _exit(127);
    }
  }
  ~PtySession() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (fd_ >= 0) close(fd_);
  }
  bool ok() const { return pid_ > 0 && fd_ >= 0; }

  /// Reads until `needle` appears in the output after the last match, or timeout.
  bool Expect(const std::string& needle, double timeout_s = 20.0) {
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (true) {
      const auto pos = out_.find(needle, cursor_);
      if (pos != std::string::npos) {
        cursor_ = pos + needle.size();
        return true;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                            deadline - std::chrono::steady_clock::now())
                            .count();
      if (left <= 0) return false;
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, static_cast<int>(left)) <= 0) return false;
      char buf[4096];
      const ssize_t n = read(fd_, buf, sizeof(buf));
      if (n <= 0) return false;  // EIO once the child has exited and the output is drained
      out_.append(buf, static_cast<std::size_t>(n));
    }
  }
  void Type(const std::string& line) {
    const std::string s = line + "\n";
    ASSERT_EQ(write(fd_, s.data(), s.size()), static_cast<ssize_t>(s.size()));
  }
  void SendEof() {
    const char eot = 4;  // ^D at the start of a line: end of input in canonical mode
    ASSERT_EQ(write(fd_, &eot, 1), 1);
  }
  int Wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  const std::string& output() const { return out_; }

 private:
  pid_t pid_ = -1;
  int fd_ = -1;
  std::string out_;
  std::size_t cursor_ = 0;
};

const char* kQ0 = "Do you want to run the single-coil calibration test? (y/n)";
const char* kQ2 = "Do you want to record new calibration data? (y/n)";
const char* kQ4 = "Do you want to recalibrate based on the existing raw data? (y/n)";
const char* kQ5 = "Do you want to use the Velmex data (v), the Optotrak data (o), or the maglev data (m)?";
const char* kQ9 = "Do you want to calculate the error and export to error.csv? (y/n)";
const char* kQ14 = "Do you want to see a replay of the calibration data? (y/n)";
const char* kQ15 = "Do you show simulated replay data? (y: simulated sensor data; n: real sensor data)";
const char* kQ18 = "Do you want to run the maglev in alternation mode? (y/n)";

TEST(WizardPty, AllNoEndsInCircleLevitation) {
  PtySession s({"wizard", "--dry-run", "--source", "sim"});
  ASSERT_TRUE(s.ok());
  for (const char* q : {kQ0, kQ2, kQ4, kQ9, kQ14, kQ18}) {
    ASSERT_TRUE(s.Expect(q)) << "missing prompt " << q << "\n" << s.output();
    s.Type("n");
  }
  ASSERT_TRUE(s.Expect("[20]")) << s.output();
  ASSERT_TRUE(s.Expect("$ magloc demo")) << s.output();
  ASSERT_TRUE(s.Expect("The same session without the wizard:")) << s.output();
  EXPECT_EQ(s.Wait(), 0) << s.output();
}

TEST(WizardPty, WrongAnswersReaskCalibrateOptotrakThenSimulatedReplay) {
  PtySession s({"wizard", "--dry-run", "--source", "sim"});
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s.Expect(kQ0));
  s.Type("maybe");
  ASSERT_TRUE(s.Expect("Please answer y (yes) or n (no).")) << s.output();
  ASSERT_TRUE(s.Expect(kQ0)) << "re-asks the same question\n" << s.output();
  s.Type("Y");
  ASSERT_TRUE(s.Expect("[1]")) << s.output();
  ASSERT_TRUE(s.Expect("$ magloc coil-test --source sim")) << s.output();
  ASSERT_TRUE(s.Expect(kQ2));
  s.Type("n");
  ASSERT_TRUE(s.Expect(kQ4));
  s.Type("y");
  ASSERT_TRUE(s.Expect(kQ5));
  s.Type("x");
  ASSERT_TRUE(s.Expect("Please answer v (Velmex), o (Optotrak) or m (maglev).")) << s.output();
  ASSERT_TRUE(s.Expect(kQ5));
  s.Type("o");
  ASSERT_TRUE(s.Expect("[7]")) << s.output();
  ASSERT_TRUE(s.Expect("$ magloc calibrate --data optotrak")) << s.output();
  ASSERT_TRUE(s.Expect("[12]")) << "calibration is followed by the error report\n" << s.output();
  ASSERT_TRUE(s.Expect("error.csv")) << s.output();
  ASSERT_TRUE(s.Expect(kQ14)) << "9 is skipped after a calibration\n" << s.output();
  s.Type("y");
  ASSERT_TRUE(s.Expect(kQ15));
  s.Type("y");
  ASSERT_TRUE(s.Expect("[16]")) << s.output();
  ASSERT_TRUE(s.Expect("--simulated-sensors")) << s.output();
  EXPECT_EQ(s.Wait(), 0) << s.output();
  EXPECT_EQ(s.output().find(kQ18), std::string::npos) << "16 is a leaf";
}

TEST(WizardPty, RecordErrorMaglevThenAlternation) {
  PtySession s({"wizard", "--dry-run", "--source", "sim"});
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s.Expect(kQ0));
  s.Type("n");
  ASSERT_TRUE(s.Expect(kQ2));
  s.Type("y");
  ASSERT_TRUE(s.Expect("[3]")) << s.output();
  ASSERT_TRUE(s.Expect("$ magloc record --source sim")) << s.output();
  ASSERT_TRUE(s.Expect(kQ4));
  s.Type("n");
  ASSERT_TRUE(s.Expect(kQ9));
  s.Type("y");
  ASSERT_TRUE(s.Expect(kQ5));
  s.Type("m");
  ASSERT_TRUE(s.Expect("[13]")) << s.output();
  ASSERT_TRUE(s.Expect("$ magloc error --data maglev")) << s.output();
  ASSERT_TRUE(s.Expect(kQ14));
  s.Type("n");
  ASSERT_TRUE(s.Expect(kQ18));
  s.Type("y");
  ASSERT_TRUE(s.Expect("[19]")) << s.output();
  ASSERT_TRUE(s.Expect("--alternation")) << s.output();
  EXPECT_EQ(s.Wait(), 0) << s.output();
}

TEST(WizardPty, EndOfInputExitsCleanly) {
  PtySession s({"wizard", "--dry-run", "--source", "sim"});
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s.Expect(kQ0));
  s.Type("n");
  ASSERT_TRUE(s.Expect(kQ2));
  s.SendEof();
  ASSERT_TRUE(s.Expect("End of input")) << s.output();
  EXPECT_EQ(s.Wait(), 0) << s.output();
}

TEST(WizardPty, BareMaglocOnATerminalStartsTheWizard) {
  PtySession s({});
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s.Expect(kQ0)) << s.output();
  s.SendEof();
  ASSERT_TRUE(s.Expect("End of input")) << s.output();
  EXPECT_EQ(s.Wait(), 0);
}

}  // namespace

// Real runs (not --dry-run): every leaf reached here executes the capability end to end.
namespace {

std::string TempDir(const char* tag) {
  std::string t = std::string(::testing::TempDir()) + "magloc_wizard_" + tag + "_XXXXXX";
  std::vector<char> buf(t.begin(), t.end());
  buf.push_back('\0');
  const char* d = mkdtemp(buf.data());
  return d != nullptr ? std::string(d) : std::string();
}

bool FileNonEmpty(const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) return false;
  std::fseek(f, 0, SEEK_END);
  const long n = std::ftell(f);
  std::fclose(f);
  return n > 0;
}

/// A udpm port of this test process's own (from `base`): another run of the suite on the
/// machine cannot mix in.
std::string OwnLcmUrl(int base) {
  return "udpm://239.255.76.67:" + std::to_string(base + ::getpid() % 10000) + "?ttl=0";
}

TEST(WizardPtyRun, RecordCalibrateErrorAndSimulatedReplayReallyRun) {
  const std::string dir = TempDir("cal");
  ASSERT_FALSE(dir.empty());
  PtySession s(
      {"wizard", "--quick", "--source", "sim", "--runs-dir", dir, "--lcm", OwnLcmUrl(20000)});
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s.Expect(kQ0));
  s.Type("n");
  ASSERT_TRUE(s.Expect(kQ2));
  s.Type("y");
  ASSERT_TRUE(s.Expect("recorded", 120)) << s.output();
  ASSERT_TRUE(s.Expect(kQ4, 120)) << s.output();
  s.Type("y");
  ASSERT_TRUE(s.Expect(kQ5));
  s.Type("o");
  ASSERT_TRUE(s.Expect("position error (mm)", 120)) << s.output();
  ASSERT_TRUE(s.Expect("-> " + dir + "/error.csv", 120)) << s.output();
  ASSERT_TRUE(s.Expect(kQ14, 60)) << s.output();
  s.Type("y");
  ASSERT_TRUE(s.Expect(kQ15));
  s.Type("y");
  ASSERT_TRUE(s.Expect("replayed", 120)) << s.output();
  ASSERT_TRUE(s.Expect("The same session without the wizard:", 60)) << s.output();
  EXPECT_EQ(s.Wait(), 0) << s.output();
  EXPECT_TRUE(FileNonEmpty(dir + "/calibration.yaml"));
  EXPECT_TRUE(FileNonEmpty(dir + "/error.csv"));
  EXPECT_TRUE(FileNonEmpty(dir + "/calibration_optotrak.lcmlog"));
}

TEST(WizardPtyRun, AllNoLevitatesTheCircleAndRecordsIt) {
  const std::string dir = TempDir("demo");
  ASSERT_FALSE(dir.empty());
  // The claim is the decision tree and the recording, not real time: the demo runs on the
  // simulated clock (--in-process), still published and recorded over udpm.
  PtySession s({"wizard", "--quick", "--in-process", "--source", "sim", "--runs-dir", dir, "--lcm",
                OwnLcmUrl(30000)});
  ASSERT_TRUE(s.ok());
  for (const char* q : {kQ0, kQ2, kQ4, kQ9, kQ14, kQ18}) {
    ASSERT_TRUE(s.Expect(q)) << s.output();
    s.Type("n");
  }
  ASSERT_TRUE(s.Expect("levitation: STABLE", 180)) << s.output();
  ASSERT_TRUE(s.Expect("The same session without the wizard:", 60)) << s.output();
  EXPECT_EQ(s.Wait(), 0) << s.output();
  EXPECT_TRUE(FileNonEmpty(dir + "/levitation_circle.lcmlog"));
}

}  // namespace
