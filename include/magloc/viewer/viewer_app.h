// The viewer as a program: an interactive window following a live bus or replaying a log, or
// one headless frame written to a PNG (`magloc viewer --replay LOG --screenshot out.png`).
#pragma once

#include <string>

#include "magloc/core/rig.h"

namespace magloc::viewer {

struct ViewerOptions {
  std::string replay_path;      ///< Non-empty: replay this LCM log; else live on lcm_url.
  std::string lcm_url;          ///< Live LCM provider.
  std::string screenshot_path;  ///< Non-empty: render one frame off-screen to this PNG and exit.
  double at_s = -1.0;           ///< Replay time of the headless frame (< 0: the end of the log).
  double wait_s = 2.0;          ///< Live headless frame: listen this long first.
  int width = 1560;
  int height = 660;
  double speed = 1.0;           ///< Initial replay speed.
  bool paused = false;          ///< Start the replay paused.
  double duration_s = -1.0;     ///< Interactive: quit after this long (< 0: never).
  std::string exit_screenshot_path;  ///< Interactive: save the last window frame here on quit.
};

/// Runs the viewer. Returns 0. @throws DisplayError (no display / no GL 3.3) or SourceError
/// (unreadable log, bad LCM URL), std::runtime_error when the PNG cannot be written.
int RunViewer(const Rig& rig, const ViewerOptions& options);

}  // namespace magloc::viewer
