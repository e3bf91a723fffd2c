// Simulated calibration sessions: the magnet moved along a path with a ground-truth tracker,
// read by an array whose sensors carry known (injected) errors. Pure and seeded.
//
// Paths (all in the rig's workspace):
//   kOptotrak  free hand-like motion: per axis a sum of two sinusoids (0.05-0.3 Hz, seeded
//              phases), xy within ~45 mm of the centre, z over the workspace, direction tilted
//              up to ~35 deg from +z and swinging (section 4.1.2 / 4.2.1, Optotrak data);
//   kVelmex    a raster grid 7 x 7 x 3 (15 mm pitch in xy, three heights), direction fixed +z,
//              the dwell divided evenly over the points (Velmex stage, Table 4-6);
//   kCircle    a 30 mm circle at mid height (the prescribed levitation path of Table 3-5 #20).
// Reading of sensor s (calibration.h forward model with the injected errors, then noise,
// quantization and saturation as the HMC5983 at gain 7):
//   r = SensorForward(err_s, A_s, B_magnet(p_s + dp_s) + B_coil(p_s + dp_s)) + n,  n ~ N(0, sigma)
//   counts = round(r / lsb); |counts| beyond 2047 -> axis invalid (overflow code).
// B_magnet is the point dipole (the exact cylinder differs by ~0.04 % median, DESIGN.md).
#pragma once

#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/calib/calibration.h"
#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/sensors/recorded_sample.h"

namespace magloc::calib {

enum class SessionPath { kOptotrak, kVelmex, kCircle };
/// "optotrak"/"hand" | "velmex"/"grid" | "circle"/"maglev". @throws std::invalid_argument.
SessionPath SessionPathByName(const std::string& name);
const char* ToString(SessionPath path);

/// Pose at time t (s) of `path` (num_frames / duration needed for the grid's dwell).
MagnetPose PathPose(SessionPath path, const Workspace& workspace, double t_s, double duration_s,
                    std::uint64_t seed);

struct SessionOptions {
  SessionPath path = SessionPath::kOptotrak;
  double duration_s = 10.0;
  double rate_hz = 160.0;
  std::uint64_t seed = 1;          ///< Path phases and noise.
  double noise_T = 2e-7;           ///< Additive noise floor, 1 sigma (HMC5983 ~2 mG).
  double lsb_T = 1e-4 / 230.0;     ///< Quantization step (0 = none).
  int max_count = 2047;            ///< |counts| above -> saturated.
  double tracker_noise_m = 1e-5;   ///< Optotrak position noise (0.01 mm).
};

/// Field of the coils at a board point for the currents in force (T); empty = no coils.
using CoilFieldFn = std::function<Eigen::Vector3d(const Eigen::VectorXd& currents_A,
                                                  const Eigen::Vector3d& at_m)>;

/// Simulates a session. `errors` is the true sensor error model (identity for ideal sensors).
/// `currents_at(t)` gives the coil currents (empty function or vector: coils off).
/// Each sample's truth is the tracker's reading (true pose + tracker noise).
std::vector<sensors::RecordedSample> SimulateSession(
    const Rig& rig, const SessionOptions& options, const ArrayCalibration& errors,
    const CoilFieldFn& coil_field = nullptr,
    const std::function<Eigen::VectorXd(double t_s)>& currents_at = nullptr);

/// One sensor frame for a given truth: the same reading model as SimulateSession.
void SimulateFrame(const Rig& rig, const ArrayCalibration& errors, const MagnetPose* magnet,
                   const Eigen::VectorXd& currents_A, const CoilFieldFn& coil_field,
                   double noise_T, double lsb_T, int max_count, std::mt19937_64* rng,
                   sensors::SensorFrame* frame);

}  // namespace magloc::calib
