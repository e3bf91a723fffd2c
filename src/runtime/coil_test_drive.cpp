#include "magloc/runtime/coil_test_drive.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "magloc/calib/coil_test.h"

namespace magloc::runtime {

std::string CoilTestDriveConfig::Validate() const {
  if (!std::isfinite(max_A) || max_A <= 0.0 || max_A > 10.0) {
    return "--max-A: must be in (0, 10] A";
  }
  if (!std::isfinite(step_A) || step_A <= 0.0 || step_A > max_A) {
    return "--step-A: must be in (0, --max-A]";
  }
  if (2.0 * max_A / step_A > 1000.0) return "--step-A: more than 1000 levels per coil";
  if (frames_per_step < 1 || frames_per_step > 1000) {
    return "--frames-per-step: must be in [1, 1000]";
  }
  if (!std::isfinite(settle_s) || settle_s < 0.0 || settle_s > 10.0) {
    return "--settle-ms: must be in [0, 10000] ms";
  }
  if (!std::isfinite(timeout_s) || timeout_s <= 0.0 || timeout_s > 600.0) {
    return "timeout_s: must be in (0, 600] s";
  }
  if (!std::isfinite(pose_max_age_s) || pose_max_age_s <= 0.0) {
    return "pose_max_age_s: must be positive";
  }
  if (!std::isfinite(current_tolerance_A) || current_tolerance_A <= 0.0) {
    return "--current-tolerance-A: must be positive";
  }
  return "";
}

namespace {

/// Commands zero currents when it goes out of scope, however the run ends.
class ZeroOnExit {
 public:
  ZeroOnExit(control::CoilDriver* coils, devices::Clock* clock, int n)
      : coils_(coils), clock_(clock), n_(n) {}
  ~ZeroOnExit() {
    try {
      coils_->Command(control::CoilVector::Zero(n_), clock_->NowMicros());
    } catch (...) {  // a destructor must not throw; the driver reports its own faults
    }
  }
  ZeroOnExit(const ZeroOnExit&) = delete;
  ZeroOnExit& operator=(const ZeroOnExit&) = delete;

 private:
  control::CoilDriver* coils_;
  devices::Clock* clock_;
  int n_;
};

}  // namespace

CoilTestDriveResult DriveCoilTest(int num_coils, control::CoilDriver* coils,
                                  sensors::SensorArray* sensors, control::Tracker* tracker,
                                  devices::CurrentMonitor* monitor, devices::Clock* clock,
                                  const CoilTestDriveConfig& config, const std::atomic<bool>* stop,
                                  const std::function<void(int, int)>& progress) {
  if (const std::string e = config.Validate(); !e.empty()) throw std::invalid_argument(e);
  if (coils == nullptr || sensors == nullptr || clock == nullptr) {
    throw std::invalid_argument("coil test: a coil driver, a sensor array and a clock are needed");
  }
  if (config.with_magnet && tracker == nullptr) {
    throw std::invalid_argument("coil test with the magnet: a tracker is needed (its pose)");
  }
  if (num_coils < 1 || num_coils != coils->num_coils()) {
    throw std::invalid_argument(
        fmt::format("coil test: {} coils, the driver has {}", num_coils, coils->num_coils()));
  }
  const std::vector<calib::CoilTestStep> steps =
      calib::CoilTestSequence(num_coils, config.max_A, config.step_A);
  CoilTestDriveResult res;
  res.steps_total = static_cast<int>(steps.size());
  const auto us = [](double s) { return static_cast<std::int64_t>(std::llround(s * 1e6)); };
  const std::int64_t settle_us = us(config.settle_s), timeout_us = us(config.timeout_s);
  const std::int64_t max_age_us = us(config.pose_max_age_s);
  ZeroOnExit zero(coils, clock, num_coils);
  localize::PoseEstimate pose, e;
  bool have_pose = false;
  Eigen::VectorXd measured;
  for (const calib::CoilTestStep& step : steps) {
    const std::int64_t commanded = clock->NowMicros();
    coils->Command(control::CoilVector(step.currents_A), commanded);
    int got = 0;
    std::int64_t last_progress = commanded, last_sent = commanded;
    const std::int64_t resend_us = us(config.resend_s);
    // Why the newest frame was not taken (for the time-out's message).
    std::string waiting;
    while (got < config.frames_per_step) {
      if (stop != nullptr && stop->load()) {
        res.stopped_why = "stopped";
        return res;
      }
      const std::int64_t now = clock->NowMicros();
      if (resend_us > 0 && now - last_sent >= resend_us) {
        coils->Command(control::CoilVector(step.currents_A), now);
        last_sent = now;
      }
      if (now - last_progress > timeout_us) {
        const std::string what = config.with_magnet && !have_pose ? "no tracker pose"
                                 : waiting.empty()                ? "no usable frame"
                                                                  : waiting;
        res.stopped_why = fmt::format("step {} of {}: {} for {:g} s", res.steps_done + 1,
                                      res.steps_total, what, config.timeout_s);
        return res;
      }
      if (config.with_magnet) {
        while (tracker->Read(&e, 0.0)) {  // the newest pose
          if (e.status == localize::EstimateStatus::kOk && e.pose.position_m.allFinite() &&
              e.pose.direction.allFinite()) {
            pose = e;
            have_pose = true;
          }
        }
      }
      sensors::SensorFrame f;
      const sensors::ReadStatus st = sensors->Read(&f, 0.05);
      if (st == sensors::ReadStatus::kEnd) {
        res.stopped_why = fmt::format("step {} of {}: the sensor stream ended", res.steps_done + 1,
                                      res.steps_total);
        return res;
      }
      if (st == sensors::ReadStatus::kFault) ++res.sensor_faults;
      if (st != sensors::ReadStatus::kOk) continue;
      if (f.utime_sample < commanded + settle_us) {
        ++res.frames_settling;
        continue;
      }
      double current_error = 0.0;
      if (monitor != nullptr) {
        if (!monitor->Currents(f.utime_sample, f.utime_sample, &measured) ||
            measured.size() != num_coils) {
          waiting =
              "no measured currents (MAGLOC_CURRENTS_MEASURED: is the amplifier bridge running?)";
          ++res.frames_off_current;
          continue;
        }
        current_error = (measured - step.currents_A).cwiseAbs().maxCoeff();
        if (!(current_error <= config.current_tolerance_A)) {
          waiting = fmt::format(
              "the measured currents {:.3f} A off the step's (tolerance {:g} A: do the "
              "amplifiers follow MAGLOC_CURRENTS?)",
              current_error, config.current_tolerance_A);
          ++res.frames_off_current;
          continue;
        }
      }
      if (config.with_magnet) {
        if (!have_pose) continue;
        if (f.utime_sample - pose.utime_sample > max_age_us) {
          res.stopped_why = fmt::format(
              "step {} of {}: the tracker's newest pose is {:.0f} ms older than the frame (the "
              "Optotrak lost the magnet?)",
              res.steps_done + 1, res.steps_total,
              1e-3 * static_cast<double>(f.utime_sample - pose.utime_sample));
          return res;
        }
      }
      sensors::RecordedSample s;
      s.utime = f.utime_sample;
      s.frame = f;
      s.currents_A = step.currents_A;
      s.has_truth = config.with_magnet;
      if (config.with_magnet) s.truth = pose.pose;
      res.samples.push_back(std::move(s));
      res.worst_current_error_A = std::max(res.worst_current_error_A, current_error);
      waiting.clear();
      ++got;
      last_progress = clock->NowMicros();
    }
    ++res.steps_done;
    if (progress) progress(res.steps_done, res.steps_total);
  }
  res.completed = true;
  return res;
}

}  // namespace magloc::runtime
