// `magloc sensors --source serial:PATH --self-test` against `magloc virtual-board` on a real pty,
// as a lab would run it at bring-up: one chip with a weak bias strap, one not fitted. The
// faulty chip is reported as failing with its measured response, the absent one by name, the
// rest pass with the datasheet's nominal response, and the exit status is 1; a healthy board
// gives exit status 0.
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

extern char** environ;

namespace magloc {
namespace {

std::string Shell(const std::string& cmd, int* status) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  *status = ::pclose(p);
  return out;
}

// `magloc virtual-board --link DIR/due EXTRA...`, stopped with SIGTERM when destroyed.
class Board {
 public:
  explicit Board(const std::vector<std::string>& extra) {
    char dir[] = "/tmp/magloc_selftest_XXXXXX";
    if (::mkdtemp(dir) == nullptr) return;
    dir_ = dir;
    link_ = dir_ + "/due";
    std::vector<std::string> args = {MAGLOC_BIN, "virtual-board", "--link", link_};
    args.insert(args.end(), extra.begin(), extra.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (::posix_spawn(&pid_, MAGLOC_BIN, nullptr, nullptr, argv.data(), environ) != 0) pid_ = 0;
    struct stat st {};
    for (int i = 0; i < 100 && ::lstat(link_.c_str(), &st) != 0; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ready_ = ::lstat(link_.c_str(), &st) == 0;
  }
  ~Board() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
    if (!dir_.empty()) ::rmdir(dir_.c_str());
  }
  bool ready() const { return ready_; }
  const std::string& link() const { return link_; }

 private:
  pid_t pid_ = 0;
  std::string dir_;
  std::string link_;
  bool ready_ = false;
};

TEST(CliSelfTest, FaultyAndAbsentChipsOnTheVirtualBoard) {
  // The magnet far away: the self-test wants no saturating field (datasheet).
  Board board({"--magnet", "0,0,400,0,0,1", "--absent", "7", "--faulty-bias", "5"});
  ASSERT_TRUE(board.ready()) << "the board never made its link";
  int status = 0;
  const std::string cmd = std::string(MAGLOC_BIN) + " sensors --source serial:" + board.link() +
                          " --self-test";
  const std::string out = Shell(cmd + " 2>&1", &status);
  EXPECT_EQ(WEXITSTATUS(status), 1) << out;
  EXPECT_NE(out.find("bias-strap self-test at gain 5 (390 LSB/Ga): pass = every axis in "
                     "243..575 LSB"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("     5  FAIL      13"), std::string::npos) << out;
  EXPECT_NE(out.find("     7  absent"), std::string::npos) << out;
  EXPECT_NE(out.find("     0  pass      45"), std::string::npos) << out;
  EXPECT_NE(out.find("self-test: 14 pass, 1 fail, 1 absent (7)"), std::string::npos) << out;
  EXPECT_NE(out.find("magloc: sensors: --self-test: 1 of 15 sensors failed"), std::string::npos)
      << out;

  // The same as JSON: every sensor listed once, the faulty one's response out of the window.
  const std::string js = Shell(cmd + " --json 2>/dev/null", &status);
  EXPECT_EQ(WEXITSTATUS(status), 1);
  const nlohmann::json j = nlohmann::json::parse(js);
  EXPECT_EQ(j["limits_lsb"], nlohmann::json::array({243, 575}));
  ASSERT_EQ(j["sensors"].size(), 16u);
  for (int s = 0; s < 16; ++s) {
    const nlohmann::json& e = j["sensors"][static_cast<size_t>(s)];
    EXPECT_EQ(e["index"].get<int>(), s);
    const std::string want = s == 5 ? "fail" : s == 7 ? "absent" : "pass";
    EXPECT_EQ(e["result"].get<std::string>(), want) << s;
    if (s == 7) continue;
    for (int a = 0; a < 3; ++a) {
      const int v = e["response_lsb"][static_cast<size_t>(a)].get<int>();
      const int nominal = a == 2 ? 421 : 452;
      EXPECT_NEAR(v, s == 5 ? 0.3 * nominal : nominal, 1.5) << s << " " << a;
    }
  }
  EXPECT_EQ(j["failed"].get<int>(), 1);
  EXPECT_EQ(j["absent"], nlohmann::json::array({7}));
}

TEST(CliSelfTest, HealthyBoardPasses) {
  Board board({"--magnet", "0,0,400,0,0,1", "--no-self-test"});
  ASSERT_TRUE(board.ready());
  int status = 0;
  const std::string out = Shell(std::string(MAGLOC_BIN) + " sensors --source serial:" +
                                    board.link() + " --self-test 2>&1",
                                &status);
  EXPECT_EQ(WEXITSTATUS(status), 0) << out;
  EXPECT_NE(out.find("self-test: 16 pass, 0 fail, 0 absent\n"), std::string::npos) << out;
}

TEST(CliSelfTest, BadFlagIsAUsageError) {
  int status = 0;
  const std::string out = Shell(std::string(MAGLOC_BIN) +
                                    " virtual-board --link /tmp/unused --faulty-bias 16 2>&1",
                                &status);
  EXPECT_EQ(WEXITSTATUS(status), 2) << out;
  EXPECT_NE(out.find("--faulty-bias: '16' is not a sensor index 0..15"), std::string::npos) << out;
  const std::string both = Shell(std::string(MAGLOC_BIN) +
                                     " sensors --source serial:/nonexistent --self-test --once "
                                     "2>&1",
                                 &status);
  EXPECT_EQ(WEXITSTATUS(status), 2) << both;
}

}  // namespace
}  // namespace magloc
