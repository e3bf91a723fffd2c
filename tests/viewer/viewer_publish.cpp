// Test helper: publishes the known scene (known_scene.h) on a live LCM bus, or writes it to a
// log. Used by the live-viewer test as the "second process", and to make demo recordings.
//   viewer_publish --lcm URL [--seconds S] [--rate HZ]
//   viewer_publish --log PATH [--seconds S] [--rate HZ] [--moving]
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>

#include "known_scene.h"

int main(int argc, char** argv) {
  using namespace magloc;
  std::string url, log_path;
  double seconds = 3.0, rate = 50.0;
  bool moving = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "viewer_publish: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--lcm") url = next();
    else if (a == "--log") log_path = next();
    else if (a == "--seconds") seconds = std::stod(next());
    else if (a == "--rate") rate = std::stod(next());
    else if (a == "--moving") moving = true;
    else {
      std::fprintf(stderr, "viewer_publish: unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  const Rig rig = LoadRig(DefaultRigPath());
  if (!log_path.empty()) {
    if (!viewer::testing::WriteKnownLog(log_path, rig, seconds, rate, moving)) {
      std::fprintf(stderr, "viewer_publish: cannot write %s\n", log_path.c_str());
      return 1;
    }
    return 0;
  }
  lcm::LCM bus(url);
  if (!bus.good()) {
    std::fprintf(stderr, "viewer_publish: cannot open %s\n", url.c_str());
    return 1;
  }
  const auto start = std::chrono::steady_clock::now();
  for (int k = 0;; ++k) {
    const double t = k / rate;
    if (t > seconds) break;
    std::this_thread::sleep_until(start + std::chrono::duration<double>(t));
    const std::int64_t ut = static_cast<std::int64_t>(
        std::chrono::duration_cast<std::chrono::microseconds>(
            std::chrono::system_clock::now().time_since_epoch()).count());
    const viewer::testing::KnownScene s = viewer::testing::MakeKnownScene(rig, moving ? t : 0.0);
    const auto frame = viewer::testing::MakeFrame(rig, s, ut, k);
    bus.publish("MAGLOC_FRAME", &frame);
    for (const auto& p : s.poses) {
      const auto m = viewer::testing::MakePose(p, ut, 5);
      bus.publish(p.channel, &m);
    }
    const auto c = viewer::testing::MakeCurrents(s, ut);
    bus.publish("MAGLOC_CURRENTS", &c);
    if (k % 10 == 0) {
      const auto st = viewer::testing::MakeStatus(ut);
      bus.publish("MAGLOC_STATUS", &st);
    }
  }
  return 0;
}
