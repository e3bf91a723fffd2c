// `magloc viewer`: the three-projection viewer of section 3.8.2 (Figure 3-14), live over LCM or
// replaying a log, interactive or one headless PNG.
#include <string>

#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

#ifdef MAGLOC_HAVE_VIEWER
#include "magloc/viewer/renderer.h"
#include "magloc/viewer/sources.h"
#include "magloc/viewer/viewer_app.h"
#endif

namespace magloc::app {

#ifdef MAGLOC_HAVE_VIEWER

namespace {

struct ViewerArgs {
  std::string rig_path;
  std::string lcm_url = kDefaultLcmUrl;
  viewer::ViewerOptions options;
  std::string size = "1560x660";
};

void ParseSize(const std::string& text, int* width, int* height) {
  const std::size_t x = text.find('x');
  try {
    if (x == std::string::npos) throw std::invalid_argument("no x");
    std::size_t used = 0;
    *width = std::stoi(text.substr(0, x), &used);
    if (used != x) throw std::invalid_argument("width");
    *height = std::stoi(text.substr(x + 1), &used);
    if (used != text.size() - x - 1) throw std::invalid_argument("height");
  } catch (const std::exception&) {
    throw UsageError("viewer: --size wants WIDTHxHEIGHT, e.g. 1560x660 (got '" + text + "')");
  }
  if (*width < 320 || *height < 240 || *width > 8192 || *height > 8192) {
    throw UsageError("viewer: --size must be between 320x240 and 8192x8192");
  }
}

}  // namespace

void RegisterViewer(CLI::App& root) {
  auto args = std::make_shared<ViewerArgs>();
  CLI::App* cmd = root.add_subcommand(
      "viewer",
      "Three-projection viewer (XY top, XZ front, YZ side) of sensors, coils and magnet "
      "estimates, live over LCM or replaying a log; --screenshot renders one PNG headless");
  AddRigOption(cmd, &args->rig_path);
  AddLcmOption(cmd, &args->lcm_url);
  cmd->add_option("--replay", args->options.replay_path,
                  "Replay this LCM log (lcm-logger format) instead of following the live bus")
      ->check(CLI::ExistingFile);
  cmd->add_option("--screenshot", args->options.screenshot_path,
                  "Render one frame off-screen to this PNG and exit (needs a display or xvfb-run)");
  cmd->add_option("--at", args->options.at_s,
                  "Replay time [s] of the frame (screenshot: default the end of the log; "
                  "interactive: where to start)")
      ->check(NonNegativeNumber(1e9));
  cmd->add_option("--wait", args->options.wait_s,
                  "Live --screenshot: listen this long [s] before rendering")
      ->capture_default_str()
      ->check(NumberInRange(0.0, 600.0));
  cmd->add_option("--size", args->size, "Window / image size WIDTHxHEIGHT [px]")
      ->capture_default_str();
  cmd->add_option("--speed", args->options.speed, "Replay speed (1 = recorded speed)")
      ->capture_default_str()
      ->check(NumberInRange(1.0 / 64.0, 64.0));
  cmd->add_flag("--paused", args->options.paused, "Start the replay paused");
  cmd->add_option("--duration", args->options.duration_s,
                  "Interactive: close the window after this many seconds")
      ->check(NonNegativeNumber(7 * 86400.0));
  cmd->add_option("--exit-screenshot", args->options.exit_screenshot_path,
                  "Interactive: save the window's last frame to this PNG when --duration ends");
  cmd->footer(
      "Keys: h help, space pause, right step, +/- speed, p screenshot, r reset views, 1-7 layers, "
      "q quit. Mouse: wheel zoom, drag pan, double click reset (per projection).\n"
      "Without a display use a virtual X server: xvfb-run -a magloc viewer ...\n"
      "Examples:\n"
      "  magloc viewer                                   # follow the live bus\n"
      "  magloc viewer --replay run.lcmlog --speed 0.5\n"
      "  xvfb-run -a magloc viewer --replay run.lcmlog --screenshot out.png --at 2.5");
  cmd->callback([args] {
    viewer::ViewerOptions o = args->options;
    ParseSize(args->size, &o.width, &o.height);
    o.lcm_url = args->lcm_url;
    const Rig rig = LoadRigOrDefault(args->rig_path);
    try {
      viewer::RunViewer(rig, o);
    } catch (const viewer::DisplayError& e) {
      throw RunError(std::string("viewer: ") + e.what());
    } catch (const viewer::SourceError& e) {
      throw UsageError(std::string("viewer: ") + e.what());
    } catch (const std::runtime_error& e) {
      throw RunError(std::string("viewer: ") + e.what());
    }
  });
}

#else

void RegisterViewer(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("viewer", "Three-projection viewer (not built: MAGLOC_BUILD_VIEWER=OFF)");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("viewer: this build has no viewer (configure with -DMAGLOC_BUILD_VIEWER=ON)"); });
}

#endif

}  // namespace magloc::app
