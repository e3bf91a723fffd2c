// The viewer's rendering core: one frame of Figure 3-14 (section 3.8.2) from a ViewerState.
//
// In:  the rig (sensor sites, coils: configuration, not bus data), a ViewerState (latest bus
//      messages), ViewSettings (layers, zoom/pan, field-line scale) and SessionInfo (clock,
//      rates, replay position).
// Out: RGBA pixels (RenderOffscreen), or the same frame drawn into the window (the interactive
//      loop in viewer_app.h).
// The scene is drawn with Dear ImGui draw lists on an OpenGL 3.3 core context (GLFW); text,
// statistics, legend, controls and help are ImGui windows. Off-screen frames go to a
// framebuffer object of any size, so a hidden GLFW window (Xvfb + Mesa is enough) suffices.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "magloc/core/rig.h"
#include "magloc/viewer/projection.h"
#include "magloc/viewer/viewer_state.h"

struct GLFWwindow;
struct ImGuiContext;

namespace magloc::viewer {

/// No display, or no OpenGL 3.3 context could be created.
class DisplayError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Layers {
  bool sensors = true;
  bool field = true;
  bool coils = true;
  bool estimates = true;
  bool truth = true;
  bool grid = true;
  bool workspace = true;
  bool stats = true;
  bool legend = true;
  bool controls = true;  ///< Interactive only.
  bool help = false;     ///< Interactive only ('h').
};

struct ViewSettings {
  Layers layers;
  std::array<ViewTransform, 3> transforms;
  /// Field lines: length = gain * |B| (mm per gauss). With auto_field_gain the gain follows the
  /// frame so that the 90th-percentile sensor gets 0.8 * field_max_mm.
  bool auto_field_gain = true;
  double field_gain_mm_per_gauss = 0.5;
  double field_max_mm = 26.0;
  double field_min_mm = 2.5;          ///< Shorter than this: direction-only blue line.
  double direction_only_mm = 7.0;
  double estimate_line_mm = 16.0;     ///< Length of an estimate's direction line.
  std::map<std::string, bool> hidden;  ///< Localizers (and "TRUTH") switched off by the user.
};

/// What the frame shows about the session besides the bus state.
struct SessionInfo {
  double session_s = 0.0;        ///< Time since start (live: wall clock; replay: log time).
  double viewer_fps = 0.0;       ///< Frames drawn per second by the viewer.
  std::int64_t viewer_frames = 0;
  bool replay = false;
  double replay_time_s = 0.0;
  double replay_duration_s = 0.0;
  double replay_speed = 1.0;
  bool paused = false;
  std::string status_line;       ///< Transient message ("saved shot.png").
};

/// Requests from the controls window back to the interactive loop.
struct UiRequests {
  bool toggle_pause = false;
  bool step = false;
  bool seek = false;
  double seek_to_s = 0.0;
  double speed = 0.0;            ///< > 0: new replay speed.
  bool screenshot = false;
  bool reset_views = false;
  bool quit = false;
};

/// RGBA8 pixels, rows top to bottom.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgba;
  const std::uint8_t* At(int x, int y) const {
    return &rgba[4 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                      static_cast<std::size_t>(x))];
  }
};

/// Writes `image` as PNG. Returns false (and fills *error) on failure.
bool WritePng(const std::string& path, const Image& image, std::string* error);

class Renderer {
 public:
  /// Opens a GLFW window (hidden unless `visible`) with an OpenGL 3.3 core context and a Dear
  /// ImGui context on it. @throws DisplayError when there is no display or no such context.
  Renderer(const Rig& rig, bool visible, int width, int height, const std::string& title);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Renders one frame of width x height pixels into an off-screen framebuffer and reads it
  /// back. Deterministic for a given input (no clocks read).
  Image RenderOffscreen(const ViewerState& state, ViewSettings* settings,
                        const SessionInfo& session, int width, int height);

  /// Interactive: starts a frame on the window (polls nothing; the caller polls GLFW events),
  /// draws it with controls and input handling, and presents it. Returns the user's requests.
  /// With `capture` non-null, the frame is also read back into *capture before presenting.
  UiRequests RenderToWindow(const ViewerState& state, ViewSettings* settings,
                            const SessionInfo& session, Image* capture);

  GLFWwindow* window() const { return window_; }
  const SceneBounds& bounds() const { return bounds_; }
  /// The panels of the last frame drawn (for tests and mouse handling).
  const std::array<Panel, 3>& panels() const { return panels_; }

 private:
  void BuildFrame(const ViewerState& state, ViewSettings* settings, const SessionInfo& session,
                  double width, double height, bool interactive, UiRequests* requests);

  Rig rig_;
  SceneBounds bounds_;
  GLFWwindow* window_ = nullptr;
  ImGuiContext* imgui_ = nullptr;
  bool glfw_backend_ = false;
  std::array<Panel, 3> panels_{};
  // Off-screen framebuffer (re-created when the size changes).
  unsigned fbo_ = 0;
  unsigned colour_rb_ = 0;
  int fbo_width_ = 0;
  int fbo_height_ = 0;
  double overlay_bottom_px_ = 130.0;  ///< Bottom of the stats/legend overlays, last frame.
  // Mouse drag state for panning.
  int drag_panel_ = -1;
};

}  // namespace magloc::viewer
