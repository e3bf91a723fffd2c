// A known scene for the viewer tests: coil currents of each sign and zero, two localizer
// estimates and the truth at known poses, sensor fields of the magnet (point dipole) plus a
// uniform background, and one saturated axis. Written as LCM messages, to a log or a live bus.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <lcm/lcm-cpp.hpp>

#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_controller_status.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"
#include "magloc/physics/dipole.h"

namespace magloc::viewer::testing {

struct KnownPose {
  std::string channel;
  Eigen::Vector3d position_m;
  Eigen::Vector3d direction;
};

struct KnownScene {
  std::vector<double> currents_A;   ///< Per coil.
  std::vector<KnownPose> poses;     ///< Localizers (MAGLOC_POSE_*) and MAGLOC_TRUTH.
  int saturated_sensor = 5;         ///< Its z axis is marked invalid.
  double background_gauss = 0.45;   ///< Uniform field along -y (roughly the Earth's).
  double moment_Am2 = 0.2;
};

/// Current of coil i: a pattern with every sign and magnitude (3 = +, 1 = -, 0 and 2 = 0 A...).
inline double KnownCurrent(int i, double limit_A) {
  switch (i % 5) {
    case 0: return 0.9 * limit_A;
    case 1: return -0.7 * limit_A;
    case 2: return 0.0;
    case 3: return 0.2 * limit_A;
    default: return -0.25 * limit_A;
  }
}

inline KnownScene MakeKnownScene(const Rig& rig, double t_s = 0.0) {
  KnownScene s;
  for (int i = 0; i < rig.num_coils(); ++i) {
    s.currents_A.push_back(KnownCurrent(i, rig.coils[static_cast<std::size_t>(i)].current_limit_A));
  }
  // The estimates wander slowly with t (a circle of 6 mm); at t = 0 they are at the base poses.
  const double a = 2.0 * kPi * 0.25 * t_s;
  const Eigen::Vector3d wobble(6e-3 * std::sin(a), 6e-3 * (1.0 - std::cos(a)), 0.0);
  s.poses.push_back({"MAGLOC_POSE_DIPOLE", Eigen::Vector3d(0.0, -0.005, 0.075) + wobble,
                     Eigen::Vector3d(0.30, 0.0, 0.954).normalized()});
  s.poses.push_back({"MAGLOC_POSE_MAGLEV", Eigen::Vector3d(-0.040, 0.030, 0.068) + wobble,
                     Eigen::Vector3d(-0.2, 0.4, 0.89).normalized()});
  s.poses.push_back({"MAGLOC_TRUTH", Eigen::Vector3d(0.045, 0.035, 0.085) + wobble,
                     Eigen::Vector3d(0.0, 0.0, 1.0)});
  return s;
}

inline lcmt_sensor_frame MakeFrame(const Rig& rig, const KnownScene& s, std::int64_t utime,
                                   int sequence) {
  lcmt_sensor_frame f;
  f.utime = utime;
  f.utime_sample = utime;
  f.sequence = sequence;
  f.num_axes = static_cast<std::int16_t>(rig.num_axes());
  f.field_T.assign(static_cast<std::size_t>(rig.num_axes()), 0.0);
  f.valid.assign(static_cast<std::size_t>(rig.num_axes()), 1);
  const Eigen::Vector3d m = s.moment_Am2 * s.poses.front().direction;
  for (int i = 0; i < rig.num_sensors(); ++i) {
    const Eigen::Vector3d at = rig.sensors[static_cast<std::size_t>(i)].position_m;
    Eigen::Vector3d b = physics::DipoleField(m, s.poses.front().position_m, at);
    b += Eigen::Vector3d(0.0, -s.background_gauss * kTeslaPerGauss, 0.0);
    for (int k = 0; k < 3; ++k) f.field_T[static_cast<std::size_t>(3 * i + k)] = b[k];
  }
  if (s.saturated_sensor >= 0 && s.saturated_sensor < rig.num_sensors()) {
    const std::size_t k = static_cast<std::size_t>(3 * s.saturated_sensor + 2);
    f.field_T[k] = 0.0;
    f.valid[k] = 0;
  }
  f.faults_total = 0;
  f.source = "test";
  return f;
}

inline lcmt_magnet_pose MakePose(const KnownPose& p, std::int64_t utime, int iterations) {
  lcmt_magnet_pose m;
  m.utime = utime;
  m.utime_sample = utime;
  m.source = p.channel;
  for (int k = 0; k < 3; ++k) {
    m.position_m[k] = p.position_m[k];
    m.direction[k] = p.direction[k];
  }
  m.status = 0;
  m.reason = "";
  m.iterations = iterations;
  m.cost = 1e-12;
  m.solve_time_s = 1e-4;
  for (double& c : m.covariance) c = 0.0;
  m.rate_hz = 100.0;
  return m;
}

inline lcmt_coil_currents MakeCurrents(const KnownScene& s, std::int64_t utime) {
  lcmt_coil_currents c;
  c.utime = utime;
  c.num_coils = static_cast<std::int16_t>(s.currents_A.size());
  c.current_A = s.currents_A;
  c.feasible = true;
  return c;
}

inline lcmt_controller_status MakeStatus(std::int64_t utime) {
  lcmt_controller_status st;
  st.utime = utime;
  st.state = "levitating";
  st.message = "";
  st.localizer = "DIPOLE";
  for (int k = 0; k < 3; ++k) {
    st.setpoint_m[k] = 0.0;
    st.setpoint_direction[k] = k == 2 ? 1.0 : 0.0;
  }
  st.setpoint_m[2] = 0.075;
  st.tracking_error_m = 0.0004;
  st.wrench_residual = 0.0;
  st.watchdog_trips = 0;
  st.cycle_time_s = 2e-4;
  st.control_rate_hz = 100.0;
  return st;
}

template <typename Msg>
void WriteEvent(lcm::LogFile* log, const std::string& channel, const Msg& msg,
                std::int64_t utime) {
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(buf.data(), 0, static_cast<int>(buf.size()));
  lcm::LogEvent e;
  e.eventnum = 0;
  e.timestamp = utime;
  e.channel = channel;
  e.datalen = static_cast<std::int32_t>(buf.size());
  e.data = buf.data();
  log->writeEvent(&e);
}

/// Writes `duration_s` of the scene at `rate_hz` (frames, poses and currents every step, status
/// every 10th) to an LCM log. With `moving` the estimates wander (MakeKnownScene(t)); otherwise
/// they stay at their base poses. Returns false if the log cannot be written.
inline bool WriteKnownLog(const std::string& path, const Rig& rig, double duration_s,
                          double rate_hz, bool moving = false) {
  lcm::LogFile log(path, "w");
  if (!log.good()) return false;
  const std::int64_t t0 = 1700000000000000;
  const int n = static_cast<int>(duration_s * rate_hz) + 1;
  for (int k = 0; k < n; ++k) {
    const double t = k / rate_hz;
    const std::int64_t ut = t0 + static_cast<std::int64_t>(t * 1e6);
    const KnownScene s = MakeKnownScene(rig, moving ? t : 0.0);
    WriteEvent(&log, "MAGLOC_FRAME", MakeFrame(rig, s, ut, k), ut);
    for (const KnownPose& p : s.poses) WriteEvent(&log, p.channel, MakePose(p, ut, 4 + k % 3), ut + 100);
    WriteEvent(&log, "MAGLOC_CURRENTS", MakeCurrents(s, ut), ut + 200);
    if (k % 10 == 0) WriteEvent(&log, "MAGLOC_STATUS", MakeStatus(ut), ut + 300);
  }
  return true;
}

}  // namespace magloc::viewer::testing
