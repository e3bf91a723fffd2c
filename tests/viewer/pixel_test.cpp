// The viewer's pixels, rendered with real OpenGL (Mesa under Xvfb; ctest runs this binary under
// xvfb-run): a known recording is replayed and drawn, and the image is checked where the scene
// says things must be — coil squares red/blue/grey by the sign of their current, each
// estimate's dot at its projected pose, sensor dots at the sensors' projected positions. Then
// the same through the `magloc viewer` command line (PNG written and read back), its clear
// failure without a display, and a live viewer following a second process over udpm.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <stb_image.h>

#include "known_scene.h"
#include "magloc/viewer/renderer.h"
#include "magloc/viewer/sources.h"

namespace magloc::viewer {
namespace {

struct Px {
  int r, g, b;
};

Px At(const Image& im, double x, double y) {
  const int xi = static_cast<int>(std::lround(x)), yi = static_cast<int>(std::lround(y));
  if (xi < 0 || yi < 0 || xi >= im.width || yi >= im.height) return {-1, -1, -1};
  const std::uint8_t* p = im.At(xi, yi);
  return {p[0], p[1], p[2]};
}

enum class Tone { kRed, kBlue, kGrey, kOther };

Tone Classify(const Px& p) {
  if (p.r > p.g + 60 && p.r > p.b + 60) return Tone::kRed;
  if (p.b > p.r + 60 && p.b > p.g + 30) return Tone::kBlue;
  if (std::abs(p.r - p.g) < 14 && std::abs(p.g - p.b) < 14 && p.r > 150 && p.r < 235)
    return Tone::kGrey;
  return Tone::kOther;
}

const char* Name(Tone t) {
  switch (t) {
    case Tone::kRed: return "red";
    case Tone::kBlue: return "blue";
    case Tone::kGrey: return "grey";
    default: return "other";
  }
}

Tone Expected(double current_A) {
  if (current_A > 0) return Tone::kRed;
  if (current_A < 0) return Tone::kBlue;
  return Tone::kGrey;
}

/// The tone most pixels in the square [c - h, c + h]^2 have.
Tone Majority(const Image& im, const Eigen::Vector2d& c, double h, int* votes = nullptr) {
  std::array<int, 4> n{};
  for (double dy = -h; dy <= h; dy += 1.0) {
    for (double dx = -h; dx <= h; dx += 1.0) ++n[static_cast<int>(Classify(At(im, c.x() + dx, c.y() + dy)))];
  }
  int best = 0;
  for (int i = 1; i < 4; ++i) if (n[i] > n[best]) best = i;
  if (votes != nullptr) *votes = n[best];
  return static_cast<Tone>(best);
}

bool Near(const Px& p, const Rgba& c, int tol) {
  return std::abs(p.r - static_cast<int>(std::lround(255 * c.r))) <= tol &&
         std::abs(p.g - static_cast<int>(std::lround(255 * c.g))) <= tol &&
         std::abs(p.b - static_cast<int>(std::lround(255 * c.b))) <= tol;
}

int ExitStatus(int system_result) {
  return WIFEXITED(system_result) ? WEXITSTATUS(system_result) : -1;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class ViewerPixelTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char tmpl[] = "/tmp/magloc_viewer_pixels_XXXXXX";
    dir_ = mkdtemp(tmpl);
    rig_ = new Rig(LoadRig(DefaultRigPath()));
    log_ = dir_ + "/known.lcmlog";
    ASSERT_TRUE(testing::WriteKnownLog(log_, *rig_, 1.0, 50.0));
  }
  static void TearDownTestSuite() { delete rig_; }
  static std::string dir_;
  static std::string log_;
  static Rig* rig_;
};
std::string ViewerPixelTest::dir_;
std::string ViewerPixelTest::log_;
Rig* ViewerPixelTest::rig_ = nullptr;

TEST_F(ViewerPixelTest, KnownRecordingDrawsWhereTheSceneSays) {
  ASSERT_NE(std::getenv("DISPLAY"), nullptr) << "run under xvfb-run (ctest does)";
  LogReplay replay(log_);
  replay.SeekTo(replay.duration_s());
  const ViewerState& state = replay.state();
  ASSERT_TRUE(state.currents.have);
  ASSERT_EQ(state.poses.size(), 2u);

  Renderer renderer(*rig_, false, 1500, 640, "viewer test");
  ViewSettings settings;
  SessionInfo session;
  session.replay = true;
  const Image im = renderer.RenderOffscreen(state, &settings, session, 1500, 640);
  ASSERT_EQ(im.width, 1500);
  ASSERT_EQ(im.height, 640);
  std::string error;
  ASSERT_TRUE(WritePng(dir_ + "/known.png", im, &error)) << error;
  std::printf("image: %s/known.png\n", dir_.c_str());
  const auto& panels = renderer.panels();
  ASSERT_EQ(panels[0].view, View::kXY);
  ASSERT_EQ(panels[1].view, View::kXZ);
  ASSERT_EQ(panels[2].view, View::kYZ);
  EXPECT_LT(panels[0].rect.x + panels[0].rect.width, panels[1].rect.x);
  EXPECT_LT(panels[1].rect.x + panels[1].rect.width, panels[2].rect.x);
  // To scale: one px/mm for all three.
  EXPECT_DOUBLE_EQ(panels[0].px_per_mm, panels[1].px_per_mm);
  EXPECT_DOUBLE_EQ(panels[1].px_per_mm, panels[2].px_per_mm);

  // Coils in the top view: every square's inner half has the tone of its current's sign.
  const Panel& xy = panels[0];
  int plus = 0, minus = 0, zero = 0;
  for (int i = 0; i < rig_->num_coils(); ++i) {
    const CoilSpec& c = rig_->coils[static_cast<std::size_t>(i)];
    const double current = testing::KnownCurrent(i, c.current_limit_A);
    const Eigen::Vector2d centre = xy.ToPixel(c.centre_m * 1e3);
    int votes = 0;
    const double h = 0.5 * c.outer_radius_m * 1e3 * xy.px_per_mm;
    const Tone got = Majority(im, centre, h, &votes);
    EXPECT_EQ(Name(got), std::string(Name(Expected(current))))
        << "coil " << i << " (" << current << " A) at pixel " << centre.transpose();
    EXPECT_GT(votes, static_cast<int>(0.6 * (2 * h + 1) * (2 * h + 1))) << "coil " << i;
    (current > 0 ? plus : current < 0 ? minus : zero) += 1;
  }
  EXPECT_GT(plus, 3);
  EXPECT_GT(minus, 3);
  EXPECT_GT(zero, 3);
  // Bolder with magnitude: coil 0 (0.9 limit) is a deeper red than coil 3 (0.2 limit).
  {
    const Px strong = At(im, xy.ToPixel(rig_->coils[0].centre_m * 1e3).x() + 0.4 * 12.5 * xy.px_per_mm,
                         xy.ToPixel(rig_->coils[0].centre_m * 1e3).y());
    const Px faint = At(im, xy.ToPixel(rig_->coils[3].centre_m * 1e3).x() + 0.4 * 12.5 * xy.px_per_mm,
                        xy.ToPixel(rig_->coils[3].centre_m * 1e3).y());
    EXPECT_GT(strong.r - strong.g, faint.r - faint.g + 40);
  }
  // Front view: the front row (largest -y, drawn last) shows its own colours.
  const Panel& xz = panels[1];
  for (int i = 23; i <= 26; ++i) {
    const CoilSpec& c = rig_->coils[static_cast<std::size_t>(i)];
    const Eigen::Vector2d centre = xz.ToPixel(c.centre_m * 1e3);
    const double h = 0.4 * c.outer_radius_m * 1e3 * xz.px_per_mm;
    EXPECT_EQ(Name(Majority(im, centre, h)),
              std::string(Name(Expected(testing::KnownCurrent(i, c.current_limit_A)))))
        << "front-view coil " << i;
  }

  // Estimates: a dot of the localizer's colour at the projected pose, in all three views.
  for (const auto& [name, pose] : state.poses) {
    const Rgba want = LocalizerColour(name);
    for (const Panel& p : panels) {
      const Eigen::Vector2d c = p.ToPixel(pose.position_m * 1e3);
      EXPECT_TRUE(Near(At(im, c.x(), c.y()), want, 40))
          << name << " in " << ViewTitle(p.view) << " at " << c.transpose() << ": got "
          << At(im, c.x(), c.y()).r << "," << At(im, c.x(), c.y()).g << "," << At(im, c.x(), c.y()).b;
      // ...and not 20 mm away from it (the dot is a dot).
      const Eigen::Vector2d off = c + Eigen::Vector2d(0.0, 20.0 * p.px_per_mm);
      EXPECT_FALSE(Near(At(im, off.x(), off.y()), want, 40)) << name << " smeared";
    }
  }
  // The truth: a dark ring around its projected position.
  for (const Panel& p : panels) {
    const Eigen::Vector2d c = p.ToPixel(state.truth.position_m * 1e3);
    int dark = 0;
    for (int k = 0; k < 8; ++k) {
      const double a = k * 3.14159265 / 4 + 0.2;
      int darkest = 3 * 255;
      for (double r = 7.0; r <= 10.0; r += 0.5) {
        const Px q = At(im, c.x() + r * std::cos(a), c.y() + r * std::sin(a));
        darkest = std::min(darkest, q.r + q.g + q.b);
      }
      dark += darkest < 3 * 110 ? 1 : 0;
    }
    EXPECT_GE(dark, 5) << "truth ring in " << ViewTitle(p.view);
  }

  // Sensors: blue dots at every sensor's projection in the top view; the XZ and YZ views show
  // the four columns / rows at z = 0.
  const Rgba sensor_blue{25 / 255.0f, 70 / 255.0f, 215 / 255.0f, 1.0f};
  for (int i = 0; i < rig_->num_sensors(); ++i) {
    for (const Panel& p : panels) {
      const Eigen::Vector2d c = p.ToPixel(rig_->sensors[static_cast<std::size_t>(i)].position_m * 1e3);
      EXPECT_TRUE(Near(At(im, c.x(), c.y()), sensor_blue, 35))
          << "sensor " << i << " in " << ViewTitle(p.view) << " at " << c.transpose();
    }
  }
  // Field lines: red along each sensor's projected field (top view), length by magnitude at the
  // gain the frame used; the known scene's saturated sensor wears a gold ring.
  int red_lines = 0, long_lines = 0;
  for (int i = 0; i < rig_->num_sensors(); ++i) {
    Eigen::Vector3d b_gauss;
    for (int k = 0; k < 3; ++k) b_gauss[k] = state.frame.field_T[static_cast<std::size_t>(3 * i + k)] * 1e4;
    const FieldLine fl = FieldLineLength(b_gauss.norm(), settings.field_gain_mm_per_gauss,
                                         settings.field_min_mm, settings.field_max_mm,
                                         settings.direction_only_mm);
    const Eigen::Vector2d c = xy.ToPixel(rig_->sensors[static_cast<std::size_t>(i)].position_m * 1e3);
    const Eigen::Vector2d d = xy.ToPixelOffset(b_gauss.normalized() * fl.length_mm);
    if (!fl.shows_magnitude || d.norm() < 14.0) continue;
    ++long_lines;
    const Px mid = At(im, c.x() + 0.6 * d.x(), c.y() + 0.6 * d.y());
    red_lines += (mid.r > 150 && mid.g < 110 && mid.b < 110) ? 1 : 0;
  }
  EXPECT_GE(long_lines, 8);
  EXPECT_GE(red_lines, long_lines - 1) << "field lines not where the field points";
  {
    const int sat = testing::MakeKnownScene(*rig_).saturated_sensor;
    const Eigen::Vector2d c = xy.ToPixel(rig_->sensors[static_cast<std::size_t>(sat)].position_m * 1e3);
    int gold = 0;
    for (int k = 0; k < 8; ++k) {
      const double a = k * 3.14159265 / 4 + 0.3;
      for (double r = 6.5; r <= 8.5; r += 0.5) {
        const Px q = At(im, c.x() + r * std::cos(a), c.y() + r * std::sin(a));
        if (q.r > 150 && q.g > 110 && q.b < 80) {
          ++gold;
          break;
        }
      }
    }
    EXPECT_GE(gold, 5) << "saturated-axis ring";
    // ...and an unsaturated sensor has none.
    const Eigen::Vector2d c0 = xy.ToPixel(rig_->sensors[0].position_m * 1e3);
    int gold0 = 0;
    for (int k = 0; k < 8; ++k) {
      const double a = k * 3.14159265 / 4 + 0.3;
      const Px q = At(im, c0.x() + 7.5 * std::cos(a), c0.y() + 7.5 * std::sin(a));
      gold0 += (q.r > 150 && q.g > 110 && q.b < 80) ? 1 : 0;
    }
    EXPECT_EQ(gold0, 0);
  }

  // Negative control: the board origin in the top view lies between sensors and coils.
  const Eigen::Vector2d origin = xy.ToPixel(Eigen::Vector3d::Zero());
  EXPECT_FALSE(Near(At(im, origin.x() + 3, origin.y() + 3), sensor_blue, 60));
  EXPECT_EQ(Classify(At(im, origin.x() + 3, origin.y() + 3)), Tone::kOther);
  // The statistics overlay (dark text on white) sits in the top-left corner.
  int dark_text = 0;
  for (int y = 10; y < 60; ++y)
    for (int x = 10; x < 300; ++x) dark_text += (At(im, x, y).r < 90) ? 1 : 0;
  EXPECT_GT(dark_text, 200);
}

TEST_F(ViewerPixelTest, PngRoundTrip) {
  Image im;
  im.width = 7;
  im.height = 3;
  im.rgba.resize(4 * 7 * 3);
  for (std::size_t i = 0; i < im.rgba.size(); ++i) im.rgba[i] = static_cast<std::uint8_t>(i % 4 == 3 ? 255 : i * 7);
  std::string error;
  ASSERT_TRUE(WritePng(dir_ + "/tiny.png", im, &error)) << error;
  int w = 0, h = 0, n = 0;
  unsigned char* data = stbi_load((dir_ + "/tiny.png").c_str(), &w, &h, &n, 4);
  ASSERT_NE(data, nullptr);
  EXPECT_EQ(w, 7);
  EXPECT_EQ(h, 3);
  EXPECT_TRUE(std::equal(im.rgba.begin(), im.rgba.end(), data));
  stbi_image_free(data);
  EXPECT_FALSE(WritePng("/nonexistent-dir/x.png", im, &error));
}

/// Loads a PNG written by the CLI and counts the pixels of each tone.
std::array<int, 4> ToneCounts(const std::string& path, int* w, int* h) {
  std::array<int, 4> counts{};
  int n = 0;
  unsigned char* data = stbi_load(path.c_str(), w, h, &n, 4);
  if (data == nullptr) return counts;
  for (int i = 0; i < *w * *h; ++i) {
    const Px p{data[4 * i], data[4 * i + 1], data[4 * i + 2]};
    ++counts[static_cast<int>(Classify(p))];
  }
  stbi_image_free(data);
  return counts;
}

int CountNear(const std::string& path, const Rgba& c, int tol) {
  int w = 0, h = 0, n = 0, count = 0;
  unsigned char* data = stbi_load(path.c_str(), &w, &h, &n, 4);
  if (data == nullptr) return -1;
  for (int i = 0; i < w * h; ++i) {
    count += Near(Px{data[4 * i], data[4 * i + 1], data[4 * i + 2]}, c, tol) ? 1 : 0;
  }
  stbi_image_free(data);
  return count;
}

TEST_F(ViewerPixelTest, CommandLineScreenshot) {
  const std::string png = dir_ + "/cli.png";
  const std::string cmd = std::string(MAGLOC_BIN) + " viewer --replay " + log_ +
                          " --screenshot " + png + " --at 0.5 --size 1200x520 > " + dir_ +
                          "/cli.out 2>&1";
  ASSERT_EQ(ExitStatus(std::system(cmd.c_str())), 0) << ReadFile(dir_ + "/cli.out");
  int w = 0, h = 0;
  const auto counts = ToneCounts(png, &w, &h);
  EXPECT_EQ(w, 1200);
  EXPECT_EQ(h, 520);
  // 27 coils in three views: plenty of red, blue and grey.
  EXPECT_GT(counts[0], 5000);
  EXPECT_GT(counts[1], 5000);
  EXPECT_GT(counts[2], 3000);
  EXPECT_GT(CountNear(png, LocalizerColour("DIPOLE"), 30), 40);
}

TEST_F(ViewerPixelTest, InteractiveWindowRunsAndCapturesItsFrame) {
  // The on-screen path: a visible GLFW window with the ImGui GLFW backend, replay playing, the
  // last frame read back from the window's back buffer when --duration ends.
  const std::string png = dir_ + "/window.png";
  const std::string cmd = std::string(MAGLOC_BIN) + " viewer --replay " + log_ +
                          " --duration 1.0 --size 1200x520 --exit-screenshot " + png + " > " +
                          dir_ + "/window.out 2>&1";
  ASSERT_EQ(ExitStatus(std::system(cmd.c_str())), 0) << ReadFile(dir_ + "/window.out");
  int w = 0, h = 0;
  const auto counts = ToneCounts(png, &w, &h);
  EXPECT_EQ(w, 1200);
  EXPECT_EQ(h, 520);
  EXPECT_GT(counts[0], 5000);
  EXPECT_GT(counts[1], 5000);
  EXPECT_GT(CountNear(png, LocalizerColour("DIPOLE"), 30), 40);
}

TEST_F(ViewerPixelTest, CommandLineWithoutDisplayFailsClearly) {
  const std::string err = dir_ + "/nodisplay.err";
  const std::string cmd = "env -u DISPLAY -u WAYLAND_DISPLAY " + std::string(MAGLOC_BIN) +
                          " viewer --replay " + log_ + " --screenshot " + dir_ +
                          "/never.png 2> " + err;
  EXPECT_EQ(ExitStatus(std::system(cmd.c_str())), 1);
  EXPECT_NE(ReadFile(err).find("xvfb-run"), std::string::npos) << ReadFile(err);
  EXPECT_NE(access((dir_ + "/never.png").c_str(), F_OK), 0);
  // A missing log is bad usage (exit 2).
  const std::string cmd2 = std::string(MAGLOC_BIN) + " viewer --replay " + dir_ +
                           "/missing.lcmlog --screenshot x.png 2>/dev/null";
  EXPECT_EQ(ExitStatus(std::system(cmd2.c_str())), 2);
}

TEST_F(ViewerPixelTest, LiveViewerFollowsASecondProcess) {
  // Publisher and viewer are separate processes on a real udpm bus (loopback, ttl=0).
  const std::string url = "udpm://239.255.76.67:7695?ttl=0";
  const std::string png = dir_ + "/live.png";
  const std::string pub = std::string(VIEWER_PUBLISH_BIN) + " --lcm '" + url +
                          "' --seconds 4 --rate 50 &";
  ASSERT_EQ(ExitStatus(std::system(pub.c_str())), 0);
  const std::string cmd = std::string(MAGLOC_BIN) + " viewer --lcm '" + url +
                          "' --screenshot " + png + " --wait 1.5 --size 1200x520 > " + dir_ +
                          "/live.out 2>&1";
  ASSERT_EQ(ExitStatus(std::system(cmd.c_str())), 0) << ReadFile(dir_ + "/live.out");
  const std::string out = ReadFile(dir_ + "/live.out");
  EXPECT_NE(out.find("2 localizers"), std::string::npos) << out;
  int w = 0, h = 0;
  const auto counts = ToneCounts(png, &w, &h);
  EXPECT_GT(counts[0], 5000);  // the coils got their currents from the bus
  EXPECT_GT(counts[1], 5000);
  EXPECT_GT(CountNear(png, LocalizerColour("DIPOLE"), 30), 40);
  EXPECT_GT(CountNear(png, LocalizerColour("MAGLEV"), 30), 40);
  std::system("sleep 3");  // let the publisher finish before the suite ends
}

}  // namespace
}  // namespace magloc::viewer
