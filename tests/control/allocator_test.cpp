// Allocation against independent truths: the SVD pseudo-inverse, the box limits, and the
// energy gradient by finite differences.
#include "magloc/control/allocator.h"

#include <random>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <gtest/gtest.h>

#include "magloc/control/levitation_controller.h"
#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"

namespace magloc::control {
namespace {

WrenchMatrix6 RandomA(int n, std::mt19937_64* rng) {
  std::normal_distribution<double> d(0.0, 1.0);
  WrenchMatrix6 A(6, n);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) A(k, i) = 0.01 * d(*rng);    // N/A
    for (int k = 3; k < 6; ++k) A(k, i) = 3e-4 * d(*rng);    // N m/A
  }
  return A;
}

// The 5-row reduced system (force, torque on e1, e2), unscaled.
Eigen::MatrixXd Reduce(const WrenchMatrix6& A, const Eigen::Vector3d& u) {
  Eigen::Vector3d e1, e2;
  PerpendicularBasis(u, &e1, &e2);
  Eigen::MatrixXd A5(5, A.cols());
  A5.topRows(3) = A.topRows<3>();
  A5.row(3) = e1.transpose() * A.bottomRows<3>();
  A5.row(4) = e2.transpose() * A.bottomRows<3>();
  return A5;
}

TEST(AllocatorTest, FeasibleRequestIsTheMinimumNormSolution) {
  std::mt19937_64 rng(7);
  const int n = 27;
  CurrentAllocator alloc(Eigen::VectorXd::Constant(n, 4.0));
  const Eigen::Vector3d u = Eigen::Vector3d(0.2, -0.1, 1.0).normalized();
  for (int trial = 0; trial < 20; ++trial) {
    const WrenchMatrix6 A = RandomA(n, &rng);
    // A request made from small currents is feasible.
    Eigen::VectorXd I0 = Eigen::VectorXd::Zero(n);
    std::uniform_real_distribution<double> ud(-0.5, 0.5);
    for (int i = 0; i < n; ++i) I0[i] = ud(rng);
    const Wrench w = A * I0;
    AllocationResult r;
    alloc.Allocate(A, u, w, &r);
    ASSERT_TRUE(r.feasible) << r.residual;
    const Eigen::MatrixXd A5 = Reduce(A, u);
    Eigen::VectorXd w5(5);
    w5 = A5 * I0;
    const Eigen::VectorXd pinv = A5.jacobiSvd(Eigen::ComputeThinU | Eigen::ComputeThinV).solve(w5);
    EXPECT_LT((Eigen::VectorXd(r.currents_A) - pinv).norm(), 1e-6 * pinv.norm());
    EXPECT_LE(Eigen::VectorXd(r.currents_A).norm(), I0.norm() + 1e-12);
  }
}

TEST(AllocatorTest, TorqueAboutTheAxisIsIgnored) {
  std::mt19937_64 rng(8);
  CurrentAllocator alloc(Eigen::VectorXd::Constant(27, 4.0));
  const WrenchMatrix6 A = RandomA(27, &rng);
  const Eigen::Vector3d u = Eigen::Vector3d(0.0, 0.3, 1.0).normalized();
  Wrench w;
  w << 1e-3, -2e-3, 1.5e-2, 1e-6, -2e-6, 0.0;
  AllocationResult a, b;
  alloc.Allocate(A, u, w, &a);
  w.tail<3>() += 5e-5 * u;
  alloc.Allocate(A, u, w, &b);
  EXPECT_LT((a.currents_A - b.currents_A).norm(), 1e-12);
}

TEST(AllocatorTest, InfeasibleRequestStaysWithinLimitsAndIsFlagged) {
  std::mt19937_64 rng(9);
  const int n = 27;
  Eigen::VectorXd limits = Eigen::VectorXd::Constant(n, 4.0);
  limits[3] = 1.0;
  CurrentAllocator alloc(limits);
  const Eigen::Vector3d u = Eigen::Vector3d::UnitZ();
  for (int trial = 0; trial < 20; ++trial) {
    const WrenchMatrix6 A = RandomA(n, &rng);
    Eigen::VectorXd I0 = Eigen::VectorXd::Constant(n, 0.0);
    std::uniform_real_distribution<double> ud(-40.0, 40.0);
    for (int i = 0; i < n; ++i) I0[i] = ud(rng);
    const Wrench w = A * I0;  // Needs ~10x the available current.
    AllocationResult r;
    alloc.Allocate(A, u, w, &r);
    EXPECT_FALSE(r.feasible);
    EXPECT_GT(r.residual, 1e-3);
    ASSERT_TRUE(r.currents_A.allFinite());
    for (int i = 0; i < n; ++i) EXPECT_LE(std::abs(r.currents_A[i]), limits[i]);
    EXPECT_GT(r.saturated_coils, 0);
    // Better than doing nothing.
    EXPECT_LT(r.residual, 1.0);
  }
}

TEST(AllocatorTest, MildlyOutOfRangeRequestIsRedistributedToFeasible) {
  // A single-row problem where the min-norm solution exceeds one limit but the others can
  // take the excess: [1 1 1] I = 9 with limits (2, 4, 4): min-norm (3, 3, 3) is out of range;
  // the answer is (2, 3.5, 3.5).
  CurrentAllocator alloc(Eigen::Vector3d(2.0, 4.0, 4.0));
  WrenchMatrix6 A = WrenchMatrix6::Zero(6, 3);
  A.row(2) << 1.0, 1.0, 1.0;
  Wrench w = Wrench::Zero();
  w(2) = 9.0;
  AllocationResult r;
  alloc.Allocate(A, Eigen::Vector3d::UnitZ(), w, &r);
  EXPECT_TRUE(r.feasible);
  EXPECT_NEAR(r.currents_A[0], 2.0, 1e-9);
  EXPECT_NEAR(r.currents_A[1], 3.5, 1e-6);
  EXPECT_NEAR(r.currents_A[2], 3.5, 1e-6);
}

TEST(AllocatorTest, NonFiniteInputGivesZeroCurrents) {
  CurrentAllocator alloc(Eigen::VectorXd::Constant(4, 4.0));
  WrenchMatrix6 A = WrenchMatrix6::Ones(6, 4);
  Wrench w = Wrench::Ones();
  w(0) = std::nan("");
  AllocationResult r;
  alloc.Allocate(A, Eigen::Vector3d::UnitZ(), w, &r);
  EXPECT_FALSE(r.feasible);
  EXPECT_EQ(r.currents_A.cwiseAbs().maxCoeff(), 0.0);
  w = Wrench::Ones();
  A(1, 2) = std::numeric_limits<double>::infinity();
  alloc.Allocate(A, Eigen::Vector3d::UnitZ(), w, &r);
  EXPECT_FALSE(r.feasible);
  EXPECT_EQ(r.currents_A.cwiseAbs().maxCoeff(), 0.0);
}

TEST(AllocatorTest, RejectsBadLimits) {
  EXPECT_THROW(CurrentAllocator(Eigen::VectorXd()), std::invalid_argument);
  EXPECT_THROW(CurrentAllocator(Eigen::Vector2d(1.0, 0.0)), std::invalid_argument);
}

TEST(WrenchMatrixTest, ForceIsTheGradientOfTheEnergyAndTorqueIsMCrossB) {
  const Rig rig = LoadRig(DefaultRigPath());
  const physics::CoilArrayField coils = physics::MakeCoilArray(rig, physics::CoilModelKind::kExact);
  MagnetPose pose;
  pose.position_m = Eigen::Vector3d(0.004, -0.007, 0.075);
  pose.direction = Eigen::Vector3d(0.1, 0.2, 1.0).normalized();
  const double M = rig.magnet.Moment_Am2();
  WrenchMatrix6 A;
  FillWrenchMatrix(coils, pose, M, &A);
  const Eigen::Vector3d m = M * pose.direction;
  const double h = 1e-6;
  for (int i : {0, 9, 14, 26}) {
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d dp = Eigen::Vector3d::Zero();
      dp[k] = h;
      const double ep = m.dot(coils.FieldPerAmp(i, pose.position_m + dp));
      const double em = m.dot(coils.FieldPerAmp(i, pose.position_m - dp));
      const double fd = (ep - em) / (2.0 * h);
      EXPECT_NEAR(A(k, i), fd, 1e-5 * A.col(i).head<3>().norm() + 1e-12) << i << " " << k;
    }
    const Eigen::Vector3d T = m.cross(coils.FieldPerAmp(i, pose.position_m));
    EXPECT_LT((A.col(i).tail<3>() - T).norm(), 1e-9 * T.norm() + 1e-15);
  }
  // Agrees with the physics module's own WrenchMatrix.
  const auto A2 = physics::WrenchMatrix(coils, pose, M);
  EXPECT_LT((Eigen::MatrixXd(A) - A2).norm(), 1e-9 * A2.norm());
}

}  // namespace
}  // namespace magloc::control

namespace magloc::control {
namespace {

TEST(AllocatorChangePenaltyTest, StaysWithinLimitsMeetsTheWrenchAndChangesLess) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> d(0.0, 1.0);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  const int n = 27;
  const Eigen::VectorXd limits = Eigen::VectorXd::Constant(n, 4.0);
  CurrentAllocator plain(limits), penalized(limits);
  penalized.set_change_weight(4.0);
  AllocationResult a, b;
  int feasible = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const WrenchMatrix6 A = RandomA(n, &rng);
    const Eigen::Vector3d u = Eigen::Vector3d(0.2 * d(rng), 0.2 * d(rng), 1.0).normalized();
    CoilVector prev(n);
    for (int i = 0; i < n; ++i) prev[i] = 4.0 * uni(rng);
    Wrench w;
    const double scale = trial % 3 == 0 ? 10.0 : 1.0;  // A third are far beyond the limits.
    for (int k = 0; k < 3; ++k) w(k) = scale * 0.02 * d(rng);
    for (int k = 3; k < 6; ++k) w(k) = scale * 6e-4 * d(rng);
    plain.Allocate(A, u, w, &a);
    penalized.Allocate(A, u, w, &b, &prev);
    ASSERT_TRUE(b.currents_A.allFinite());
    for (int i = 0; i < n; ++i) ASSERT_LE(std::abs(b.currents_A[i]), limits[i]) << trial;
    ASSERT_TRUE(std::isfinite(b.residual));
    if (a.feasible && a.saturated_coils == 0 && b.saturated_coils == 0) {
      ++feasible;
      // Same wrench, exactly, and no larger a jump from the previous currents.
      ASSERT_TRUE(b.feasible) << trial;
      EXPECT_LE((b.currents_A - prev).norm(), (a.currents_A - prev).norm() + 1e-9) << trial;
    }
  }
  EXPECT_GT(feasible, 500);
}

TEST(AllocatorFieldRowTest, TheWrenchComesFirstAndTheFieldGetsWhatTheLimitsLeave) {
  std::mt19937_64 rng(23);
  std::normal_distribution<double> d(0.0, 1.0);
  std::uniform_real_distribution<double> ud(-1.0, 1.0);
  const int n = 27;
  const Eigen::VectorXd limits = Eigen::VectorXd::Constant(n, 4.0);
  CurrentAllocator alloc(limits);
  int lowered = 0, reached = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const WrenchMatrix6 A = RandomA(n, &rng);
    const Eigen::Vector3d u = Eigen::Vector3d(0.2 * d(rng), 0.2 * d(rng), 1.0).normalized();
    CoilVector I0(n), field_row(n);
    for (int i = 0; i < n; ++i) {
      I0[i] = 2.0 * ud(rng);  // The wrench is feasible: made from currents within half the limit.
      field_row[i] = 1e-4 * d(rng);
    }
    const Wrench w = A * I0;
    // The most field any currents within the limits give, ignoring the wrench: no target
    // above it can be met, so half the trials ask for twice that.
    double max_field = 0.0;
    for (int i = 0; i < n; ++i) max_field += limits[i] * std::abs(field_row[i]);
    const bool impossible = trial % 2 == 0;
    const double target = impossible ? 2.0 * max_field : field_row.dot(I0);
    AllocationResult r, five;
    alloc.Allocate(A, u, w, field_row, target, &r);
    alloc.Allocate(A, u, w, &five);
    ASSERT_TRUE(five.feasible) << trial;
    for (int i = 0; i < n; ++i) ASSERT_LE(std::abs(r.currents_A[i]), limits[i]) << trial;
    // The wrench is met whatever the field target.
    const Eigen::MatrixXd A5 = Reduce(A, u);
    const Eigen::VectorXd w5 = A5 * Eigen::VectorXd(I0);
    const double miss = (A5 * Eigen::VectorXd(r.currents_A) - w5).norm() / w5.norm();
    EXPECT_LT(miss, 1e-5) << trial << (impossible ? " (impossible target)" : "");
    const double f = field_row.dot(r.currents_A);
    const double f5 = field_row.dot(five.currents_A);
    if (impossible) {
      EXPECT_LT(r.field_fraction, 1.0) << trial;
      // Never less field than the 5-row solution, and the fraction is what it got.
      EXPECT_GE(f, f5 - 1e-9 * max_field) << trial;
      EXPECT_NEAR(f, f5 + r.field_fraction * (target - f5), 1e-6 * max_field) << trial;
      if (r.field_fraction > 0.0) ++lowered;
    } else {
      EXPECT_EQ(r.field_fraction, 1.0) << trial;
      EXPECT_NEAR(f, target, 1e-6 * max_field) << trial;
      ++reached;
    }
  }
  EXPECT_GT(lowered, 100);  // Most impossible targets still gain field over the 5-row solution.
  EXPECT_EQ(reached, 150);
}

TEST(AllocatorHostileTest, MillionRandomRequestsGiveFiniteCurrentsWithinLimitsAndResidual) {
  std::mt19937_64 rng(20261216);
  std::uniform_real_distribution<double> mant(-1.0, 1.0);
  std::uniform_int_distribution<int> expo(-320, 308);
  std::uniform_int_distribution<int> pick(0, 9);
  auto hostile = [&]() {
    switch (pick(rng)) {
      case 0: return 0.0;
      case 1: return mant(rng);
      case 2: return std::numeric_limits<double>::max() * mant(rng);
      case 3: return std::numeric_limits<double>::denorm_min() * (pick(rng) - 5);
      default: return mant(rng) * std::pow(10.0, expo(rng));
    }
  };
  const int n = 3;  // Few coils: the guards, not the size, are under test (and it stays fast).
  const Eigen::VectorXd limits = Eigen::VectorXd::Constant(n, 4.0);
  CurrentAllocator alloc(limits);
  alloc.set_change_weight(4.0);
  AllocationResult r;
  WrenchMatrix6 A(6, n);
  CoilVector field_row(n), prev(n);
  long nonfinite_residual = 0;
  for (long trial = 0; trial < 1000000; ++trial) {
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < 6; ++k) A(k, i) = hostile();
      field_row[i] = hostile();
      prev[i] = std::clamp(hostile(), -4.0, 4.0);
    }
    Wrench w;
    for (int k = 0; k < 6; ++k) w(k) = hostile();
    const Eigen::Vector3d u(hostile(), hostile(), hostile());
    if (trial % 2 == 0) {
      alloc.Allocate(A, u, w, &r, trial % 4 == 0 ? &prev : nullptr);
    } else {
      alloc.Allocate(A, u, w, field_row, hostile(), &r, trial % 4 == 1 ? &prev : nullptr);
    }
    for (int i = 0; i < n; ++i) {
      ASSERT_TRUE(std::isfinite(r.currents_A[i])) << trial;
      ASSERT_LE(std::abs(r.currents_A[i]), 4.0) << trial;
    }
    if (!std::isfinite(r.residual) || r.residual < 0.0) ++nonfinite_residual;
  }
  EXPECT_EQ(nonfinite_residual, 0);
}

}  // namespace
}  // namespace magloc::control
