// Alternation timing from the sensor's conversion window and the amplifier (see the header).
#include "magloc/sim/alternation_timing.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace magloc::sim {

AlternationTiming DeriveAlternationTiming(const Rig& rig, const sensors::SensorSpec& sensor,
                                          const control::AmplifierConfig& amplifier,
                                          double max_gain_T_per_A, double eddy_tau_s,
                                          double control_rate_hz, double period_s) {
  AlternationTiming t;
  const double cycle = control_rate_hz > 0.0 ? 1.0 / control_rate_hz : 0.0;
  t.latency_s = amplifier.latency_s;
  if (!rig.coils.empty()) {
    // The slowest coil decides (every coil of the thesis rig is the same).
    for (const CoilSpec& coil : rig.coils) {
      const double L = amplifier.inductance_H > 0.0 ? amplifier.inductance_H
                                                    : control::WheelerInductance_H(coil);
      const double R = coil.resistance_ohm;
      const double K = amplifier.loop_gain_ohm;
      const double Vs = amplifier.supply_V;
      const double i_max = coil.current_limit_A;
      const double i_sat = std::min(i_max, Vs / K);
      const double slew = (i_max > i_sat && R > 0.0)
                              ? (L / R) * std::log((i_max + Vs / R) / (i_sat + Vs / R))
                              : 0.0;
      const double lsb = sensor.lsb_T > 0.0 ? sensor.lsb_T : sensor.noise_floor_T;
      const double b0 = i_sat * max_gain_T_per_A;
      const double decay =
          (lsb > 0.0 && b0 > lsb) ? (L / (R + K) + eddy_tau_s) * std::log(b0 / lsb) : 0.0;
      t.slew_s = std::max(t.slew_s, slew);
      t.decay_s = std::max(t.decay_s, decay);
    }
  }
  const bool given = std::isfinite(period_s);
  if (given && cycle > 0.0) {
    const double n = period_s / cycle;
    t.cycle_s = std::abs(n - std::round(n)) > 1e-6 ? cycle : 0.0;
  }
  t.settle_s = t.cycle_s + t.latency_s + t.slew_s + t.decay_s;
  t.window_s = t.settle_s + sensor.conversion_window_s;
  if (given) {
    t.period_s = period_s;
  } else {
    double period =
        std::max({kDefaultMinPeriod_s, t.window_s / (1.0 - kDefaultDutyFloor), sensor.Period_s()});
    if (cycle > 0.0) period = std::ceil(period / cycle - 1e-9) * cycle;
    t.period_s = period;
  }
  return t;
}

std::string AlternationConversionProblem(const control::AlternationConfig& a,
                                         const sensors::SensorSpec& sensor) {
  if (!a.enabled) return "";
  const double end = a.settle_s + sensor.conversion_window_s;
  if (end <= a.window_s + 1e-12) return "";
  return fmt::format(
      "the {} sensor's {:.2f} ms conversion, started {:.2f} ms into the {:.2f} ms quiet window, "
      "runs {:.2f} ms into the driven part of the cycle (the coils' field is in those "
      "readings); a window of at least {:.2f} ms holds it",
      sensor.name, sensor.conversion_window_s * 1e3, a.settle_s * 1e3, a.window_s * 1e3,
      (end - a.window_s) * 1e3, end * 1e3);
}

}  // namespace magloc::sim
