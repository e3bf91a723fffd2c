// MagnetPlant: the levitated magnet as a rigid body over the REAL (perturbed) coils.
//
// In:  coil currents (A, the amplifiers' actual currents), a fixed step dt.
// Out: the true pose, velocity and angular rate (the ground truth; only simulated sensors,
//      trackers and the scoring may read it).
//
// Dynamics (point dipole m = M_T u in the coils' field B_c plus a uniform background B_e):
//   m_kg dv/dt = sum_i I_i grad(m . B_i)(p) - m_kg g z - c_v v
//   J_t dw/dt  = m x (sum_i I_i B_i(p) + B_e) - c_w w          (w kept perpendicular to u)
//   du/dt = w x u
// The spin about u is irrelevant for a cylinder (no torque about u). Semi-implicit Euler (the
// velocities first, then the pose with the new velocities); the direction is advanced by an
// exact rotation and renormalized.
#pragma once

#include <memory>

#include <Eigen/Core>

#include "magloc/control/allocator.h"
#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"

namespace magloc::control {

struct PlantConfig {
  double linear_damping_Nspm = 2e-4;     ///< Air drag, light (time constant m/c ~ 7 s).
  double angular_damping_Nmsprad = 2e-9; ///< Rotational drag (time constant J/c ~ 4 s).
  Eigen::Vector3d background_field_T{2.0e-5, 0.0, -4.5e-5};  ///< Earth's field, board frame.
  /// The per-coil field B_i and gradient G_i at the magnet are re-evaluated when it has moved
  /// this far from where they were last evaluated (0 = every step); in between
  /// B_i(p) = B_i(p0) + G_i (p - p0). The neglected term is ~(|p - p0| / 50 mm)^2 of the field
  /// and |p - p0| / 50 mm of the gradient: 4e-4 at the default.
  double field_refresh_m = 20e-6;
};

struct PlantState {
  MagnetPose pose;
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d angular_velocity_radps = Eigen::Vector3d::Zero();
};

class MagnetPlant {
 public:
  /// `coils` are the plant's (true) coils; the magnet comes from `magnet`.
  MagnetPlant(const MagnetSpec& magnet, std::shared_ptr<const physics::CoilArrayField> coils,
              const PlantConfig& config, const PlantState& initial);
  /// Advances by dt (s) with the given coil currents (size N).
  void Step(const CoilVector& currents_A, double dt_s);
  const PlantState& state() const { return state_; }
  void set_state(const PlantState& s) { state_ = s; }
  /// Total wrench (coils + background, no gravity) at the current state for `currents_A`.
  Wrench CoilWrench(const CoilVector& currents_A) const;
  const physics::CoilArrayField& coils() const { return *coils_; }
  const PlantConfig& config() const { return config_; }

 private:
  MagnetSpec magnet_;
  std::shared_ptr<const physics::CoilArrayField> coils_;
  PlantConfig config_;
  PlantState state_;
  double mass_kg_, inertia_kgm2_, moment_Am2_;
  void Refresh() const;
  mutable bool cache_valid_ = false;
  mutable Eigen::Vector3d cache_p_ = Eigen::Vector3d::Zero();
  mutable Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, kMaxCoils> cache_B_;
  mutable Eigen::Matrix<double, 9, Eigen::Dynamic, 0, 9, kMaxCoils> cache_G_;  ///< Column-major 3x3.
  mutable long evaluations_ = 0;

 public:
  /// How many times the coil fields were evaluated (for tests and benchmarks).
  long field_evaluations() const { return evaluations_; }
};

}  // namespace magloc::control
