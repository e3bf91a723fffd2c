// `magloc field` end to end: JSON output against independent closed forms, and clear errors.
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/magloc_cli.h"

namespace {

using magloc::test::RunMagloc;
using Result = magloc::test::CliResult;

constexpr double kPi = 3.14159265358979323846;
constexpr double kMu0 = 4e-7 * kPi;

TEST(FieldCli, DipoleMatchesClosedFormTo1e9) {
  // Magnet at (10, -20, 80) mm along (0.6, 0, 0.8); moment B_r V / mu0 of the default magnet.
  const Result r = RunMagloc("field --magnet 10,-20,80,0.6,0,0.8 --model dipole --at 19,19,0 "
                       "--at -57,57,0 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  const double D = 6.35e-3, L = 6.35e-3;
  const double m = 1.3 * kPi * D * D / 4 * L / kMu0;
  const double u[3] = {0.6, 0, 0.8}, p[3] = {0.010, -0.020, 0.080};
  ASSERT_EQ(j["points"].size(), 2u);
  for (const auto& pt : j["points"]) {
    double P[3], R2 = 0, uP = 0;
    for (int k = 0; k < 3; ++k) {
      P[k] = pt["at_mm"][k].get<double>() * 1e-3 - p[k];
      R2 += P[k] * P[k];
      uP += u[k] * P[k];
    }
    const double R = std::sqrt(R2);
    double err = 0, norm = 0;
    for (int k = 0; k < 3; ++k) {
      const double B = 1e-7 * m * (3 * uP * P[k] / std::pow(R, 5) - u[k] / std::pow(R, 3));
      err += std::pow(pt["B_T"][k].get<double>() - B, 2);
      norm += B * B;
    }
    EXPECT_LT(std::sqrt(err / norm), 1e-9);
  }
}

TEST(FieldCli, CylinderAndCoilOnAxisClosedForms) {
  // Cylinder on its axis: B_z = B_r/2 [(z+L/2)/sqrt((z+L/2)^2+R^2) - (z-L/2)/sqrt(...)].
  Result r = RunMagloc("field --magnet 0,0,80,0,0,1 --model cylinder --at 0,0,0 --at 0,0,90 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  auto j = nlohmann::json::parse(r.out);
  const double R = 3.175e-3, L = 6.35e-3;
  for (const auto& pt : j["points"]) {
    const double z = pt["at_mm"][2].get<double>() * 1e-3 - 0.080;
    const double ref = 0.65 * ((z + L / 2) / std::hypot(z + L / 2, R) -
                               (z - L / 2) / std::hypot(z - L / 2, R));
    EXPECT_LT(std::abs(pt["B_T"][2].get<double>() - ref) / std::abs(ref), 1e-9);
  }
  // Coil 9 (centre (0, 15.155445, 28.5) mm) at 4 A on its axis, exact and table models.
  for (const std::string model : {"exact", "table"}) {
    r = RunMagloc("field --coil 9 --current 4 --model " + model +
            " --at 0,15.155445,0 --at 0,15.155445,70 --json");
    ASSERT_EQ(r.status, 0) << r.out;
    j = nlohmann::json::parse(r.out);
    for (const auto& pt : j["points"]) {
      const double z = pt["at_mm"][2].get<double>() * 1e-3 - 0.0285, b = 0.0135;
      const double r1 = 6.25e-3, r2 = 12.5e-3, J = 4 * 1000 / ((r2 - r1) * 0.027);
      auto term = [&](double s) {
        return s * std::log((r2 + std::hypot(r2, s)) / (r1 + std::hypot(r1, s)));
      };
      const double ref = 0.5 * kMu0 * J * (term(z + b) - term(z - b));
      EXPECT_LT(std::abs(pt["B_T"][2].get<double>() - ref) / ref,
                model == "exact" ? 1e-9 : 1e-5) << model;
    }
  }
}

TEST(FieldCli, GainMatrixShape) {
  const Result r = RunMagloc("field --gain-matrix --json");
  ASSERT_EQ(r.status, 0);
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["G"].size(), 48u);
  EXPECT_EQ(j["G"][0].size(), 27u);
}

TEST(FieldCli, BadFlagsExitWith2) {
  for (const char* args :
       {"field --coil 27 --at 0,0,0", "field --coil 9", "field --magnet 0,0,80,0,0,2 --at 0,0,0",
        "field --magnet 0,0,80,0,0,1 --at 0,0,80", "field --coil 9 --at 9,15,28",
        "field --magnet 0,0,80,0,0,1 --model exact --at 0,0,0", "field --at 1,2,3",
        "field --magnet 1,2 --at 0,0,0", "field --coil 1 --model cylinder --at 0,0,0",
        "field --gain-matrix --at 0,0,0", "field --magnet 0,0,80,0,0,1 --at 0,x,0"}) {
    EXPECT_EQ(RunMagloc(args).status, 2) << args;
  }
}

}  // namespace

namespace {

TEST(FieldCli, BenchFieldJson) {
  const Result r = RunMagloc("bench field --seconds 0.001 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* k : {"dipole_field", "dipole_field_with_jacobians", "cylinder_field",
                        "coil_field_table", "coil_field_exact", "gain_matrix_table",
                        "wrench_matrix_table"}) {
    ASSERT_TRUE(j["results"].contains(k)) << k;
    EXPECT_GT(j["results"][k]["per_second"].get<double>(), 0.0) << k;
  }
}

}  // namespace
