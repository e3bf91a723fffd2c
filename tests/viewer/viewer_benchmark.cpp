// Viewer costs: folding one bus message into the state (the receive thread's whole job), the
// render thread's snapshot copy, the panel layout, and one off-screen frame (needs a display:
// run under xvfb-run; skipped otherwise).
#include <cstdlib>
#include <vector>

#include <benchmark/benchmark.h>

#include "known_scene.h"
#include "magloc/viewer/projection.h"
#include "magloc/viewer/renderer.h"
#include "magloc/viewer/viewer_state.h"

namespace magloc::viewer {
namespace {

const Rig& TheRig() {
  static const Rig rig = LoadRig(DefaultRigPath());
  return rig;
}

template <typename Msg>
std::vector<std::uint8_t> Encode(const Msg& m) {
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(m.getEncodedSize()));
  m.encode(buf.data(), 0, static_cast<int>(buf.size()));
  return buf;
}

void BM_ApplySensorFrame(benchmark::State& st) {
  const auto scene = testing::MakeKnownScene(TheRig());
  const auto buf = Encode(testing::MakeFrame(TheRig(), scene, 1, 1));
  ViewerState s;
  std::int64_t t = 0;
  for (auto _ : st) {
    ApplyMessage(&s, kChannelFrame, buf.data(), static_cast<int>(buf.size()), t += 6250);
    benchmark::DoNotOptimize(s.frame.sequence);
  }
}
BENCHMARK(BM_ApplySensorFrame);

void BM_ApplyPose(benchmark::State& st) {
  const auto scene = testing::MakeKnownScene(TheRig());
  const auto buf = Encode(testing::MakePose(scene.poses[0], 1, 4));
  ViewerState s;
  std::int64_t t = 0;
  for (auto _ : st) {
    ApplyMessage(&s, "MAGLOC_POSE_DIPOLE", buf.data(), static_cast<int>(buf.size()), t += 1000);
    benchmark::DoNotOptimize(s.poses.size());
  }
}
BENCHMARK(BM_ApplyPose);

void BM_Snapshot(benchmark::State& st) {
  SharedState shared;
  const auto scene = testing::MakeKnownScene(TheRig());
  const auto frame = Encode(testing::MakeFrame(TheRig(), scene, 1, 1));
  shared.Apply(kChannelFrame, frame.data(), static_cast<int>(frame.size()), 1);
  for (const auto& p : scene.poses) {
    const auto b = Encode(testing::MakePose(p, 1, 4));
    shared.Apply(p.channel, b.data(), static_cast<int>(b.size()), 1);
  }
  const auto cur = Encode(testing::MakeCurrents(scene, 1));
  shared.Apply(kChannelCurrents, cur.data(), static_cast<int>(cur.size()), 1);
  for (auto _ : st) {
    ViewerState s = shared.Snapshot();
    benchmark::DoNotOptimize(s.messages);
  }
}
BENCHMARK(BM_Snapshot);

void BM_LayoutPanels(benchmark::State& st) {
  const SceneBounds b = BoundsOfRig(TheRig());
  const std::array<ViewTransform, 3> t{};
  for (auto _ : st) benchmark::DoNotOptimize(LayoutPanels(1560, 660, b, t));
}
BENCHMARK(BM_LayoutPanels);

void BM_RenderOffscreen(benchmark::State& st) {
  if (std::getenv("DISPLAY") == nullptr) {
    st.SkipWithError("no DISPLAY: run under xvfb-run");
    return;
  }
  ViewerState s;
  const auto scene = testing::MakeKnownScene(TheRig());
  const auto frame = Encode(testing::MakeFrame(TheRig(), scene, 1, 1));
  ApplyMessage(&s, kChannelFrame, frame.data(), static_cast<int>(frame.size()), 1);
  for (const auto& p : scene.poses) {
    const auto b = Encode(testing::MakePose(p, 1, 4));
    ApplyMessage(&s, p.channel, b.data(), static_cast<int>(b.size()), 1);
  }
  const auto cur = Encode(testing::MakeCurrents(scene, 1));
  ApplyMessage(&s, kChannelCurrents, cur.data(), static_cast<int>(cur.size()), 1);
  Renderer r(TheRig(), false, 1560, 660, "bench");
  ViewSettings settings;
  SessionInfo session;
  for (auto _ : st) {
    Image im = r.RenderOffscreen(s, &settings, session, 1560, 660);
    benchmark::DoNotOptimize(im.rgba.data());
  }
}
BENCHMARK(BM_RenderOffscreen)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace magloc::viewer

BENCHMARK_MAIN();
