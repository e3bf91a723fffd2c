// Coil fields: the exact field of a circular current loop, of a thick coil (a loop integrated
// over the winding cross-section), and of a coil array placed in the board frame.
//
// Every coil is axisymmetric, so one coil type is fully described by B_r(r, z) and B_z(r, z)
// per ampere in its local frame (origin at the winding centre, z along the coil axis).
// CoilFieldModel is that description; two implementations: ThickCoilExact (elliptic integrals,
// the reference) and CoilFieldTable (a generated grid under models/, interpolated; the runtime
// default because it is fast). CoilArrayField places N coils in the board frame.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/core/pose.h"
#include "magloc/core/rig.h"

namespace magloc::physics {

/// Axisymmetric field components in a coil's local cylindrical frame (T, or T/A per ampere).
struct FieldRZ {
  double b_r = 0.0;
  double b_z = 0.0;
};

/// Exact field of a circular filament of radius `radius_m` carrying `current_A`, centred at the
/// origin in the plane z = 0 with axis +z, at cylindrical point (r >= 0, z). Complete elliptic
/// integrals (Carlson / AGM); stable on and near the axis (r -> 0 gives b_r -> 0 and the
/// on-axis closed form). Precondition: the point is not on the filament itself.
FieldRZ LoopFieldRZ(double radius_m, double current_A, double r_m, double z_m);

/// The winding of one coil type: a rectangular cross-section [inner, outer] x [-h/2, h/2]
/// filled uniformly with `turns` turns.
struct CoilGeometry {
  double inner_radius_m = 6.25e-3;
  double outer_radius_m = 12.5e-3;
  double height_m = 27e-3;
  int turns = 1000;
  static CoilGeometry From(const CoilSpec& spec);
};

/// Per-ampere axisymmetric field of one coil type, with its (r, z) gradient.
class CoilFieldModel {
 public:
  virtual ~CoilFieldModel() = default;
  /// Field per ampere at local cylindrical point (r >= 0, z).
  virtual FieldRZ FieldPerAmp(double r_m, double z_m) const = 0;
  /// Field per ampere and its derivatives d(b_r, b_z)/d(r, z): J(0,0)=dbr/dr, J(0,1)=dbr/dz,
  /// J(1,0)=dbz/dr, J(1,1)=dbz/dz (T/(A m)).
  virtual FieldRZ FieldPerAmpWithGradient(double r_m, double z_m, Eigen::Matrix2d* J) const = 0;
  virtual std::string Describe() const = 0;
};

/// The exact thick-coil field: Gauss-Legendre quadrature of LoopFieldRZ over the cross-section,
/// with enough nodes for the stated relative accuracy outside the winding.
class ThickCoilExact final : public CoilFieldModel {
 public:
  explicit ThickCoilExact(const CoilGeometry& geometry, int radial_nodes = 16,
                          int axial_nodes = 32);
  FieldRZ FieldPerAmp(double r_m, double z_m) const override;
  FieldRZ FieldPerAmpWithGradient(double r_m, double z_m, Eigen::Matrix2d* J) const override;
  std::string Describe() const override;
  const CoilGeometry& geometry() const { return geometry_; }

 private:
  CoilGeometry geometry_;
  std::vector<double> r_nodes_, r_weights_, z_nodes_, z_weights_;
};

/// The generated coil table (models/coil_table.txt by default), interpolated with a C1 scheme
/// (value and gradient continuous). Outside the grid it falls back to a far-field dipole.
class CoilFieldTable final : public CoilFieldModel {
 public:
  /// @throws std::runtime_error with "path: what is wrong" for a missing or malformed table.
  static std::shared_ptr<const CoilFieldTable> Load(const std::string& path);
  /// Path of the shipped table for the default coil, honouring $MAGLOC_MODELS_DIR.
  static std::string DefaultPath();

  FieldRZ FieldPerAmp(double r_m, double z_m) const override;
  FieldRZ FieldPerAmpWithGradient(double r_m, double z_m, Eigen::Matrix2d* J) const override;
  std::string Describe() const override;

  struct Impl;
  explicit CoilFieldTable(std::shared_ptr<const Impl> impl);

 private:
  std::shared_ptr<const Impl> impl_;
};

/// N coils placed in the board frame (centre, axis, gain from each CoilSpec), sharing one
/// per-ampere model of their coil type. Field is linear in current (superposition, eq. 3-6).
class CoilArrayField {
 public:
  CoilArrayField(std::vector<CoilSpec> coils, std::shared_ptr<const CoilFieldModel> model);

  int num_coils() const { return static_cast<int>(coils_.size()); }
  const std::vector<CoilSpec>& coils() const { return coils_; }
  const CoilFieldModel& model() const { return *model_; }

  /// Field (T per ampere) of coil `i` at board point `at_m`.
  Eigen::Vector3d FieldPerAmp(int i, const Eigen::Vector3d& at_m) const;
  /// Field per ampere of coil `i` and its spatial gradient G(a, b) = dB_a/dx_b (T/(A m)).
  Eigen::Vector3d FieldPerAmpWithGradient(int i, const Eigen::Vector3d& at_m,
                                          Eigen::Matrix3d* gradient) const;
  /// Total coil field (T) at `at_m` for `currents_A` (size num_coils()).
  Eigen::Vector3d Field(const Eigen::VectorXd& currents_A, const Eigen::Vector3d& at_m) const;

 private:
  std::vector<CoilSpec> coils_;
  std::shared_ptr<const CoilFieldModel> model_;
};

/// Which per-ampere model a CoilArrayField uses.
enum class CoilModelKind { kTable, kExact };
/// Builds the coil array of `rig` with the shipped table or the exact evaluator.
CoilArrayField MakeCoilArray(const Rig& rig, CoilModelKind kind = CoilModelKind::kTable);

/// The sensor gain matrix G (3S x N): G(3s + a, i) = field of coil i at 1 A at sensor s,
/// projected on that sensor's axis a (rows sensor-major x, y, z). Constant per rig.
Eigen::MatrixXd GainMatrix(const Rig& rig, const CoilArrayField& coils);

/// The wrench matrix A(pose) (6 x N, eq. 3-1/3-2): column i is the force F_i = grad(m . B_i)(p)
/// (N/A) and torque T_i = m x B_i(p) (N m/A) on a dipole of moment `moment_Am2` along
/// pose.direction at pose.position_m, for coil i at 1 A. For a cylinder the torque about u is
/// identically zero (5 DOF).
Eigen::Matrix<double, 6, Eigen::Dynamic> WrenchMatrix(const CoilArrayField& coils,
                                                      const MagnetPose& pose, double moment_Am2);

/// Exact field (T) of a uniformly magnetized cylinder (its equivalent surface current sheet
/// K = M x n on the curved surface: a solenoid of loops), magnetization B_r/mu0 along
/// pose.direction, centred at pose.position_m. Accurate to 1e-6 relative outside the magnet.
Eigen::Vector3d CylinderMagnetField(const MagnetSpec& magnet, const MagnetPose& pose,
                                    const Eigen::Vector3d& at_m);

}  // namespace magloc::physics
