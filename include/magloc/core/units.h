// Units used at the I/O edges. Inside the code everything is SI: metres, tesla, amperes,
// seconds, radians. Gauss and millimetres appear only in CLI flags, CSV columns and the viewer,
// and the variables that hold them are named so (`_mm`, `_gauss`).
#pragma once

namespace magloc {

constexpr double kPi = 3.14159265358979323846;
/// Vacuum permeability mu0 in T m / A (the pre-2019 exact value; the 2019 SI value differs
/// by 5e-10 relative, far below anything this project can measure).
constexpr double kMu0 = 4.0e-7 * kPi;
/// mu0 / (4 pi) in T m / A.
constexpr double kMu0Over4Pi = 1.0e-7;
constexpr double kGaussPerTesla = 1.0e4;
constexpr double kTeslaPerGauss = 1.0e-4;
constexpr double kMmPerM = 1.0e3;
constexpr double kMPerMm = 1.0e-3;
constexpr double kGravity_mps2 = 9.80665;

}  // namespace magloc
