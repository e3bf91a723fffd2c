// The virtual board: the portable firmware core (firmware/MaglocCore) running on 16 simulated
// HMC5983 chips (sim_hmc5983.h), talking over a pseudo-terminal exactly as the Arduino Due
// talks over its native USB port. `magloc virtual-board --link PATH` and the
// firmware-in-the-loop tests run it.
//
// The field the chips see comes from a callback (board frame, tesla, at sensor s, time t), so
// the board does not care whether it is a dipole, a cylinder magnet, coils, or all of them.
// The board is the thesis board (16 simulated HMC5983 on the firmware's SPI, 107-byte frames)
// unless `VirtualBoardOptions::sensor` names a wide-frame sensor ("future"): then sixteen
// SimWideSensors of that spec stand in for the chips and the firmware streams wide frames
// (228 bytes, the window's board time and length in each).
// A host closing the pty is treated like unplugging the board: the firmware goes back to
// waiting for a connection and greets the next host (the real Due would need a reset to leave
// streaming; a replug is the equivalent).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/hw/sim_hmc5983.h"
#include "magloc/hw/sim_wide_sensors.h"
#include "magloc_fw/firmware.h"

namespace magloc::hw {

/// Field (T) in the board frame at sensor `sensor` at time `t_s`, as that sensor's ideal
/// axes (eq. 3-3 applied) would read it.
using BoardFieldFn = std::function<Eigen::Vector3d(int sensor, double t_s)>;

/// Deliberate damage to the outgoing byte stream (tests, demos). Seeded, deterministic.
struct FaultInjection {
  int garbage_every_frames = 0;   ///< Insert 1..20 random bytes before every Nth frame.
  int truncate_every_frames = 0;  ///< Cut every Nth frame short (a random prefix).
  std::uint64_t seed = 1;
};

constexpr double kWeakBiasFraction = 0.3;

struct VirtualBoardOptions {
  SimChipOptions chip;
  std::vector<int> absent;  ///< Sensors not fitted (their axes read -4096).
  /// Sensors with a weak bias strap: kWeakBiasFraction of the nominal self-test response, so
  /// they fail the firmware's self-test while measuring the field normally.
  std::vector<int> weak_bias;
  bool self_test = true;
  std::uint32_t poll_interval_us = 100;
  FaultInjection faults;
  /// "hmc5983" (the thesis board) or "future" (wide frames; `wide.spec` is set from it).
  std::string sensor = "hmc5983";
  SimWideOptions wide;  ///< With a wide sensor: sampling and noise seed.
  /// With a wide sensor: the sensors keep the host's CLOCK_REALTIME (wide.time_offset_s is set
  /// at construction), so the field callback gets CLOCK_REALTIME seconds and the frames carry
  /// its low 32 bits of microseconds: a board whose clock is synchronized to the host's.
  bool wide_host_clock = false;
};

/// A pty master with raw-mode slave; `slave_path()` is what a host opens.
class Pty {
 public:
  /// @throws std::runtime_error if no pty can be allocated.
  Pty();
  ~Pty();
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;
  int master_fd() const { return master_; }
  const std::string& slave_path() const { return slave_path_; }
  /// True while some process holds the slave open.
  bool SlaveOpen() const;

 private:
  int master_ = -1;
  std::string slave_path_;
};

class VirtualBoard {
 public:
  /// `clock` defaults to a RealTimeClock owned by the board. @throws std::invalid_argument
  /// for an unknown or unusable `options.sensor`.
  VirtualBoard(BoardFieldFn field, VirtualBoardOptions options = {});
  ~VirtualBoard();

  /// Runs the firmware on `pty` until `stop` becomes true. Returns promptly after it does.
  void Run(Pty* pty, const std::atomic<bool>& stop);

  std::uint32_t frames_sent() const { return frames_sent_.load(); }
  SimSensorBus& bus() { return *bus_; }
  /// The wide sensors (null on the thesis board).
  SimWideSensors* wide() { return wide_.get(); }

 private:
  class PtyPort;
  BoardFieldFn field_;
  VirtualBoardOptions options_;
  RealTimeClock clock_;
  std::unique_ptr<SimSensorBus> bus_;
  std::unique_ptr<SimWideSensors> wide_;
  std::atomic<std::uint32_t> frames_sent_{0};
};

/// The field of the default virtual-board scene: the magnet at a pose (optionally moving on a
/// horizontal circle of `circle_radius_m` with `circle_period_s` around its start position) as
/// a dipole of moment `moment_Am2` or as the exact uniformly magnetized cylinder of
/// rig.magnet, plus a uniform background, at the rig's sensors projected on their axes, plus
/// constant coil field `coil_field_T` (3S, sensor-major, e.g. G I from physics::GainMatrix;
/// empty = coils off). `sensor` indexes rig.sensors (the board has 16).
struct MagnetScene {
  MagnetPose pose;
  double moment_Am2 = 0.0;
  bool cylinder = false;
  Eigen::VectorXd coil_field_T;
  double circle_radius_m = 0.0;
  double circle_period_s = 0.0;
  Eigen::Vector3d background_T = Eigen::Vector3d::Zero();
  /// Pose at time t_s.
  MagnetPose PoseAt(double t_s) const;
};
BoardFieldFn MakeMagnetSceneField(const Rig& rig, const MagnetScene& scene);

/// Creates `link` as a symlink to `target` (replacing an older symlink; refusing to replace
/// anything else). @throws std::runtime_error with the reason.
void CreateLink(const std::string& target, const std::string& link);
/// Removes `link` if it is still a symlink to `target`.
void RemoveLink(const std::string& target, const std::string& link);

}  // namespace magloc::hw
