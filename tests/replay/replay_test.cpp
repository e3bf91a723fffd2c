// replay::RunReplay over a log built in memory: the runtime scores the replayed estimates
// against the reference pose and compares them with the live ones by sample time. The
// localizer is a fake that answers the reference pose moved by a known offset, so every figure
// has a value known in advance.
#include "magloc/replay/replay.h"

#include <cmath>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "magloc/bus/channels.h"
#include "magloc/core/rig.h"

namespace magloc::replay {
namespace {

constexpr double kOffset_m = 1e-3;  // the fake localizer's error, along x

MagnetPose PoseAt(const Rig& rig, std::int64_t utime) {
  MagnetPose p;
  const double t_s = 1e-6 * static_cast<double>(utime);
  p.position_m = Eigen::Vector3d(0.01 * std::sin(t_s), 0.005, rig.coil_top_z_m() + 0.04);
  p.direction = Eigen::Vector3d(0.0, 0.0, 1.0);
  return p;
}

class OffsetLocalizer final : public localize::Localizer {
 public:
  explicit OffsetLocalizer(const Rig& rig) : rig_(rig) {}
  std::string name() const override { return "dipole"; }
  localize::PoseEstimate Solve(const localize::LocalizerInput& in) override {
    localize::PoseEstimate e;
    e.utime_sample = in.frame->utime_sample;
    e.pose = PoseAt(rig_, in.frame->utime_sample);
    e.pose.position_m.x() += kOffset_m;
    e.status = localize::EstimateStatus::kOk;
    return e;
  }
  void Reset() override {}

 private:
  Rig rig_;
};

struct Log {
  bus::Recording rec;
  runtime::ReplayStreams streams;
};

// `n` frames 10 ms apart with the reference pose on MAGLOC_TRUTH, and live estimates of the
// dipole localizer: the fake's answers, the one of frame `odd` 2 um further off.
Log MakeLog(const Rig& rig, int n, int odd) {
  Log log;
  log.rec.source = "test";
  for (int k = 0; k < n; ++k) {
    const std::int64_t t = 1000000 + 10000 * static_cast<std::int64_t>(k);
    sensors::RecordedSample s;
    s.utime = t;
    s.frame.Reset(rig.num_sensors(), t);
    s.has_truth = true;
    s.truth = PoseAt(rig, t);
    log.rec.samples.push_back(s);
    log.streams.truth.push_back({t, s.truth});
    localize::PoseEstimate live;
    live.utime_sample = t;
    live.pose = s.truth;
    live.pose.position_m.x() += kOffset_m + (k == odd ? 2e-6 : 0.0);
    live.status = localize::EstimateStatus::kOk;
    log.rec.estimates[bus::channels::PoseChannel("dipole")].push_back(live);
  }
  return log;
}

ReplayIo FakeIo(int* built) {
  ReplayIo io;
  io.localizer = [built](const std::string& algo, const Rig& rig, const sensors::SensorSpec&,
                         const Eigen::MatrixXd&) -> std::unique_ptr<localize::Localizer> {
    EXPECT_EQ(algo, "dipole");
    ++*built;
    return std::make_unique<OffsetLocalizer>(rig);
  };
  return io;
}

TEST(ReplayConfig, ValidateNamesTheFlag) {
  ReplayConfig c;
  EXPECT_EQ(c.Validate(), "");
  c.algo = "kalman";
  EXPECT_EQ(c.Validate().rfind("--algo", 0), 0u);
  c = ReplayConfig();
  c.sensor = "hmc9999";
  EXPECT_EQ(c.Validate().rfind("--sensor", 0), 0u);
  c = ReplayConfig();
  c.speed = 0.0;
  EXPECT_EQ(c.Validate().rfind("--speed", 0), 0u);
  c.fast = true;  // an unpaced replay has no speed
  EXPECT_EQ(c.Validate(), "");
  c.window_ms = -1.0;
  EXPECT_EQ(c.Validate().rfind("--window-ms", 0), 0u);
}

TEST(Replay, ScoresAgainstTheReferenceAndComparesWithTheLiveEstimates) {
  const Rig rig = LoadRig(DefaultRigPath());
  const int n = 50, odd = 17;
  const Log log = MakeLog(rig, n, odd);
  ReplayConfig cfg;
  cfg.log_name = "memory";
  cfg.fast = true;
  int built = 0;
  const ReplayResult r = RunReplay(log.rec, log.streams, rig, cfg, FakeIo(&built));
  EXPECT_EQ(built, 1);
  EXPECT_EQ(r.algo, "dipole");  // "auto" without currents
  EXPECT_EQ(r.sensor, "hmc5983");
  EXPECT_EQ(r.reference_channel, bus::channels::kTruth);
  EXPECT_EQ(r.frames, n);
  EXPECT_EQ(r.converged, n);
  ASSERT_TRUE(r.scored);
  EXPECT_EQ(r.error.failed, 0);
  EXPECT_NEAR(r.error.mean_position_error_m, kOffset_m, 1e-9);
  EXPECT_NEAR(r.error.max_position_error_m, kOffset_m, 1e-9);
  ASSERT_TRUE(r.live.has_value());
  EXPECT_EQ(r.live->matched, n);
  EXPECT_EQ(r.live->status_differs, 0);
  EXPECT_NEAR(r.live->max_position_difference_m, 2e-6, 1e-9);
}

TEST(Replay, AsLiveSolvesOnlyTheFramesTheLiveLocalizerSolved) {
  const Rig rig = LoadRig(DefaultRigPath());
  Log log = MakeLog(rig, 40, -1);
  auto& live = log.rec.estimates[bus::channels::PoseChannel("dipole")];
  live.erase(live.begin() + 10, live.begin() + 20);  // the live thread skipped ten frames
  ReplayConfig cfg;
  cfg.log_name = "memory";
  cfg.fast = true;
  cfg.as_live = true;
  int built = 0;
  const ReplayResult r = RunReplay(log.rec, log.streams, rig, cfg, FakeIo(&built));
  EXPECT_EQ(r.frames, 30);
  EXPECT_EQ(r.live_skipped, 10);
  ASSERT_TRUE(r.live.has_value());
  EXPECT_EQ(r.live->matched, 30);
  EXPECT_NEAR(r.live->max_position_difference_m, 0.0, 1e-12);
}

TEST(Replay, RefusesWhatTheLogCannotGive) {
  const Rig rig = LoadRig(DefaultRigPath());
  Log log = MakeLog(rig, 5, -1);
  int built = 0;
  ReplayConfig cfg;
  cfg.log_name = "memory";
  cfg.fast = true;
  cfg.algo = "bogus";
  EXPECT_THROW(RunReplay(log.rec, log.streams, rig, cfg, FakeIo(&built)), std::invalid_argument);
  cfg.algo = "dipole";
  cfg.as_live = true;
  log.rec.estimates.clear();
  EXPECT_THROW(RunReplay(log.rec, log.streams, rig, cfg, FakeIo(&built)), std::invalid_argument);
  EXPECT_EQ(built, 0);  // refused before any localizer was built
}

}  // namespace
}  // namespace magloc::replay
