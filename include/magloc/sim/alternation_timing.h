// Coil-quiet alternation timing that fits the sensor.
//
// An alternation window (control::AlternationConfig) is only quiet for the sensors if their
// whole conversion lies inside it: a conversion starts `settle_s` after the window opens (the
// world's frame schedule) and averages the field over the sensor's conversion window
// (SensorSpec::conversion_window_s, HMC5983 6 ms, future sensor 1 ms), so
//     settle_s + conversion_window_s <= window_s.
// A conversion that runs past the window reads the coils driving again (HMC5983 at 20 mm:
// tens of gauss against an 8.1 G range, so overflowed axes and chips driven past their rated
// range).
//
// The default settle is how long the coil field at the sensors takes to fall below one LSB of
// the sensor after the window opens, from the amplifier model of control/coil_driver.h
// (V = clamp(K (I_cmd - I), -Vs, Vs) with I_cmd = 0, L dI/dt = V - R I):
//   cycle    the first control cycle in the window can be up to one control period late
//            (0 when the period is a whole number of control periods: the windows open on a
//            cycle, as the default period does);
//   latency  amplifier.latency_s, command -> current;
//   slew     the amplifier at its rail from the current limit I_max down to I_sat = Vs / K,
//            where the loop leaves saturation: (L / R) ln((I_max + Vs/R) / (I_sat + Vs/R));
//   decay    first order from I_sat to one LSB of field at the worst sensor axis, through the
//            current loop's L / (R + K) and the eddy lag of the coil field at the sensors:
//            (L / (R + K) + tau_eddy) ln(I_sat G_max / LSB)   (G_max: largest |G| entry, T/A;
//            the sum of the two time constants bounds the tail of the cascade).
// The default window is settle + conversion window; the default period keeps the coils
// driving `kDefaultDutyFloor` of the time or more (hover currents scale with 1 / duty) and is
// a whole number of control periods.
#pragma once

#include <string>

#include "magloc/control/coil_driver.h"
#include "magloc/control/levitation_controller.h"
#include "magloc/core/rig.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::sim {

struct AlternationTiming {
  double settle_s = 0.0;
  double window_s = 0.0;
  double period_s = 0.0;
  /// The parts of settle_s (s), for the record.
  double cycle_s = 0.0, latency_s = 0.0, slew_s = 0.0, decay_s = 0.0;
};

/// Least fraction of each alternation period the coils drive, for the default period.
inline constexpr double kDefaultDutyFloor = 0.55;
/// The shortest default period (s): the thesis rig's 50 Hz alternation.
inline constexpr double kDefaultMinPeriod_s = 0.020;

/// The alternation timing derived from the sensor and the amplifier (see above).
/// `max_gain_T_per_A`: the largest |G| entry of the rig (coil field at a sensor axis per ampere).
/// `period_s`: a period the user gave (NaN: the default period); a settle for a period that is
/// not a whole number of control periods includes one control period.
AlternationTiming DeriveAlternationTiming(const Rig& rig, const sensors::SensorSpec& sensor,
                                          const control::AmplifierConfig& amplifier,
                                          double max_gain_T_per_A, double eddy_tau_s,
                                          double control_rate_hz, double period_s);

/// "" if the sensors' conversion fits in the window (settle + conversion <= window), else
/// what overlaps by how much and the least window that would hold it.
std::string AlternationConversionProblem(const control::AlternationConfig& alternation,
                                         const sensors::SensorSpec& sensor);

}  // namespace magloc::sim
