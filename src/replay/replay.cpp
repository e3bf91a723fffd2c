// Replay of a recorded log (see replay.h).
#include "magloc/replay/replay.h"

#include "magloc/calib/calibrated_sensor_array.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <random>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>

#include "magloc/bus/channels.h"
#include "magloc/bus/log_checks.h"
#include "magloc/calib/calibrated_sensor_array.h"
#include "magloc/calib/sim_session.h"
#include "magloc/core/units.h"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"

namespace magloc::replay {

namespace {

bool IsAlgo(const std::string& a) {
  return a == "dipole" || a == "maglev" || a == "given-orientation";
}

// The sensor named by a frame source "sim NAME" (the runtime's simulated world), or "".
std::string SimSensorOf(const std::string& source) {
  if (source.rfind("sim ", 0) != 0) return "";
  std::string name = source.substr(4);
  try {
    sensors::SensorSpecByName(name);
  } catch (const std::exception&) {
    return "";
  }
  return name;
}

// What the replay's runtime produces, kept for the result, and on the bus or in a log: each
// calibrated frame with the reference pose at its time, and each estimate of `algo`.
class ReplayOutbox final : public runtime::Outbox {
 public:
  ReplayOutbox(std::string algo, std::string frame_source, lcm::LCM* lcm, bus::LogWriter* out,
               runtime::ReplayPoses* reference, std::string reference_channel)
      : algo_(std::move(algo)),
        frame_source_(std::move(frame_source)),
        lcm_(lcm),
        out_(out),
        reference_(reference),
        reference_channel_(std::move(reference_channel)) {}
  void Frame(const sensors::SensorFrame& f, const std::string&) override {
    if (lcm_ == nullptr && out_ == nullptr) return;
    bus::FrameToLcm(f, f.utime_sample, frame_source_, 0, &fmsg_);
    Send(bus::kChannelFrame, f.utime_sample, fmsg_);
    MagnetPose truth;
    if (reference_ != nullptr && reference_->TruthAt(f.utime_sample, &truth)) {
      // The recorded reference pose goes out again on its own channel (viewer, re-recording).
      bus::PoseToLcm(truth, f.utime_sample, f.utime_sample,
                     reference_channel_ == bus::kChannelTruth ? "truth" : "optotrak", &pmsg_);
      Send(reference_channel_, f.utime_sample, pmsg_);
    }
  }
  void Pose(const std::string& source, const localize::PoseEstimate& e) override {
    if (source != algo_) return;
    estimates.push_back(e);
    if (e.status == localize::EstimateStatus::kColdStart) ++cold_starts;
    if (lcm_ == nullptr && out_ == nullptr) return;
    bus::EstimateToLcm(e, e.utime_sample, algo_, 0.0, &pmsg_);
    Send(bus::PoseChannel(algo_), e.utime_sample, pmsg_);
  }
  void Commanded(const control::CoilVector&, std::int64_t, bool) override {}
  void PublishStatus(const Status&) override {}

  std::vector<localize::PoseEstimate> estimates;  ///< The replayed estimates of `algo`.
  long cold_starts = 0;

 private:
  template <typename T>
  void Send(const std::string& channel, std::int64_t utime, const T& msg) {
    if (lcm_ != nullptr) lcm_->publish(channel, &msg);
    if (out_ != nullptr) out_->Write(channel, utime, msg);
  }
  std::string algo_, frame_source_;
  lcm::LCM* lcm_;
  bus::LogWriter* out_;
  runtime::ReplayPoses* reference_;
  std::string reference_channel_;
  lcmt_sensor_frame fmsg_;
  lcmt_magnet_pose pmsg_;
};

LiveComparison CompareWithLive(const std::vector<localize::PoseEstimate>& live,
                               const std::vector<localize::PoseEstimate>& replayed,
                               const std::string& channel) {
  std::map<std::int64_t, const localize::PoseEstimate*> by_time;
  for (const auto& e : replayed) by_time[e.utime_sample] = &e;
  LiveComparison c;
  c.channel = channel;
  c.live_estimates = static_cast<long>(live.size());
  c.replayed_estimates = static_cast<long>(replayed.size());
  for (const auto& l : live) {
    auto it = by_time.find(l.utime_sample);
    if (it == by_time.end()) continue;
    ++c.matched;
    const localize::PoseEstimate& r = *it->second;
    if (r.status != l.status) ++c.status_differs;
    c.max_position_difference_m =
        std::max(c.max_position_difference_m, (r.pose.position_m - l.pose.position_m).norm());
    c.max_direction_difference_rad =
        std::max(c.max_direction_difference_rad, AngleBetween(r.pose.direction, l.pose.direction));
  }
  return c;
}

// Readings regenerated from the reference pose (else the frame's recorded truth) and the
// currents at each frame's time, through the gain matrix `G` when it is not empty.
std::vector<sensors::SensorFrame> SimulatedFrames(const bus::Recording& rec, const Rig& rig,
                                                  const ReplayConfig& cfg,
                                                  runtime::ReplayPoses* reference,
                                                  runtime::ReplayCurrentMonitor* monitor,
                                                  const Eigen::MatrixXd& G) {
  std::vector<sensors::SensorFrame> frames;
  frames.reserve(rec.samples.size());
  std::mt19937_64 rng(cfg.seed);
  sensors::SensorFrame frame;
  Eigen::VectorXd c;
  for (const auto& s : rec.samples) {
    if (!s.has_truth) continue;
    MagnetPose truth = s.truth;
    if (reference != nullptr) reference->TruthAt(s.frame.utime_sample, &truth);
    frame.utime_sample = s.frame.utime_sample;
    calib::SimulateFrame(rig, calib::ArrayCalibration::Identity(rig.num_sensors()), &truth,
                         Eigen::VectorXd(), nullptr, cfg.simulated_noise_T, 0.0, 0, &rng, &frame);
    frame.utime_sample = s.frame.utime_sample;
    frame.window_us = 0;
    if (G.size() > 0 && monitor->Currents(frame.utime_sample, frame.utime_sample, &c) &&
        c.size() == G.cols()) {
      frame.field_T.head(G.rows()) += G * c;
    }
    frames.push_back(frame);
  }
  return frames;
}

}  // namespace

std::string ReplayConfig::Validate() const {
  if (!fast && !(speed > 0.0)) return "--speed: expected a positive factor";
  if (algo != "auto" && !IsAlgo(algo)) {
    return "--algo: expected dipole, maglev or given-orientation (or auto)";
  }
  if (sensor != "auto") {
    try {
      sensors::SensorSpecByName(sensor);
    } catch (const std::exception& e) {
      return std::string("--sensor: ") + e.what();
    }
  }
  if (!(simulated_noise_T >= 0.0)) return "--noise-gauss: expected >= 0";
  if (!std::isnan(window_ms) && !(window_ms >= 0.0)) return "--window-ms: expected >= 0";
  if (!std::isnan(eddy_model_ms) && !(eddy_model_ms >= 0.0)) {
    return "--eddy-model-ms: expected >= 0";
  }
  return "";
}

ReplayResult RunReplay(const bus::Recording& rec, const runtime::ReplayStreams& streams,
                       const Rig& rig, const ReplayConfig& cfg, const ReplayIo& io) {
  if (const std::string e = cfg.Validate(); !e.empty()) throw std::invalid_argument(e);
  if (!io.localizer) throw std::invalid_argument("replay: no localizer factory");
  // Paced replay sleeps until each frame's time: a log whose clock jumps would sleep for
  // years. Refuse it (with the span) unless fast, which does not sleep.
  if (!cfg.fast) {
    const std::string why = bus::CheckFrameTimes(rec, kMaxPacedFrameGap_s);
    if (!why.empty())
      throw std::invalid_argument(cfg.log_name + ": " + why + "; replay it with --fast");
  }
  ReplayResult result;
  result.algo = cfg.algo == "auto" ? (rec.has_currents() ? "maglev" : "dipole") : cfg.algo;
  const std::string& algo = result.algo;
  if (algo == "given-orientation" && !rec.has_truth()) {
    throw std::invalid_argument(
        "--algo given-orientation needs recorded orientations (a tracker channel)");
  }
  // The sensor the log's frames came from: the localizer's noise model and, for the runtime's
  // simulated world ("sim NAME"), the conversion window its frames average (the frame message
  // carries none).
  const std::string sim_sensor = SimSensorOf(rec.source);
  result.sensor = cfg.sensor != "auto" ? cfg.sensor : (sim_sensor.empty() ? "hmc5983" : sim_sensor);
  const sensors::SensorSpec spec = sensors::SensorSpecByName(result.sensor);
  if (!std::isnan(cfg.window_ms)) {
    result.window_us = std::llround(cfg.window_ms * 1e3);
  } else if (!sim_sensor.empty()) {
    result.window_us =
        std::llround(sensors::SensorSpecByName(sim_sensor).conversion_window_s * 1e6);
  }

  // The replay devices over the log's streams: the currents (measured, else commanded), the
  // Optotrak, the reference poses.
  runtime::ReplaySession session(streams, rig.num_coils());
  runtime::ReplayPoses* reference = session.reference();
  result.reference_channel = session.reference_channel();
  result.currents_channel = session.currents_channel();
  if (session.currents_are_commanded() && algo != "dipole" && io.warning) {
    io.warning(
        fmt::format("{} has no MAGLOC_CURRENTS_MEASURED: the {} localizer subtracts the commanded "
                    "MAGLOC_CURRENTS (each held until the next), not the currents that flowed",
                    cfg.log_name, algo));
  }

  const bool calibrated = io.calibration != nullptr && !cfg.simulated_sensors;
  Rig lrig = rig;
  if (calibrated) calib::ApplyCalibration(*io.calibration, &lrig);
  Eigen::MatrixXd G;
  if ((algo == "maglev" || algo == "given-orientation" ||
       (cfg.simulated_sensors && session.currents_channel() != "none")) &&
      io.gain) {
    G = io.gain(lrig);
  }

  std::vector<sensors::SensorFrame> frames;
  if (cfg.simulated_sensors) {
    frames = SimulatedFrames(rec, rig, cfg, reference, &session.currents(), G);
    result.window_us = 0;
  } else {
    frames.reserve(rec.samples.size());
    for (const auto& s : rec.samples) frames.push_back(s.frame);
  }
  if (frames.empty()) {
    throw std::runtime_error(cfg.log_name +
                             ": no frame has a reference pose to simulate readings from");
  }
  if (cfg.as_live) {
    const auto live = rec.estimates.find(bus::PoseChannel(algo));
    if (live == rec.estimates.end() || live->second.empty()) {
      throw std::invalid_argument("--as-live: " + cfg.log_name + " has no live " +
                                  bus::PoseChannel(algo) + " estimates to follow");
    }
    frames = runtime::FramesSolvedLive(std::move(frames), live->second, &result.live_skipped);
    if (frames.empty()) {
      throw std::runtime_error("--as-live: no frame of " + cfg.log_name +
                               " has the sample time of a live " + bus::PoseChannel(algo) +
                               " estimate");
    }
  }

  std::vector<runtime::NamedLocalizer> localizers;
  localizers.push_back({algo, io.localizer(algo, lrig, spec, G)});

  // The runtime in monitor mode over the replay devices, paced unless fast.
  const std::string description = "replay:" + cfg.log_name;
  ReplayOutbox outbox(algo, description, io.lcm, io.out, reference, result.reference_channel);
  runtime::ReplaySession::RunOptions ro;
  ro.window_us = result.window_us;
  ro.eddy_model_tau_s = std::isnan(cfg.eddy_model_ms) ? rig.eddy_tau_s : cfg.eddy_model_ms * 1e-3;
  if (calibrated) ro.calibration = calib::FrameCalibration(*io.calibration);
  ro.outbox = &outbox;
  ro.description = description;
  const long total = static_cast<long>(frames.size());
  const auto wall0 = std::chrono::steady_clock::now();
  long replayed = 0;
  ro.hook = [&](const runtime::CycleSnapshot& s) {
    if (io.progress) io.progress(++replayed, total);
    if (!cfg.fast) {
      const double due_s = s.t_s / cfg.speed;
      const double now_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
      if (due_s > now_s) {
        const double wait_s = std::min(due_s - now_s, kMaxPacedFrameGap_s);
        std::this_thread::sleep_for(std::chrono::duration<double>(wait_s));
      }
    }
    return true;
  };
  try {
    result.run = session.Run(rig, std::move(frames), std::move(localizers), ro);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("replay: ") + e.what());
  }
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

  // The runtime's scores of the replayed estimates against the log's reference pose.
  const runtime::LocalizerStats& st = result.run.localizers.at(algo);
  result.frames = result.run.frames;
  result.converged = st.good;
  result.cold_starts = outbox.cold_starts;
  result.solve_rate_hz =
      st.solve_time_s > 0 ? static_cast<double>(result.frames) / st.solve_time_s : 0.0;
  result.scored = reference != nullptr;
  calib::ErrorSummary& sum = result.error;
  sum.failed = static_cast<int>(st.estimates - st.good);
  sum.frames = static_cast<int>(st.position_m.count) + sum.failed;
  sum.mean_position_error_m = st.position_m.mean;
  sum.median_position_error_m = st.position_m.median;
  sum.p95_position_error_m = st.position_m.p95;
  sum.max_position_error_m = st.position_m.max;
  sum.mean_orientation_error_rad = st.direction_rad.mean;
  sum.position_scored = static_cast<int>(st.position_m.count);
  sum.orientation_scored = static_cast<int>(st.direction_rad.count);
  const auto live = rec.estimates.find(bus::PoseChannel(algo));
  if (live != rec.estimates.end()) {
    result.live = CompareWithLive(live->second, outbox.estimates, live->first);
  }
  return result;
}

}  // namespace magloc::replay
