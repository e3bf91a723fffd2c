#include "magloc/control/plant.h"

#include <stdexcept>

#include "magloc/control/levitation_controller.h"
#include "magloc/core/units.h"

namespace magloc::control {

MagnetPlant::MagnetPlant(const MagnetSpec& magnet,
                         std::shared_ptr<const physics::CoilArrayField> coils,
                         const PlantConfig& config, const PlantState& initial)
    : magnet_(magnet), coils_(std::move(coils)), config_(config), state_(initial) {
  if (!(config_.field_refresh_m >= 0.0)) throw std::invalid_argument("plant: field_refresh_m < 0");
  if (!coils_) throw std::invalid_argument("plant: no coils");
  mass_kg_ = magnet_.Mass_kg();
  inertia_kgm2_ = magnet_.TransverseInertia_kgm2();
  moment_Am2_ = magnet_.Moment_Am2();
  state_.pose.direction.normalize();
}

void MagnetPlant::Refresh() const {
  const int n = coils_->num_coils();
  cache_B_.resize(3, n);
  cache_G_.resize(9, n);
  Eigen::Matrix3d G;
  for (int i = 0; i < n; ++i) {
    cache_B_.col(i) = coils_->FieldPerAmpWithGradient(i, state_.pose.position_m, &G);
    cache_G_.col(i) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(G.data());
  }
  cache_p_ = state_.pose.position_m;
  cache_valid_ = true;
  ++evaluations_;
}

Wrench MagnetPlant::CoilWrench(const CoilVector& currents_A) const {
  if (!cache_valid_ ||
      (state_.pose.position_m - cache_p_).norm() > config_.field_refresh_m) {
    Refresh();
  }
  const Eigen::Vector3d m = moment_Am2_ * state_.pose.direction;
  const Eigen::Vector3d dp = state_.pose.position_m - cache_p_;
  Eigen::Vector3d B = config_.background_field_T;
  Eigen::Vector3d F = Eigen::Vector3d::Zero();
  for (int i = 0; i < coils_->num_coils(); ++i) {
    const double c = currents_A[i];
    if (c == 0.0) continue;
    const Eigen::Map<const Eigen::Matrix3d> G(cache_G_.col(i).data());
    B += c * (cache_B_.col(i) + G * dp);
    F += c * (G.transpose() * m);
  }
  Wrench w;
  w.head<3>() = F;
  w.tail<3>() = m.cross(B);
  return w;
}

void MagnetPlant::Step(const CoilVector& currents_A, double dt_s) {
  const Wrench w = CoilWrench(currents_A);
  PlantState& s = state_;
  const Eigen::Vector3d accel = (w.head<3>() - config_.linear_damping_Nspm * s.velocity_mps) /
                                    mass_kg_ -
                                Eigen::Vector3d(0.0, 0.0, kGravity_mps2);
  s.velocity_mps += dt_s * accel;
  s.pose.position_m += dt_s * s.velocity_mps;
  const Eigen::Vector3d& u = s.pose.direction;
  Eigen::Vector3d torque = w.tail<3>() - config_.angular_damping_Nmsprad * s.angular_velocity_radps;
  torque -= u * u.dot(torque);
  s.angular_velocity_radps += dt_s * torque / inertia_kgm2_;
  s.angular_velocity_radps -= u * u.dot(s.angular_velocity_radps);
  s.pose.direction = RotateDirection(u, dt_s * s.angular_velocity_radps);
}

}  // namespace magloc::control
