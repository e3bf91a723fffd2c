// Field models against independent truths: closed forms, brute-force Biot-Savart, limits,
// superposition, symmetry and Maxwell's equations.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"

namespace magloc::physics {
namespace {

// Plain Gauss-Legendre on [lo, hi] written independently of the library (Newton on P_n).
struct Quad {
  std::vector<double> x, w;
};
Quad GL(int n, double lo, double hi) {
  Quad q;
  for (int i = 0; i < n; ++i) {
    double t = std::cos(kPi * (i + 0.75) / (n + 0.5));
    double dp = 0;
    for (int it = 0; it < 50; ++it) {
      double p0 = 1, p1 = t;
      for (int k = 2; k <= n; ++k) {
        double p2 = ((2 * k - 1) * t * p1 - (k - 1) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      dp = n * (t * p1 - p0) / (t * t - 1);
      t -= p1 / dp;
    }
    q.x.push_back(0.5 * (lo + hi) + 0.5 * (hi - lo) * t);
    q.w.push_back((hi - lo) / ((1 - t * t) * dp * dp));
  }
  return q;
}

// Biot-Savart of a circular loop (radius a, current I, axis z) at (r, 0, z), trapezoid rule
// in phi (periodic integrand: converges geometrically).
FieldRZ BiotSavartLoop(double a, double I, double r, double z, int n = 4000) {
  Eigen::Vector3d B = Eigen::Vector3d::Zero();
  const Eigen::Vector3d x(r, 0, z);
  for (int k = 0; k < n; ++k) {
    const double phi = 2 * kPi * k / n;
    const Eigen::Vector3d y(a * std::cos(phi), a * std::sin(phi), 0);
    const Eigen::Vector3d dl(-a * std::sin(phi), a * std::cos(phi), 0);
    const Eigen::Vector3d d = x - y;
    B += dl.cross(d) / std::pow(d.norm(), 3);
  }
  B *= kMu0Over4Pi * I * 2 * kPi / n;
  return {B.x(), B.z()};
}

double OnAxisLoop(double a, double I, double z) {
  return kMu0 * I * a * a / (2 * std::pow(a * a + z * z, 1.5));
}

// Standard closed form for the on-axis field of a thick solenoid (current density J).
double OnAxisThick(const CoilGeometry& g, double I, double z) {
  const double J = g.turns * I / ((g.outer_radius_m - g.inner_radius_m) * g.height_m);
  const double b = 0.5 * g.height_m;
  // s ln((R2 + sqrt(R2^2 + s^2)) / (R1 + sqrt(R1^2 + s^2))), written with log1p so that it
  // stays accurate far from the coil where the ratio tends to 1.
  auto term = [&](double s) {
    const double r1 = g.inner_radius_m, r2 = g.outer_radius_m;
    const double q1 = std::hypot(r1, s), q2 = std::hypot(r2, s);
    const double num = (r2 - r1) + (r2 * r2 - r1 * r1) / (q1 + q2);
    return s * std::log1p(num / (r1 + q1));
  };
  return 0.5 * kMu0 * J * (term(z + b) - term(z - b));
}

// The cylinder's on-axis closed form.
double OnAxisCylinder(const MagnetSpec& m, double z) {
  const double R = 0.5 * m.diameter_m, L = m.length_m;
  return 0.5 * m.remanence_T *
         ((z + L / 2) / std::hypot(z + L / 2, R) - (z - L / 2) / std::hypot(z - L / 2, R));
}

double Rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

TEST(Cel, CompleteEllipticIntegralsKnownValues) {
  const double kc = std::sqrt(0.5);  // k = 1/sqrt(2)
  EXPECT_NEAR(Cel(kc, 1, 1, 1), 1.8540746773013719, 1e-15);
  EXPECT_NEAR(Cel(kc, 1, 1, kc * kc), 1.3506438810476755, 1e-15);
  EXPECT_NEAR(Cel(1.0, 1, 1, 1), kPi / 2, 1e-15);
}

TEST(Cel, MatchesQuadratureOfDefinition) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(0.01, 1.0), S(-2, 2);
  const Quad q = GL(200, 0, kPi / 2);
  for (int t = 0; t < 200; ++t) {
    const double kc = U(rng), p = (t % 4 == 0) ? 0.0 : U(rng) * 3, a = S(rng),
                 b = (p == 0.0) ? 0.0 : S(rng);
    double ref = 0;
    for (std::size_t i = 0; i < q.x.size(); ++i) {
      const double c2 = std::pow(std::cos(q.x[i]), 2), s2 = std::pow(std::sin(q.x[i]), 2);
      ref += q.w[i] * (a * c2 + b * s2) / ((c2 + p * s2) * std::sqrt(c2 + kc * kc * s2));
    }
    EXPECT_NEAR(Cel(kc, p, a, b), ref, 1e-12 * (std::abs(a) + std::abs(b) + 1)) << t;
  }
}

TEST(Loop, OnAxisClosedForm) {
  for (double z : {-0.3, -0.02, -1e-3, 0.0, 1e-4, 0.005, 0.05, 2.0}) {
    const FieldRZ f = LoopFieldRZ(0.01, 2.5, 0.0, z);
    EXPECT_LT(Rel(f.b_z, OnAxisLoop(0.01, 2.5, z)), 1e-13) << z;
    EXPECT_EQ(f.b_r, 0.0);
  }
}

TEST(Loop, OffAxisMatchesBiotSavart) {
  const double a = 0.0123;
  for (const auto& rz : std::vector<std::pair<double, double>>{
           {0.001, 0.002}, {0.006, -0.004}, {0.011, 0.0015}, {0.014, 0.0}, {0.05, 0.03},
           {0.2, -0.1}, {0.0125, 0.0002}}) {
    const FieldRZ f = LoopFieldRZ(a, 1.7, rz.first, rz.second);
    const FieldRZ ref = BiotSavartLoop(a, 1.7, rz.first, rz.second);
    const double scale = std::hypot(ref.b_r, ref.b_z);
    EXPECT_LT(std::abs(f.b_r - ref.b_r) / scale, 1e-10) << rz.first << "," << rz.second;
    EXPECT_LT(std::abs(f.b_z - ref.b_z) / scale, 1e-10) << rz.first << "," << rz.second;
  }
}

TEST(Loop, ContinuousNearAxis) {
  // Off-axis expansion of the on-axis field B0(z):
  //   b_z = B0 - r^2/4 B0'' + O(r^4),  b_r = -r/2 B0' + r^3/16 B0''' + O(r^5).
  const double a = 0.01, I = 1.0, z = 0.007;
  const double s = a * a + z * z, c = kMu0 * I * a * a / 2;
  const double d1 = -3 * z * c / std::pow(s, 2.5);
  const double d2 = c * (12 * z * z - 3 * a * a) / std::pow(s, 3.5);
  const double d3 = c * (45 * a * a * z - 60 * z * z * z) / std::pow(s, 4.5);
  const double b0 = OnAxisLoop(a, I, z);
  for (double r : {1e-12, 1e-9, 1e-7, 1e-5, 1e-4}) {
    const FieldRZ f = LoopFieldRZ(a, I, r, z);
    const double q = r * r / s;  // (r / rho)^2: size of the truncated terms
    EXPECT_LT(Rel(f.b_z, b0 - r * r / 4 * d2), 1e-13 + 2 * q * q) << r;
    const double br_series = -r / 2 * d1 + r * r * r / 16 * d3;
    // Absolute floor: b_r is computed to ~1e-15 of the local field scale.
    EXPECT_LT(std::abs(f.b_r - br_series), std::abs(br_series) * (1e-9 + 2 * q * q) + 1e-15 * b0)
        << r;
  }
}

TEST(Solenoid, MatchesIntegratedLoops) {
  // Thin solenoid = loops stacked along z (Gauss-Legendre, independent of the closed form).
  const double a = 0.004, b = 0.006, K = 1000.0;
  for (const auto& rz : std::vector<std::pair<double, double>>{
           {0.0, 0.02}, {0.002, 0.011}, {0.01, 0.0}, {0.006, -0.015}, {0.1, 0.05}, {0.003, 0.0}}) {
    // Composite GL over z' in [-b, b] (many panels: the points inside are 1 mm from the sheet).
    FieldRZ ref{0, 0};
    const int panels = 40;
    for (int p = 0; p < panels; ++p) {
      const Quad q = GL(20, -b + 2 * b * p / panels, -b + 2 * b * (p + 1) / panels);
      for (std::size_t i = 0; i < q.x.size(); ++i) {
        const FieldRZ l = LoopFieldRZ(a, K * q.w[i], rz.first, rz.second - q.x[i]);
        ref.b_r += l.b_r;
        ref.b_z += l.b_z;
      }
    }
    const FieldRZ f = SolenoidFieldRZ(a, b, K, rz.first, rz.second);
    const double scale = std::hypot(ref.b_r, ref.b_z);
    EXPECT_LT(std::abs(f.b_r - ref.b_r) / scale, 1e-10) << rz.first << "," << rz.second;
    EXPECT_LT(std::abs(f.b_z - ref.b_z) / scale, 1e-10) << rz.first << "," << rz.second;
  }
}

TEST(ThickCoil, OnAxisClosedForm) {
  const CoilGeometry g;
  const ThickCoilExact coil(g);
  for (double z : {-0.2, -0.05, -0.0285, -0.014, -0.01, 0.0, 0.003, 0.0135, 0.02, 0.075, 0.5}) {
    const FieldRZ f = coil.FieldPerAmp(0.0, z);
    // Far away both forms subtract nearly equal end terms: allow for that cancellation.
    EXPECT_LT(Rel(f.b_z, OnAxisThick(g, 1.0, z)), std::abs(z) <= 0.1 ? 1e-12 : 1e-10) << z;
    EXPECT_EQ(f.b_r, 0.0);
  }
}

TEST(ThickCoil, MatchesBruteForceLoopQuadrature) {
  // 2-D Gauss-Legendre of loops over the cross-section (the naive reference).
  const CoilGeometry g;
  const ThickCoilExact coil(g);
  const Quad qr = GL(40, g.inner_radius_m, g.outer_radius_m);
  const Quad qz = GL(60, -g.height_m / 2, g.height_m / 2);
  const double J = g.TurnDensity_pm2();
  for (const auto& rz : std::vector<std::pair<double, double>>{
           {0.0, -0.0285}, {0.019, -0.0285}, {0.0116, -0.0285}, {0.19, -0.0285},
           {0.0, 0.0335}, {0.05, 0.0735}, {0.03, 0.0}, {0.003, 0.0}}) {
    FieldRZ ref{0, 0};
    for (std::size_t i = 0; i < qr.x.size(); ++i) {
      for (std::size_t k = 0; k < qz.x.size(); ++k) {
        const FieldRZ l = LoopFieldRZ(qr.x[i], J * qr.w[i] * qz.w[k], rz.first, rz.second - qz.x[k]);
        ref.b_r += l.b_r;
        ref.b_z += l.b_z;
      }
    }
    const FieldRZ f = coil.FieldPerAmp(rz.first, rz.second);
    const double scale = std::hypot(ref.b_r, ref.b_z);
    EXPECT_LT(std::abs(f.b_r - ref.b_r) / scale, 1e-9) << rz.first << "," << rz.second;
    EXPECT_LT(std::abs(f.b_z - ref.b_z) / scale, 1e-9) << rz.first << "," << rz.second;
  }
}

TEST(ThickCoil, QuadratureConvergedNearAndInsideWinding) {
  // Panels vs a much finer rule, at 0.1 mm .. 10 mm from the winding, and inside it.
  const CoilGeometry g;
  const ThickCoilExact coil(g, 16), fine(g, 48);
  for (const auto& rz : std::vector<std::pair<double, double>>{
           {0.0061, 0.0}, {0.0126, 0.005}, {0.009, 0.0136}, {0.009, 0.0145}, {0.013, -0.0145},
           {0.02, 0.0}, {0.0095, -0.0285}, {0.009, 0.0}, {0.0124, 0.013}, {0.0063, -0.005},
           // far points (half-size rule): sensors below, workspace above, neighbours
           {0.0, -0.0285}, {0.0116, -0.0285}, {0.19, -0.0285}, {0.05, 0.0735}, {0.035, 0.0},
           {0.0, 0.0335}, {0.0, 0.5}, {0.8, 0.3}}) {
    Eigen::Matrix2d J1, J2;
    const FieldRZ a = coil.FieldPerAmpWithGradient(rz.first, rz.second, &J1);
    const FieldRZ b = fine.FieldPerAmpWithGradient(rz.first, rz.second, &J2);
    const double scale = std::hypot(b.b_r, b.b_z);
    EXPECT_LT(std::abs(a.b_r - b.b_r) / scale, 1e-12);
    EXPECT_LT(std::abs(a.b_z - b.b_z) / scale, 1e-12);
    EXPECT_LT((J1 - J2).norm() / J2.norm(), 1e-10);
  }
}

TEST(ThickCoil, InsideTheWindingAmpereAndGauss) {
  // Inside the winding, (curl B)_phi = dbr/dz - dbz/dr = mu0 J and div B = 0 (numerically, from
  // field values only), and the analytic gradient agrees with finite differences.
  const CoilGeometry g;
  const ThickCoilExact coil(g);
  const double J = g.TurnDensity_pm2(), h = 1e-6;
  for (const auto& rz : std::vector<std::pair<double, double>>{
           {0.009, 0.0}, {0.007, 0.01}, {0.0124, -0.013}, {0.0063, 0.005}}) {
    const double r = rz.first, z = rz.second;
    const FieldRZ f = coil.FieldPerAmp(r, z);
    const FieldRZ rp = coil.FieldPerAmp(r + h, z), rm = coil.FieldPerAmp(r - h, z);
    const FieldRZ zp = coil.FieldPerAmp(r, z + h), zm = coil.FieldPerAmp(r, z - h);
    const double dbr_dr = (rp.b_r - rm.b_r) / (2 * h), dbz_dr = (rp.b_z - rm.b_z) / (2 * h);
    const double dbr_dz = (zp.b_r - zm.b_r) / (2 * h), dbz_dz = (zp.b_z - zm.b_z) / (2 * h);
    EXPECT_NEAR(dbr_dz - dbz_dr, kMu0 * J, 1e-6 * kMu0 * J) << r << "," << z;
    EXPECT_NEAR(dbr_dr + f.b_r / r + dbz_dz, 0.0, 1e-6 * kMu0 * J) << r << "," << z;
    Eigen::Matrix2d Ja;
    coil.FieldPerAmpWithGradient(r, z, &Ja);
    EXPECT_NEAR(Ja(0, 0), dbr_dr, 1e-6 * kMu0 * J);
    EXPECT_NEAR(Ja(0, 1), dbr_dz, 1e-6 * kMu0 * J);
    EXPECT_NEAR(Ja(1, 0), dbz_dr, 1e-6 * kMu0 * J);
    EXPECT_NEAR(Ja(1, 1), dbz_dz, 1e-6 * kMu0 * J);
  }
}

TEST(ThickCoil, SuperpositionOfRadialAndAxialHalves) {
  CoilGeometry g;  // R1 6.25, R2 12.5 mm, H 27 mm, 1000 turns
  CoilGeometry inner = g, outer = g;
  inner.outer_radius_m = outer.inner_radius_m = 9.375e-3;
  inner.turns = outer.turns = 500;
  const ThickCoilExact whole(g), a(inner), b(outer);
  // Axial halves: two coils of height H/2, 500 turns, centred at +-H/4.
  CoilGeometry half = g;
  half.height_m = g.height_m / 2;
  half.turns = 500;
  CoilSpec lo, hi;
  lo.centre_m = {0, 0, -g.height_m / 4};
  hi.centre_m = {0, 0, g.height_m / 4};
  for (CoilSpec* c : {&lo, &hi}) {
    c->inner_radius_m = half.inner_radius_m;
    c->outer_radius_m = half.outer_radius_m;
    c->height_m = half.height_m;
    c->turns = half.turns;
  }
  const CoilArrayField halves({lo, hi}, std::make_shared<ThickCoilExact>(half));
  for (const auto& rz : std::vector<std::pair<double, double>>{
           {0.0, 0.03}, {0.02, -0.0285}, {0.004, 0.001}, {0.1, 0.06}}) {
    const FieldRZ w = whole.FieldPerAmp(rz.first, rz.second);
    const FieldRZ fa = a.FieldPerAmp(rz.first, rz.second), fb = b.FieldPerAmp(rz.first, rz.second);
    const double scale = std::hypot(w.b_r, w.b_z);
    EXPECT_LT(std::abs(fa.b_r + fb.b_r - w.b_r) / scale, 1e-12);
    EXPECT_LT(std::abs(fa.b_z + fb.b_z - w.b_z) / scale, 1e-12);
    const Eigen::Vector3d B = halves.Field(Eigen::Vector2d(1, 1), {rz.first, 0, rz.second});
    EXPECT_LT(std::abs(B.x() - w.b_r) / scale, 1e-12);
    EXPECT_LT(std::abs(B.z() - w.b_z) / scale, 1e-12);
  }
}

TEST(ThickCoil, MirrorSymmetry) {
  const ThickCoilExact coil(CoilGeometry{});
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> R(0, 0.2), Z(0.0, 0.15);
  for (int t = 0; t < 50; ++t) {
    const double r = R(rng), z = Z(rng);
    Eigen::Matrix2d Jp, Jm;
    const FieldRZ p = coil.FieldPerAmpWithGradient(r, z, &Jp);
    const FieldRZ m = coil.FieldPerAmpWithGradient(r, -z, &Jm);
    EXPECT_DOUBLE_EQ(p.b_r, -m.b_r);
    EXPECT_DOUBLE_EQ(p.b_z, m.b_z);
    EXPECT_NEAR(Jp(0, 0), -Jm(0, 0), 1e-12 * Jp.norm());
    EXPECT_NEAR(Jp(1, 1), -Jm(1, 1), 1e-12 * Jp.norm());
    EXPECT_NEAR(Jp(0, 1), Jm(0, 1), 1e-12 * Jp.norm());
  }
}

TEST(ThickCoil, FarFieldIsDipoleOfSameMoment) {
  // Moment N I pi (R1^2 + R1 R2 + R2^2)/3; the next multipole (octupole) falls off as
  // (size/distance)^2 relative, so the error must shrink ~4x per doubling of the distance.
  const CoilGeometry g;
  const ThickCoilExact coil(g);
  const double m = g.turns * kPi * (std::pow(g.inner_radius_m, 2) +
                                    g.inner_radius_m * g.outer_radius_m +
                                    std::pow(g.outer_radius_m, 2)) / 3;
  EXPECT_DOUBLE_EQ(g.MomentPerAmp_Am2(), m);
  const Eigen::Vector3d dir = Eigen::Vector3d(0.6, 0, 0.8);
  double prev = 0;
  for (double d : {0.25, 0.5, 1.0, 2.0}) {
    const Eigen::Vector3d at = d * dir;
    const FieldRZ f = coil.FieldPerAmp(at.x(), at.z());
    const Eigen::Vector3d ref = DipoleField({0, 0, m}, Eigen::Vector3d::Zero(), at);
    const double err = std::hypot(f.b_r - ref.x(), f.b_z - ref.z()) / ref.norm();
    if (prev > 0) {
      EXPECT_NEAR(prev / err, 4.0, 0.2) << d;
    }
    prev = err;
    if (d >= 1.0) {
      EXPECT_LT(err, 1e-3);
    }
  }
}

// Numerical divergence, curl, and gradient-vs-finite-difference of a coil array field with a
// tilted, off-origin coil.
TEST(CoilArray, MaxwellAndGradient) {
  CoilSpec c;
  c.centre_m = {0.01, -0.02, 0.03};
  c.axis = Eigen::Vector3d(0.3, -0.2, 1.0).normalized();
  c.gain = 1.2;
  const CoilArrayField exact({c}, std::make_shared<ThickCoilExact>(CoilGeometry{}));
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(-0.1, 0.1);
  int tested = 0;
  while (tested < 40) {
    const Eigen::Vector3d p(U(rng), U(rng), U(rng) + 0.03);
    if (InsideCoilWinding(c, p) ||
        CoilGeometry{}.DistanceToWinding((p - c.centre_m - (p - c.centre_m).dot(c.axis) * c.axis).norm(),
                                         (p - c.centre_m).dot(c.axis)) < 2e-3) {
      continue;
    }
    ++tested;
    Eigen::Matrix3d G;
    exact.FieldPerAmpWithGradient(0, p, &G);
    Eigen::Matrix3d Gfd;
    const double h = 1e-6;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(k);
      Gfd.col(k) = (exact.FieldPerAmp(0, p + e) - exact.FieldPerAmp(0, p - e)) / (2 * h);
    }
    EXPECT_LT((G - Gfd).norm() / G.norm(), 1e-6) << p.transpose();
    EXPECT_LT(std::abs(Gfd.trace()) / Gfd.norm(), 1e-6);             // div B = 0
    EXPECT_LT((Gfd - Gfd.transpose()).norm() / Gfd.norm(), 1e-6);   // curl B = 0
  }
}

TEST(CoilArray, GradientOnAxisAndTiltedPlacement) {
  // A coil with axis +x must give at (x, 0, 0) the on-axis field along +x.
  CoilSpec c;
  c.axis = {1, 0, 0};
  const CoilGeometry g;
  const CoilArrayField arr({c}, std::make_shared<ThickCoilExact>(g));
  Eigen::Matrix3d G;
  const Eigen::Vector3d B = arr.FieldPerAmpWithGradient(0, {0.04, 0, 0}, &G);
  EXPECT_LT(Rel(B.x(), OnAxisThick(g, 1, 0.04)), 1e-12);
  EXPECT_LT(std::hypot(B.y(), B.z()), 1e-15);
  const double h = 1e-6;
  const double dbx = (OnAxisThick(g, 1, 0.04 + h) - OnAxisThick(g, 1, 0.04 - h)) / (2 * h);
  EXPECT_LT(Rel(G(0, 0), dbx), 1e-6);
  EXPECT_NEAR(G(1, 1), -0.5 * dbx, 1e-6 * std::abs(dbx));
  EXPECT_NEAR(G(2, 2), -0.5 * dbx, 1e-6 * std::abs(dbx));
}

TEST(Cylinder, OnAxisClosedForm) {
  const MagnetSpec m;
  MagnetPose pose;
  pose.position_m = {0.01, 0.02, 0.08};
  pose.direction = Eigen::Vector3d(1, 2, 2) / 3.0;
  for (double z : {-0.1, -0.01, -0.0032, 0.0, 0.001, 0.004, 0.02, 0.08}) {
    const Eigen::Vector3d at = pose.position_m + z * pose.direction;
    const Eigen::Vector3d B = CylinderMagnetField(m, pose, at);
    EXPECT_LT(Rel(B.dot(pose.direction), OnAxisCylinder(m, z)), 1e-12) << z;
    EXPECT_LT((B - B.dot(pose.direction) * pose.direction).norm(), 1e-13 * B.norm());
  }
}

TEST(Cylinder, MatchesIntegratedLoopsOffAxis) {
  const MagnetSpec m;
  MagnetPose pose;  // at origin, along z
  const double R = m.diameter_m / 2, L = m.length_m, K = m.remanence_T / kMu0;
  const Quad q = GL(80, -L / 2, L / 2);
  for (const Eigen::Vector3d& at : {Eigen::Vector3d(0.005, 0, 0.001), Eigen::Vector3d(0.0, 0.01, 0.01),
                                    Eigen::Vector3d(0.03, 0.02, -0.05), Eigen::Vector3d(0.0, 0.06, 0.08)}) {
    const double r = std::hypot(at.x(), at.y());
    FieldRZ ref{0, 0};
    for (std::size_t i = 0; i < q.x.size(); ++i) {
      const FieldRZ l = LoopFieldRZ(R, K * q.w[i], r, at.z() - q.x[i]);
      ref.b_r += l.b_r;
      ref.b_z += l.b_z;
    }
    const Eigen::Vector3d B = CylinderMagnetField(m, pose, at);
    const Eigen::Vector3d Bref(ref.b_r * at.x() / r, ref.b_r * at.y() / r, ref.b_z);
    EXPECT_LT((B - Bref).norm() / Bref.norm(), 1e-10) << at.transpose();
  }
}

TEST(Cylinder, FarFieldIsDipole) {
  const MagnetSpec m;
  MagnetPose pose;
  pose.position_m = {0.0, 0.0, 0.08};
  pose.direction = Eigen::Vector3d(0.0, 0.6, 0.8);
  double prev = 0;
  for (double d : {0.025, 0.05, 0.1, 0.2}) {
    const Eigen::Vector3d at = pose.position_m + d * Eigen::Vector3d(0.48, -0.6, -0.64);
    const Eigen::Vector3d B = CylinderMagnetField(m, pose, at);
    const Eigen::Vector3d Bd =
        DipoleField(m.Moment_Am2() * pose.direction, pose.position_m, at);
    const double err = (B - Bd).norm() / Bd.norm();
    if (prev > 0) {
      EXPECT_NEAR(prev / err, 4.0, 0.3) << d;
    }
    prev = err;
    if (d >= 0.1) {
      EXPECT_LT(err, 1e-3) << d;
    }
  }
  // An equal-aspect cylinder (L = D) has a vanishing octupole only for L/D = sqrt(3)/2; for
  // L = D the correction is small: DESIGN.md quotes <= 0.25% at the sensors.
}

TEST(Cylinder, DipoleModelErrorAtSensorsOverWorkspace) {
  // DESIGN.md: for the default magnet the dipole model's error at the sensors is a median
  // ~0.04%, at most ~0.25% over the workspace.
  const Rig rig = LoadRig(DefaultRigPath());
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> U(-1, 1),
      Z(rig.workspace.z_min_m, rig.workspace.z_max_m);
  std::vector<double> errs;
  while (errs.size() < 16 * 400) {
    MagnetPose pose;
    Eigen::Vector3d p(U(rng), U(rng), 0);
    if (p.squaredNorm() > 1) continue;
    pose.position_m = rig.workspace.xy_radius_m * p + Eigen::Vector3d(0, 0, Z(rng));
    pose.direction = Eigen::Vector3d(U(rng), U(rng), U(rng)).normalized();
    for (const SensorSite& s : rig.sensors) {
      const Eigen::Vector3d bc = CylinderMagnetField(rig.magnet, pose, s.position_m);
      const Eigen::Vector3d bd =
          DipoleField(rig.magnet.Moment_Am2() * pose.direction, pose.position_m, s.position_m);
      errs.push_back((bc - bd).norm() / bc.norm());
    }
  }
  std::sort(errs.begin(), errs.end());
  const double median = errs[errs.size() / 2], p95 = errs[errs.size() * 95 / 100],
               worst = errs.back();
  std::printf("[ cylinder vs dipole at the sensors, %zu pairs ] median %.4f%%, p95 %.4f%%, "
              "max %.4f%%\n", errs.size(), 100 * median, 100 * p95, 100 * worst);
  EXPECT_LT(median, 1e-3);
  EXPECT_LT(worst, 5e-3);
}

TEST(Rig, DesignNumbers) {
  const Rig rig = LoadRig(DefaultRigPath());
  const CoilArrayField coils = MakeCoilArray(rig, CoilModelKind::kExact);
  const Eigen::MatrixXd G = GainMatrix(rig, coils);
  ASSERT_EQ(G.rows(), 48);
  ASSERT_EQ(G.cols(), 27);
  double max_gauss = 0;
  for (int s = 0; s < 16; ++s) {
    for (int i = 0; i < 27; ++i) {
      max_gauss = std::max(max_gauss, 4.0 * G.block<3, 1>(3 * s, i).norm() * kGaussPerTesla);
    }
  }
  EXPECT_NEAR(max_gauss, 114, 10);  // DESIGN.md: up to ~114 G at 4 A
  // Magnet 100 mm above the sensor plane makes at most ~0.37 G at the sensors.
  MagnetPose pose;
  pose.position_m = {0, 0, 0.1};
  double bmax = 0;
  for (const SensorSite& s : rig.sensors) {
    bmax = std::max(bmax, CylinderMagnetField(rig.magnet, pose, s.position_m).norm());
  }
  EXPECT_NEAR(bmax * kGaussPerTesla, 0.37, 0.05);
}

TEST(Rig, GainMatrixMatchesFieldPerAmpAndAxes) {
  Rig rig = LoadRig(DefaultRigPath());
  // Rotate sensor 3's axes to check the projection.
  rig.sensors[3].axes = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  const CoilArrayField coils = MakeCoilArray(rig, CoilModelKind::kExact);
  const Eigen::MatrixXd G = GainMatrix(rig, coils);
  for (int s = 0; s < rig.num_sensors(); ++s) {
    for (int i = 0; i < rig.num_coils(); ++i) {
      const Eigen::Vector3d b = coils.FieldPerAmp(i, rig.sensors[static_cast<std::size_t>(s)].position_m);
      for (int a = 0; a < 3; ++a) {
        EXPECT_DOUBLE_EQ(G(3 * s + a, i), rig.sensors[static_cast<std::size_t>(s)].axes.row(a).dot(b));
      }
    }
  }
  // Superposition: G I equals the summed field at every axis.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(-4, 4);
  Eigen::VectorXd I(rig.num_coils());
  for (int i = 0; i < I.size(); ++i) I[i] = U(rng);
  const Eigen::VectorXd y = G * I;
  for (int s = 0; s < rig.num_sensors(); ++s) {
    const Eigen::Vector3d B = rig.sensors[static_cast<std::size_t>(s)].axes *
                              coils.Field(I, rig.sensors[static_cast<std::size_t>(s)].position_m);
    EXPECT_LT((B - y.segment<3>(3 * s)).norm(), 1e-12 * y.norm());
  }
}

}  // namespace
}  // namespace magloc::physics
