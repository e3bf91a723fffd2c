// The done-when, as a person would type it: `magloc virtual-board --link PATH` in one process,
// `magloc sensors --source serial:PATH --stream --json` in another; 16 live readings per line
// matching the simulated field; SIGTERM stops the board cleanly and removes the link; then a
// missing device is one clear line and exit status 1.
#include <algorithm>
#include <chrono>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"
#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/physics/dipole.h"

namespace magloc {
namespace {

TEST(CliVirtualBoard, StreamJsonMatchesTheSimulation) {
  test::TempDir dir("magloc_cli_");
  ASSERT_TRUE(dir.ok());
  const std::string link = dir.Path("due");
  test::ChildProcess board({MAGLOC_BIN, "virtual-board", "--link", link, "--magnet",
                            "5,10,75,0,0.5,1", "--no-self-test"});
  ASSERT_TRUE(board.ok());
  ASSERT_TRUE(test::WaitForPath(link)) << "the board never made its link";

  const auto t0 = std::chrono::steady_clock::now();
  const test::CliResult run =
      test::RunShell(std::string(MAGLOC_BIN) + " sensors --source serial:" + link +
                     " --stream --json --frames 160");
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(run.status, 0) << run.err;
  const std::string& out = run.out;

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
  // 160 frames at ~160 Hz take about a second; the bound only says the stream never stalled
  // (the rate itself is not this test's claim, and a loaded machine must not fail it).
  EXPECT_LT(seconds, 60.0);

  EXPECT_EQ(board.Stop(), 0) << "the board did not stop cleanly on SIGTERM";
  EXPECT_FALSE(test::PathExists(link)) << "link not removed";

  // The device is gone: one line on stderr, exit status 1.
  const test::CliResult gone = test::RunMagloc("sensors --source serial:" + link + " --once");
  EXPECT_EQ(gone.status, 1);
  EXPECT_EQ(std::count(gone.err.begin(), gone.err.end(), '\n'), 1) << gone.err;
  EXPECT_NE(gone.err.find("No such file or directory"), std::string::npos) << gone.err;
}

}  // namespace
}  // namespace magloc
