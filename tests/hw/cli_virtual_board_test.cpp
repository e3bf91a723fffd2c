// The done-when, as a person would type it: `magloc virtual-board --link PATH` in one process,
// `magloc sensors --source serial:PATH --stream --json` in another; 16 live readings per line
// matching the simulated field; SIGTERM stops the board cleanly and removes the link; then a
// missing device is one clear line and exit status 1.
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

#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/physics/dipole.h"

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

TEST(CliVirtualBoard, StreamJsonMatchesTheSimulation) {
  char dir[] = "/tmp/magloc_cli_XXXXXX";
  ASSERT_NE(::mkdtemp(dir), nullptr);
  const std::string link = std::string(dir) + "/due";
  std::vector<std::string> args = {MAGLOC_BIN, "virtual-board", "--link", link, "--magnet",
                                   "5,10,75,0,0.5,1", "--no-self-test"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t board = 0;
  ASSERT_EQ(::posix_spawn(&board, MAGLOC_BIN, nullptr, nullptr, argv.data(), environ), 0);
  struct stat st {};
  for (int i = 0; i < 100 && ::lstat(link.c_str(), &st) != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_EQ(::lstat(link.c_str(), &st), 0) << "the board never made its link";

  int status = 0;
  const auto t0 = std::chrono::steady_clock::now();
  const std::string out = Shell(std::string(MAGLOC_BIN) + " sensors --source serial:" + link +
                                  " --stream --json --frames 160 2>/dev/null",
                              &status);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(WEXITSTATUS(status), 0);

  const Rig rig = LoadRig(DefaultRigPath());
  const Eigen::Vector3d p(5e-3, 10e-3, 75e-3);
  const Eigen::Vector3d m = rig.magnet.Moment_Am2() * Eigen::Vector3d(0, 0.5, 1).normalized();
  int lines = 0;
  size_t pos = 0;
  while (pos < out.size()) {
    const size_t nl = out.find('\n', pos);
    const std::string line = out.substr(pos, nl - pos);
    pos = nl == std::string::npos ? out.size() : nl + 1;
    const nlohmann::json j = nlohmann::json::parse(line);
    EXPECT_EQ(j["frame"].get<int>(), lines);
    ASSERT_EQ(j["sensors"].size(), 16u);
    for (int s = 0; s < 16; ++s) {
      const nlohmann::json& e = j["sensors"][static_cast<size_t>(s)];
      EXPECT_EQ(e["index"].get<int>(), s);
      const Eigen::Vector3d at = rig.sensors[static_cast<size_t>(s)].position_m;
      const Eigen::Vector3d b = physics::DipoleField(m, p, at) * kGaussPerTesla;
      for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(e["field_gauss"][static_cast<size_t>(a)].get<double>(), b[a], 1.0 / 230.0)
            << "frame " << lines << " sensor " << s << " axis " << a;
      }
    }
    EXPECT_EQ(j["faults"]["garbage_bytes"].get<int>(), 0);
    ++lines;
  }
  EXPECT_EQ(lines, 160);
  // 160 frames at ~160 Hz, plus start-up; generous for a loaded machine.
  EXPECT_LT(seconds, 4.0);

  ASSERT_EQ(::kill(board, SIGTERM), 0);
  int board_status = 0;
  ASSERT_EQ(::waitpid(board, &board_status, 0), board);
  EXPECT_TRUE(WIFEXITED(board_status));
  EXPECT_EQ(WEXITSTATUS(board_status), 0);
  EXPECT_NE(::lstat(link.c_str(), &st), 0) << "link not removed";

  // The device is gone: one line on stderr, exit status 1.
  const std::string err = Shell(std::string(MAGLOC_BIN) + " sensors --source serial:" + link +
                                  " --once 2>&1 >/dev/null",
                              &status);
  EXPECT_EQ(WEXITSTATUS(status), 1);
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_NE(err.find("No such file or directory"), std::string::npos) << err;
  ::rmdir(dir);
}

}  // namespace
}  // namespace magloc
