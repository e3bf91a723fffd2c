// SimulatedSensorArray: the thesis's Simulated_SensorArray (section 4.1.1), made honest.
//
// In: the truth — a magnet pose and the coil currents in force — set with SetTruth().
// Out: Read() writes one SensorFrame of every sensor axis (T, board frame, projected on each
// sensor's axes), computed as (eq. 3-6)
//
//   b = A_s (B_magnet(sensor) + B_background) + G I
//
// where B_magnet is the exact uniformly magnetized cylinder (physics::CylinderMagnetField) or,
// as an option, the point dipole; G is the 3S x N coil gain matrix (T/A, physics::GainMatrix,
// constant per rig) and I the currents (A). Then the NoiseModel/SensorSpec errors are applied
// (sensor_spec.h, ApplyReadingErrors): percentError, noise floor, quantization, ADC overflow
// (axis invalid, value = overflow code times the LSB, never a reading) and rated-range masking
// (axis invalid). Instantaneous: sensor_model.h has the timed model (conversion windows).
//
// Seeded (std::mt19937_64); every Read() draws fresh noise for the same truth. There is no
// clock: utime_sample advances by 1 / spec.rate_Hz per frame and Read() never blocks.
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include <Eigen/Core>

#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/sensors/sensor_array.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::sensors {

enum class TruthModel { kCylinder, kDipole };
/// "cylinder" | "dipole". @throws std::invalid_argument.
TruthModel TruthModelByName(const std::string& name);

struct SimulatedArrayConfig {
  SensorSpec spec = IdealSensor();
  NoiseModel noise;
  TruthModel truth = TruthModel::kCylinder;
  std::uint64_t seed = 1;
};

/// What ApplyReadingErrors left out: axes at the ADC overflow code, axes beyond the rated range.
struct ReadingCounts {
  long overflow = 0;
  long masked = 0;
};

/// The NoiseModel/SensorSpec errors of sensor_spec.h applied to noise-free readings `truth_T`
/// (3S, T; `magnet_T` is the magnet's part, for percent_of_magnet_only): writes frame->field_T
/// and frame->valid for the first truth_T.size() axes; adds to `counts` (may be null).
void ApplyReadingErrors(const SensorSpec& spec, const NoiseModel& noise,
                        const Eigen::Ref<const Eigen::VectorXd>& truth_T,
                        const Eigen::Ref<const Eigen::VectorXd>& magnet_T, std::mt19937_64* rng,
                        SensorFrame* frame, ReadingCounts* counts);

class SimulatedSensorArray final : public SensorArray {
 public:
  /// `gain_matrix` is the 3S x N coil gain matrix (T/A); empty means a rig without coils.
  /// @throws std::invalid_argument for more than kMaxSensors sensors or a G of the wrong size.
  SimulatedSensorArray(const Rig& rig, SimulatedArrayConfig config,
                       Eigen::MatrixXd gain_matrix = Eigen::MatrixXd());

  /// Sets the truth for the following Read()s. `currents_A` must have G's column count, or be
  /// empty (no current). Precondition: no sensor inside the magnet.
  void SetTruth(const MagnetPose& pose, const Eigen::VectorXd& currents_A = Eigen::VectorXd());

  int num_sensors() const override { return static_cast<int>(sites_.size()); }
  ReadStatus Read(SensorFrame* frame, double timeout_s) override;
  std::string Describe() const override;

  /// Noise-free readings for the current truth (T), 3S entries: for tests and error budgets.
  const Eigen::VectorXd& true_readings() const { return truth_readings_; }
  const SimulatedArrayConfig& config() const { return config_; }
  const Eigen::MatrixXd& gain_matrix() const { return gain_; }
  const ReadingCounts& counts() const { return counts_; }

 private:
  std::vector<SensorSite> sites_;
  MagnetSpec magnet_;
  SimulatedArrayConfig config_;
  Eigen::MatrixXd gain_;
  Eigen::VectorXd truth_readings_;
  Eigen::VectorXd coil_readings_;
  Eigen::VectorXd magnet_readings_;  ///< The magnet's part of truth_readings_ (percent noise).
  std::mt19937_64 rng_;
  std::int64_t utime_ = 0;
  std::uint32_t sequence_ = 0;
  ReadingCounts counts_;
};

}  // namespace magloc::sensors
