// Dipole Jacobians vs Ceres autodiff; wrench matrix vs finite differences of the energy -m.B.
#include <cmath>
#include <random>

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"

namespace magloc::physics {
namespace {

using Jet6 = ceres::Jet<double, 6>;

TEST(Dipole, ClosedFormOnAndAcrossAxis) {
  // On the axis B = mu0 m / (2 pi z^3); in the equatorial plane B = -mu0 m / (4 pi r^3).
  const double m = 0.208;
  const Eigen::Vector3d u(0, 0, 1);
  const Eigen::Vector3d on = DipoleField(m * u, {0, 0, 0}, {0, 0, 0.07});
  EXPECT_NEAR(on.z(), kMu0 * m / (2 * kPi * std::pow(0.07, 3)), 1e-9 * on.norm());
  const Eigen::Vector3d eq = DipoleField(m * u, {0, 0, 0}, {0.05, 0, 0});
  EXPECT_NEAR(eq.z(), -kMu0 * m / (4 * kPi * std::pow(0.05, 3)), 1e-9 * eq.norm());
  EXPECT_NEAR(eq.x(), 0.0, 1e-20);
}

TEST(Dipole, JacobiansMatchCeresAutodiff) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int t = 0; t < 100; ++t) {
    const Eigen::Vector3d p(0.08 * U(rng), 0.08 * U(rng), 0.06 + 0.04 * std::abs(U(rng)));
    const Eigen::Vector3d u = Eigen::Vector3d(U(rng), U(rng), U(rng)).normalized();
    const Eigen::Vector3d x(0.06 * U(rng), 0.06 * U(rng), 0.0);
    const double M = 0.208;
    Eigen::Matrix<Jet6, 3, 1> pj, mj, xj;
    for (int k = 0; k < 3; ++k) {
      pj[k] = Jet6(p[k], k);
      mj[k] = Jet6(M * u[k], 3 + k);
      xj[k] = Jet6(x[k]);
    }
    const Eigen::Matrix<Jet6, 3, 1> Bj = DipoleFieldT<Jet6>(mj, pj, xj);
    Eigen::Matrix3d Jp, Ju;
    const Eigen::Vector3d B = DipoleFieldWithJacobians(M, p, u, x, &Jp, &Ju);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(B[i], Bj[i].a, 1e-12 * B.norm());
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(Jp(i, k), Bj[i].v[k], 1e-9 * Jp.norm()) << t;
        EXPECT_NEAR(Ju(i, k), M * Bj[i].v[3 + k], 1e-9 * Ju.norm()) << t;
      }
    }
    const Eigen::Matrix3d G = DipoleFieldGradient(M * u, p, x);
    EXPECT_LT((G + Jp).norm(), 1e-12 * G.norm());
    EXPECT_LT(std::abs(G.trace()), 1e-9 * G.norm());
    EXPECT_LT((G - G.transpose()).norm(), 1e-9 * G.norm());
  }
}

class WrenchTest : public ::testing::TestWithParam<CoilModelKind> {};

TEST_P(WrenchTest, ForceIsGradientOfEnergyAndTorqueIsMCrossB) {
  const Rig rig = LoadRig(DefaultRigPath());
  const CoilArrayField coils = MakeCoilArray(rig, GetParam());
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> U(-1, 1);
  const double M = rig.magnet.Moment_Am2();
  for (int t = 0; t < 5; ++t) {
    MagnetPose pose;
    pose.position_m = {0.05 * U(rng), 0.05 * U(rng), 0.08 + 0.02 * U(rng)};
    pose.direction = Eigen::Vector3d(0.3 * U(rng), 0.3 * U(rng), 1).normalized();
    const auto A = WrenchMatrix(coils, pose, M);
    ASSERT_EQ(A.cols(), rig.num_coils());
    const Eigen::Vector3d m = M * pose.direction;
    for (int i = 0; i < coils.num_coils(); ++i) {
      // U = -m.B; F = -grad U by central differences.
      const double h = 1e-6;
      Eigen::Vector3d F;
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(k);
        const double Up = -m.dot(coils.FieldPerAmp(i, pose.position_m + e));
        const double Um = -m.dot(coils.FieldPerAmp(i, pose.position_m - e));
        F[k] = -(Up - Um) / (2 * h);
      }
      EXPECT_LT((A.block<3, 1>(0, i) - F).norm(), 1e-6 * F.norm() + 1e-15) << i;
      // Torque: m x B, and -dU/dtheta for small rotations of m about each axis.
      const Eigen::Vector3d B = coils.FieldPerAmp(i, pose.position_m);
      EXPECT_LT((A.block<3, 1>(3, i) - m.cross(B)).norm(), 1e-14 * m.norm() * B.norm());
      for (int k = 0; k < 3; ++k) {
        const double th = 1e-6;
        const Eigen::Vector3d mp = Eigen::AngleAxisd(th, Eigen::Vector3d::Unit(k)) * m;
        const Eigen::Vector3d mm = Eigen::AngleAxisd(-th, Eigen::Vector3d::Unit(k)) * m;
        const double dU = (-mp.dot(B) + mm.dot(B)) / (2 * th);
        EXPECT_NEAR(A(3 + k, i), -dU, 1e-6 * m.norm() * B.norm());
      }
      // The torque about the magnet axis vanishes (5 DOF).
      EXPECT_NEAR((A.block<3, 1>(3, i).dot(pose.direction)), 0.0, (1e-12 * m.norm()) * B.norm());
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Models, WrenchTest,
                         ::testing::Values(CoilModelKind::kExact, CoilModelKind::kTable));

}  // namespace
}  // namespace magloc::physics
