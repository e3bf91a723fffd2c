// CoilDriver: where current commands leave the controller. Implementations: the simulated
// amplifiers below (R-L coils behind current-mode amplifiers), and an LCM driver in the bus
// module (publishes MAGLOC_CURRENTS for a hardware bridge). Every implementation enforces the
// limits at this boundary: a non-finite command becomes 0 A and an out-of-range one is clamped,
// and both are counted (SanitizeCurrents).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "magloc/control/allocator.h"
#include "magloc/core/rig.h"

namespace magloc::control {

struct DriverFaults {
  long non_finite = 0;  ///< Commands that were NaN/inf (sent as 0 A).
  long clamped = 0;     ///< Commands beyond the limit (sent at the limit).
};

/// Clamps `currents_A` in place to +-limits_A, replacing non-finite values by 0; counts both.
void SanitizeCurrents(const CoilVector& limits_A, CoilVector* currents_A, DriverFaults* faults);

class CoilDriver {
 public:
  virtual ~CoilDriver() = default;
  virtual int num_coils() const = 0;
  /// Commands currents (A) at time `utime` (microseconds). Limits are enforced here.
  virtual void Command(const CoilVector& currents_A, std::int64_t utime) = 0;
  virtual const DriverFaults& faults() const = 0;
};

/// Inductance (H) of a multilayer coil by Wheeler's formula:
///   L [uH] = 31.6 N^2 r^2 / (6 r + 9 l + 10 d),  r mean radius, l length, d depth, in metres.
double WheelerInductance_H(const CoilSpec& coil);

struct AmplifierConfig {
  double supply_V = 48.0;        ///< Supply rail (+-); 4 A x 8.8 ohm needs 35 V to hold.
  double loop_gain_ohm = 70.0;   ///< Current-loop proportional gain (V per A of error).
  double latency_s = 5e-4;       ///< Sensor sample -> current applied (transport + compute).
  double inductance_H = 0.0;     ///< 0 = Wheeler's formula from the coil geometry.
};

/// N coils, each an R-L load behind a current-mode amplifier:
///   V = clamp(R I_cmd + K (I_cmd - I), -Vs, Vs),   L dI/dt = V - R I,
/// integrated implicitly (unconditionally stable). Commands take effect `latency_s` after the
/// command's utime (a small fixed ring buffer; no allocation).
class SimulatedCoilDriver final : public CoilDriver {
 public:
  SimulatedCoilDriver(const Rig& rig, const AmplifierConfig& config);
  int num_coils() const override { return static_cast<int>(R_.size()); }
  void Command(const CoilVector& currents_A, std::int64_t utime) override;
  const DriverFaults& faults() const override { return faults_; }

  /// Advances the coil currents to `utime` + dt (seconds); call once per plant step.
  void Advance(std::int64_t utime, double dt_s);
  /// The actual coil currents now (A).
  const CoilVector& currents_A() const { return I_; }
  /// The command currently applied at the amplifier input.
  const CoilVector& applied_command_A() const { return applied_; }
  double inductance_H(int i) const { return L_[i]; }

 private:
  static constexpr int kQueue = 64;
  AmplifierConfig config_;
  CoilVector R_, L_, limits_, I_, applied_;
  struct Pending {
    std::int64_t apply_utime = 0;
    CoilVector currents_A;
  };
  std::vector<Pending> queue_;  ///< Ring buffer, sized once.
  int head_ = 0, count_ = 0;
  DriverFaults faults_;
};

}  // namespace magloc::control
