// The sensor-array calibration model of section 4.2.1 (after Hu et al.): per sensor a position
// offset and an orientation adjustment, per sensor axis an offset and a third-order polynomial.
//
// Forward model (what the sensor reads, given the true board-frame field B at its true place):
//   x     = R(w_s) * A_s * B(p_s + dp_s)              A_s: the rig's nominal axes of sensor s,
//                                                     R(w): rotation by angle-axis w (small)
//   r_a   = o_a + x_a (g1_a + g2_a u_a + g3_a u_a^2),  u_a = x_a / kPolyScale_T
// with o_a the offset (T), g1 the gain, g2/g3 the quadratic/cubic coefficients per unit of
// kPolyScale_T (1 gauss). The identity calibration is w = 0, dp = 0, o = 0, g1 = 1, g2 = g3 = 0.
//
// Applying a calibration inverts the model per axis (Newton on the cubic, monotonic over the
// HMC5983 range for |g2|, |g3| << g1), then rotates back: B_nominal_axes = R(w)^T x. The
// rotation mixes the three axes of a sensor, so a sensor with any invalid axis has all three
// marked invalid in the calibrated frame. Position offsets are not a property of a frame: they
// move the sensor sites of the rig the localizer uses (ApplyCalibration(cal, Rig*)).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "magloc/core/rig.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::calib {

/// Scale of the polynomial's argument: 1 gauss.
constexpr double kPolyScale_T = 1e-4;

struct AxisCalibration {
  double offset_T = 0.0;
  double gain = 1.0;
  double quadratic = 0.0;  ///< g2, per kPolyScale_T.
  double cubic = 0.0;      ///< g3, per kPolyScale_T^2.
};

struct SensorCalibration {
  Eigen::Vector3d rotation = Eigen::Vector3d::Zero();         ///< Angle-axis w (rad).
  Eigen::Vector3d position_offset_m = Eigen::Vector3d::Zero();  ///< dp (m, board frame).
  std::array<AxisCalibration, 3> axes{};
};

struct ArrayCalibration {
  std::vector<SensorCalibration> sensors;
  std::string description;  ///< Where it came from ("fit from run.lcmlog, optotrak, 1600 frames").
  static ArrayCalibration Identity(int num_sensors);
  int num_sensors() const { return static_cast<int>(sensors.size()); }
};

/// Rotation matrix of angle-axis w (exact, any angle). Templated for Ceres Jets.
template <typename T>
Eigen::Matrix<T, 3, 3> AngleAxisMatrix(const Eigen::Matrix<T, 3, 1>& w) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T theta2 = w.squaredNorm();
  Eigen::Matrix<T, 3, 3> K;
  K << T(0), -w(2), w(1), w(2), T(0), -w(0), -w(1), w(0), T(0);
  if (theta2 > T(1e-16)) {
    const T theta = sqrt(theta2);
    return Eigen::Matrix<T, 3, 3>::Identity() + (sin(theta) / theta) * K +
           ((T(1) - cos(theta)) / theta2) * (K * K);
  }
  return Eigen::Matrix<T, 3, 3>::Identity() + K + T(0.5) * (K * K);
}

/// Reading of one axis for the rotated field component x (the polynomial plus offset).
template <typename T>
T AxisForward(const T& x, const T& offset, const T& g1, const T& g2, const T& g3) {
  const T u = x / T(kPolyScale_T);
  return offset + x * (g1 + g2 * u + g3 * u * u);
}

/// Forward model of one sensor: readings (3) for board-frame field B at the sensor's true
/// place. `axes` are the rig's nominal axes.
Eigen::Vector3d SensorForward(const SensorCalibration& cal, const Eigen::Matrix3d& axes,
                              const Eigen::Vector3d& field_board_T);

/// Inverse of AxisForward: the x with AxisForward(x) = reading. False if Newton fails
/// (non-monotonic polynomial at that reading).
bool AxisInverse(const AxisCalibration& cal, double reading_T, double* x_T);

/// Applies the calibration to a raw frame in place (see the header comment). Sensors beyond
/// cal.num_sensors() are left as they are. Returns the number of axes that became invalid.
/// No allocation.
int ApplyCalibration(const ArrayCalibration& cal, sensors::SensorFrame* frame);

/// Moves the rig's sensor sites by the calibration's position offsets.
void ApplyCalibration(const ArrayCalibration& cal, Rig* rig);

/// YAML (offsets in gauss, positions in mm, rotations in degrees at this edge).
/// @throws std::runtime_error "path: key: what is wrong".
void SaveCalibration(const ArrayCalibration& cal, const std::string& path);
ArrayCalibration LoadCalibration(const std::string& path);

/// Sizes of injected sensor errors for simulation (standard deviations).
struct SensorErrorSpec {
  double offset_T = 3e-6;           ///< 0.03 G.
  double rotation_rad = 0.05;       ///< ~3 degrees per component.
  double gain = 0.05;               ///< 5 %.
  double quadratic = 0.01;          ///< per gauss.
  double cubic = 0.003;             ///< per gauss^2.
  double position_m = 1e-3;         ///< 1 mm per component.
};

/// Draws a "true" sensor error model for `num_sensors` sensors (seeded, reproducible): the
/// simulator applies it as the forward model; a good calibration recovers it.
ArrayCalibration DrawSensorErrors(int num_sensors, std::uint64_t seed,
                                  const SensorErrorSpec& spec = {});

}  // namespace magloc::calib
