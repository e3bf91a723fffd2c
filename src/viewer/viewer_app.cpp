#include "magloc/viewer/viewer_app.h"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <memory>
#include <thread>

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include "magloc/viewer/renderer.h"
#include "magloc/viewer/sources.h"

namespace magloc::viewer {

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string TimestampedName() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "viewer-%Y%m%d-%H%M%S.png", &tm);
  return buf;
}

int RunHeadless(const Rig& rig, const ViewerOptions& o) {
  // The display first: fail at once (not after --wait) when there is none.
  Renderer renderer(rig, false, o.width, o.height, "magloc viewer");
  ViewerState state;
  SessionInfo session;
  if (!o.replay_path.empty()) {
    LogReplay replay(o.replay_path);
    replay.SeekTo(o.at_s < 0.0 ? replay.duration_s() : o.at_s);
    state = replay.state();
    session.replay = true;
    session.replay_time_s = replay.time_s();
    session.replay_duration_s = replay.duration_s();
    session.session_s = replay.time_s();
    session.paused = true;
    // The viewer's own rate in a headless shot is not meaningful; show the log's frame rate.
  } else {
    LiveReceiver live(o.lcm_url);
    std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, o.wait_s)));
    state = live.Snapshot();
    session.session_s = o.wait_s;
  }
  ViewSettings settings;
  session.viewer_frames = 1;
  const Image image = renderer.RenderOffscreen(state, &settings, session, o.width, o.height);
  std::string error;
  if (!WritePng(o.screenshot_path, image, &error)) throw std::runtime_error(error);
  std::printf("wrote %s (%dx%d, %s, %lld messages, %zu localizers)\n", o.screenshot_path.c_str(),
              image.width, image.height, state.source_label.c_str(),
              static_cast<long long>(state.messages), state.poses.size());
  return 0;
}

int RunInteractive(const Rig& rig, const ViewerOptions& o) {
  std::unique_ptr<LogReplay> replay;
  std::unique_ptr<LiveReceiver> live;
  if (!o.replay_path.empty()) {
    replay = std::make_unique<LogReplay>(o.replay_path);
    if (o.at_s > 0.0) replay->SeekTo(o.at_s);
  } else {
    live = std::make_unique<LiveReceiver>(o.lcm_url);
  }
  Renderer renderer(rig, true, o.width, o.height, "magloc viewer");
  ViewSettings settings;
  SessionInfo session;
  session.replay = replay != nullptr;
  session.replay_speed = o.speed > 0.0 ? o.speed : 1.0;
  session.paused = o.paused;
  double play_time = replay ? replay->time_s() : 0.0;
  const Clock::time_point start = Clock::now();
  Clock::time_point last = start;
  Clock::time_point rate_window = start;
  std::int64_t window_frames = 0;
  bool shoot = false;
  Clock::time_point status_until = start;
  ViewerState live_state;

  while (glfwWindowShouldClose(renderer.window()) == 0) {
    glfwPollEvents();
    const Clock::time_point now = Clock::now();
    const double dt = std::chrono::duration<double>(now - last).count();
    last = now;
    const bool last_frame = o.duration_s >= 0.0 && SecondsSince(start) > o.duration_s;
    if (last_frame && !o.exit_screenshot_path.empty()) shoot = true;
    if (replay) {
      if (!session.paused) {
        play_time += dt * session.replay_speed;
        if (play_time >= replay->duration_s()) {
          play_time = replay->duration_s();
          session.paused = true;
        }
        replay->SeekTo(play_time);
      }
      session.replay_time_s = replay->time_s();
      session.replay_duration_s = replay->duration_s();
      session.session_s = replay->time_s();
    } else {
      live_state = live->Snapshot();  // the latest state only; older messages were overwritten
      session.session_s = SecondsSince(start);
    }
    ++window_frames;
    ++session.viewer_frames;
    const double wdt = std::chrono::duration<double>(now - rate_window).count();
    if (wdt >= 1.0) {
      session.viewer_fps = static_cast<double>(window_frames) / wdt;
      window_frames = 0;
      rate_window = now;
    }
    if (now > status_until) session.status_line.clear();

    Image capture;
    const ViewerState& state = replay ? replay->state() : live_state;
    const UiRequests req = renderer.RenderToWindow(state, &settings, session, shoot ? &capture : nullptr);
    if (shoot) {
      shoot = false;
      const std::string name = last_frame && !o.exit_screenshot_path.empty()
                                   ? o.exit_screenshot_path
                                   : TimestampedName();
      std::string error;
      session.status_line = WritePng(name, capture, &error) ? "saved " + name : error;
      std::fprintf(stderr, "magloc viewer: %s\n", session.status_line.c_str());
      status_until = Clock::now() + std::chrono::seconds(4);
    }
    if (req.quit || last_frame) break;
    if (req.screenshot) shoot = true;
    if (replay) {
      if (req.toggle_pause) {
        session.paused = !session.paused;
        if (!session.paused && replay->time_s() >= replay->duration_s()) {
          replay->SeekTo(0.0);
          play_time = 0.0;
        }
      }
      if (req.speed > 0.0) session.replay_speed = req.speed;
      if (req.step) {
        session.paused = true;
        replay->Step();
        play_time = replay->time_s();
      }
      if (req.seek) {
        replay->SeekTo(req.seek_to_s);
        play_time = replay->time_s();
      }
    }
  }
  return 0;
}

}  // namespace

int RunViewer(const Rig& rig, const ViewerOptions& options) {
  if (!options.screenshot_path.empty()) return RunHeadless(rig, options);
  return RunInteractive(rig, options);
}

}  // namespace magloc::viewer
