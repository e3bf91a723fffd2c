// sim::RecordSession and sim::SimulateBoardCoilTest: what `record --source sim` and `coil-test
// --source sim` write, read back through the log reader, against the truth they were made from.
#include "magloc/sim/session_recording.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "magloc/bus/recording.h"
#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sim/in_place_coil_test.h"

namespace magloc::sim {
namespace {

std::string TempLog(const std::string& name) { return testing::TempDir() + "/" + name; }

SessionRecordingConfig Session(calib::SessionPath path, double duration_s, double rate_hz) {
  SessionRecordingConfig c;
  c.session.path = path;
  c.session.duration_s = duration_s;
  c.session.rate_hz = rate_hz;
  c.session.seed = 4;
  return c;
}

TEST(WanderingCurrents, AreSeededSmoothAndWithinTheAmplitude) {
  const auto a = WanderingCurrents(27, 0.3, 7), b = WanderingCurrents(27, 0.3, 7),
             c = WanderingCurrents(27, 0.3, 8);
  double max_abs = 0.0;
  for (double t = 0.0; t < 20.0; t += 0.01) {
    const Eigen::VectorXd ia = a(t);
    ASSERT_EQ(ia.size(), 27);
    EXPECT_EQ(ia, b(t));
    max_abs = std::max(max_abs, ia.cwiseAbs().maxCoeff());
    // Two sinusoids of at most 0.6 Hz: |dI/dt| <= 2 pi 0.6 Hz x 0.3 A.
    EXPECT_LE((a(t + 1e-3) - ia).cwiseAbs().maxCoeff() / 1e-3, 2 * M_PI * 0.6 * 0.3 + 1e-9);
  }
  EXPECT_LE(max_abs, 0.3 + 1e-12);
  EXPECT_GT(max_abs, 0.15);  // the sum reaches a good part of its peak in 20 s
  EXPECT_NE(a(1.0), c(1.0));
}

TEST(RecordSession, WritesEveryFrameWithTheTrackersPoseAndNoCurrentsWithTheCoilsOff) {
  const Rig rig = LoadRig(DefaultRigPath());
  const std::string path = TempLog("session_optotrak.lcmlog");
  SessionRecording r;
  {
    bus::LogWriter w(path);
    r = RecordSession(rig, Session(calib::SessionPath::kOptotrak, 2.0, 50.0), nullptr, &w);
    w.Close();
  }
  EXPECT_EQ(r.tracker, "optotrak");
  EXPECT_NEAR(static_cast<double>(r.frames), 100.0, 1.0);
  const bus::Recording rec = bus::LoadRecording(path);
  ASSERT_EQ(static_cast<long>(rec.samples.size()), r.frames);
  EXPECT_EQ(rec.truth_channel, "MAGLOC_POSE_OPTOTRAK");
  EXPECT_FALSE(rec.has_currents());
  EXPECT_TRUE(rec.report.complete);
  for (const auto& s : rec.samples) {
    ASSERT_TRUE(s.has_truth);
    EXPECT_EQ(s.frame.num_sensors, rig.num_sensors());
    // The magnet is above the array, within the workspace.
    EXPECT_GT(s.truth.position_m.z(), rig.sensors.front().position_m.z());
  }
  // Identity errors with seed 0.
  EXPECT_EQ(r.injected.num_sensors(), rig.num_sensors());
  EXPECT_EQ(r.injected.sensors.front().axes[0].offset_T, 0.0);
  EXPECT_TRUE(r.injected.sensors.front().rotation.isZero());
}

TEST(RecordSession, MaglevSessionRecordsTheWanderingCurrentsAndTheLiveMaglevEstimatesConverge) {
  const Rig rig = LoadRig(DefaultRigPath());
  SessionRecordingConfig c = Session(calib::SessionPathByName("maglev"), 1.0, 40.0);
  c.wander_currents = true;
  c.current_amplitude_A = 0.2;
  c.coil_error = ParseCoilModelError("none");
  c.localizer = "maglev";
  const std::string path = TempLog("session_maglev.lcmlog");
  SessionRecording r;
  {
    bus::LogWriter w(path);
    r = RecordSession(rig, c, nullptr, &w);
    w.Close();
  }
  const bus::Recording rec = bus::LoadRecording(path);
  ASSERT_TRUE(rec.has_currents());
  ASSERT_EQ(static_cast<long>(rec.samples.size()), r.frames);
  for (const auto& s : rec.samples) {
    ASSERT_EQ(s.currents_A.size(), rig.num_coils());
    EXPECT_LE(s.currents_A.cwiseAbs().maxCoeff(), 0.2 + 1e-9);
  }
  // Exact coils, ideal sensors: every live fit converges and passes the gates.
  EXPECT_EQ(r.converged, r.frames);
  EXPECT_GE(r.accepted, r.frames - 1);
  ASSERT_EQ(rec.estimates.count("MAGLOC_POSE_MAGLEV"), 1u);
  const auto& est = rec.estimates.at("MAGLOC_POSE_MAGLEV");
  ASSERT_EQ(static_cast<long>(est.size()), r.frames);
  // Against the tracker's pose (0.01 mm noise): well within a millimetre.
  double worst = 0.0;
  for (std::size_t k = 0; k < est.size(); ++k) {
    worst = std::max(worst, (est[k].pose.position_m - rec.samples[k].truth.position_m).norm());
  }
  EXPECT_LT(worst, 1e-3);
}

TEST(RecordSession, BadConfigAndAMismatchedCalibrationAreRefused) {
  const Rig rig = LoadRig(DefaultRigPath());
  SessionRecordingConfig c = Session(calib::SessionPath::kOptotrak, 1.0, 50.0);
  EXPECT_EQ(c.Validate(), "");
  SessionRecordingConfig bad = c;
  bad.session.duration_s = std::nan("");
  EXPECT_NE(bad.Validate().find("--duration"), std::string::npos);
  bad = c;
  bad.session.rate_hz = 1e5;
  EXPECT_NE(bad.Validate().find("--rate"), std::string::npos);
  bad = c;
  bad.localizer = "maglev";  // coils off
  EXPECT_NE(bad.Validate().find("needs coil currents"), std::string::npos);
  bad = c;
  bad.localizer = "kalman";
  EXPECT_NE(bad.Validate().find("--localizer"), std::string::npos);
  bad = c;
  bad.current_amplitude_A = -1.0;
  EXPECT_NE(bad.Validate().find("--current-amplitude"), std::string::npos);
  const std::string path = TempLog("session_refused.lcmlog");
  bus::LogWriter w(path);
  EXPECT_THROW(RecordSession(rig, bad, nullptr, &w), std::invalid_argument);
  const calib::ArrayCalibration three = calib::ArrayCalibration::Identity(3);
  EXPECT_THROW(RecordSession(rig, c, &three, &w), std::invalid_argument);
  EXPECT_EQ(w.events_written(), 0);
}

TEST(SimulateBoardCoilTest, PlantIsTheRigPerturbedByTheCoilError) {
  const Rig rig = LoadRig(DefaultRigPath());
  const Eigen::MatrixXd nominal_G =
      physics::GainMatrix(rig, physics::MakeCoilArray(rig, physics::CoilModelKind::kExact));
  BoardCoilTestConfig c;
  c.frames_per_step = 1;
  c.coil_error = ParseCoilModelError("none");
  const BoardCoilTestRun exact = SimulateBoardCoilTest(rig, c);
  EXPECT_EQ(exact.plant_G, nominal_G);
  ASSERT_FALSE(exact.samples.empty());
  for (const auto& s : exact.samples) ASSERT_EQ(s.currents_A.size(), rig.num_coils());
  c.coil_error = ParseCoilModelError("realistic");
  const BoardCoilTestRun perturbed = SimulateBoardCoilTest(rig, c);
  ASSERT_EQ(perturbed.plant_coils.size(), rig.coils.size());
  const double rel = (perturbed.plant_G - nominal_G).cwiseAbs().sum() / nominal_G.cwiseAbs().sum();
  EXPECT_GT(rel, 1e-3);  // realistic: 2 % gains, 0.5 mm centres
  EXPECT_LT(rel, 0.2);
  EXPECT_EQ(perturbed.samples.size(), exact.samples.size());
  c.frames_per_step = 0;
  EXPECT_THROW(SimulateBoardCoilTest(rig, c), std::invalid_argument);
}

}  // namespace
}  // namespace magloc::sim
