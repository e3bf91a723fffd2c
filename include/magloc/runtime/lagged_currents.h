// LaggedCurrents: the lab's model of the eddy-current lag, for the localizer stage — the mean
// over a frame's window of the measured currents seen through a first-order lag.
//
// In:  a devices::CurrentMonitor (the measured currents u(t): Currents(t, t) at an instant,
//      Currents(t0, t1) the exact window mean of its own history), and a window [t0, t1].
// Out: the window mean of y, where tau dy/dt = u - y:
//
//   mean_y(t0, t1) = mean_u(t0, t1) - tau (y(t1) - y(t0)) / (t1 - t0),
//
// exact for any u (integrate tau dy/dt = u - y over the window). So the window mean of u comes
// from the monitor's own integral and only the two end values of y are integrated here; as
// tau -> 0 the result is the plain window mean whatever the monitor's sample times are. An
// instant frame (t1 = t0) gives y(t0).
//
// y(t) is integrated by sensors::FirstOrderLag (exact for u linear between grid points) on a
// grid of 125 us (tau >= 0.5 ms) or 25 us, which holds the simulated plant's steps (125 us) and
// the bus's control-rate stamps (1250 us at 800 Hz) when t0 is on them. Memory: the state at
// the previous frame's t0 is kept and the next frame integrates on from it; a first frame, one
// out of order or one more than kMemoryTaus time constants after the kept state starts afresh
// kMemoryTaus before t0, settled there (y = u), an error of e^-15 = 3e-7 of the currents' swing.
// (The old per-frame restart 6 tau back left e^-6 = 0.25 %: with the currents swinging amps
// per frame that is 1e-3 A, and for the future sensor a few mA of coil current is 10 % of the
// magnet's field at the sensors.) The kept state assumes no measured current older than the
// previous frame's t0 is still to arrive.
//
// One per localizer stage (not thread-safe). Allocates nothing after construction.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "magloc/devices/devices.h"
#include "magloc/sensors/current_history.h"

namespace magloc::runtime {

class LaggedCurrents {
 public:
  static constexpr double kMemoryTaus = 15.0;

  /// @throws std::invalid_argument for num_coils < 1 or tau_s not finite and > 0.
  LaggedCurrents(int num_coils, double tau_s);

  double tau_s() const { return tau_s_; }
  /// Integration grid (us).
  std::int64_t step_us() const { return step_us_; }

  /// The lagged mean over [t0_us, t1_us] (t1 >= t0) into `out` (num_coils entries). False
  /// when the monitor knows nothing or answers with the wrong number of coils.
  bool WindowMean(devices::CurrentMonitor& monitor, std::int64_t t0_us, std::int64_t t1_us,
                  Eigen::VectorXd* out);

 private:
  /// Advances lag_ from time *t to `to` on the grid (hitting `to` exactly).
  bool Advance(devices::CurrentMonitor& monitor, std::int64_t* t, std::int64_t to);

  int num_coils_;
  double tau_s_;
  std::int64_t step_us_, memory_us_;
  sensors::FirstOrderLag lag_, kept_;
  bool have_kept_ = false;
  std::int64_t kept_utime_ = 0;
  Eigen::VectorXd sample_, y0_, mean_u_;
};

}  // namespace magloc::runtime
