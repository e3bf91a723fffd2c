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

/// Exact field of an ideal thin solenoid (a cylindrical current sheet) of radius `radius_m`,
/// extending over z in [-half_length_m, half_length_m], with azimuthal sheet current density
/// `sheet_current_Apm` (A per metre of length, = n I), at cylindrical point (r >= 0, z).
/// Closed form of Derby & Olbert (Am. J. Phys. 78, 229 (2010)) with Bulirsch's cel; valid
/// everywhere except on the two rims. Precondition: not on a rim.
FieldRZ SolenoidFieldRZ(double radius_m, double half_length_m, double sheet_current_Apm,
                        double r_m, double z_m);

/// Bulirsch's general complete elliptic integral
///   cel(kc, p, a, b) = int_0^{pi/2} (a cos^2 t + b sin^2 t) /
///                      ((cos^2 t + p sin^2 t) sqrt(cos^2 t + kc^2 sin^2 t)) dt,
/// kc != 0. K(k) = cel(kc, 1, 1, 1), E(k) = cel(kc, 1, 1, kc^2) with kc = sqrt(1 - k^2).
double Cel(double kc, double p, double a, double b);

/// The winding of one coil type: a rectangular cross-section [inner, outer] x [-h/2, h/2]
/// filled uniformly with `turns` turns.
struct CoilGeometry {
  double inner_radius_m = 6.25e-3;
  double outer_radius_m = 12.5e-3;
  double height_m = 27e-3;
  int turns = 1000;
  static CoilGeometry From(const CoilSpec& spec);

  /// Uniform current density of the winding per ampere of coil current (A/m^2 per A).
  double TurnDensity_pm2() const;
  /// Far-field dipole moment per ampere: turns * mean(pi r^2) over the cross-section,
  /// N pi (R1^2 + R1 R2 + R2^2) / 3 (A m^2 per A).
  double MomentPerAmp_Am2() const;
  /// True when local (r, z) is inside the winding cross-section (or on its boundary).
  bool InWinding(double r_m, double z_m) const;
  /// Distance (m) from local (r, z) to the winding cross-section (0 inside).
  double DistanceToWinding(double r_m, double z_m) const;
  /// Same winding within `tol_m` (and same number of turns).
  bool SameAs(const CoilGeometry& other, double tol_m = 1e-9) const;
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

/// The exact thick-coil field. The winding is a stack of thin solenoids (radius R' in
/// [R1, R2], each with the closed-form SolenoidFieldRZ, so the axial integral is exact); the
/// radial integral is composite Gauss-Legendre with `radial_nodes` nodes per panel, panels no
/// longer than the distance to the nearest singularity of the integrand (1 panel when that is
/// >= R2 - R1, at most 64 per piece), and — for points inside the winding — a break at R' = r
/// where the integrand jumps. The z-derivatives are exact too: d/dz of the stack is the
/// difference of the two end-face annuli (LoopFieldRZ integrated over R'); the r-derivatives
/// follow from div B = 0 and (curl B)_phi = mu0 J (J != 0 inside the winding only).
/// Accuracy: ~1e-12 relative or better inside the winding and from 0.1 mm outside it; closer
/// than ~0.1 mm to the winding surface (from outside) the 64-panel cap slowly loses digits
/// (tests: 1e-12 vs the on-axis closed form, 1e-9 vs brute-force 2-D loop quadrature, 16 vs
/// 48 nodes agree to 1e-12 from 0.1 mm outside to inside the winding, Ampere's law inside).
/// Cost ~1.3 us per field, ~2.6 us with gradient, far from the winding. `axial_nodes` is unused
/// (kept for API compatibility: the axial integral is closed-form).
class ThickCoilExact final : public CoilFieldModel {
 public:
  explicit ThickCoilExact(const CoilGeometry& geometry, int radial_nodes = 16,
                          int axial_nodes = 0);
  FieldRZ FieldPerAmp(double r_m, double z_m) const override;
  FieldRZ FieldPerAmpWithGradient(double r_m, double z_m, Eigen::Matrix2d* J) const override;
  std::string Describe() const override;
  const CoilGeometry& geometry() const { return geometry_; }

 private:
  CoilGeometry geometry_;
  // Gauss-Legendre on [-1, 1]: the full rule, and a half-size rule used when the point is
  // at least twice the winding width away (same accuracy there, half the cost).
  std::vector<double> r_nodes_, r_weights_, far_nodes_, far_weights_;
};

/// Grid of a generated coil table: r in [0, r_max], z in [0, z_max] (the table stores z >= 0
/// and mirrors: b_r odd, b_z even in z), uniform spacing `step_m`.
struct CoilTableGrid {
  double r_max_m = 0.220;
  double z_max_m = 0.120;
  double step_m = 1e-3;
};

/// Version string written into generated tables.
constexpr const char* kCoilTableGeneratorVersion = "magloc-gen_coil_table 1";

/// Generates the text of a coil table for `geometry` on `grid` from ThickCoilExact: per node
/// b_r, db_r/dr, db_r/dz, d2b_r/drdz, b_z, db_z/dr, db_z/dz, d2b_z/drdz (T/A, T/(A m),
/// T/(A m^2)), 10 significant digits, deterministic (byte-identical on every run).
std::string GenerateCoilTableText(const CoilGeometry& geometry, const CoilTableGrid& grid);

/// The generated coil table (models/coil_table.txt by default), interpolated with a C1 scheme
/// (value and gradient continuous). Outside the grid it falls back to a far-field dipole.
class CoilFieldTable final : public CoilFieldModel {
 public:
  /// @throws std::runtime_error with "path: what is wrong" for a missing or malformed table.
  static std::shared_ptr<const CoilFieldTable> Load(const std::string& path);
  /// Path of the shipped table for the default coil, honouring $MAGLOC_MODELS_DIR.
  static std::string DefaultPath();
  /// Parses table text; `origin` names it in error messages.
  static std::shared_ptr<const CoilFieldTable> Parse(const std::string& text,
                                                      const std::string& origin);

  /// The winding the table was generated for.
  const CoilGeometry& geometry() const;
  const CoilTableGrid& grid() const;
  /// True when local (r, z) is inside the tabulated grid (else the exact evaluator is used up
  /// to 1 m from the coil, and a dipole of the coil's moment beyond).
  bool InGrid(double r_m, double z_m) const;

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
/// Builds the coil array of `rig` with the shipped table or the exact evaluator. Models are
/// cached (one per coil geometry / table path), so this is cheap to call repeatedly. kTable
/// falls back to the exact evaluator when the shipped table is missing or was generated for a
/// different coil geometry. @throws std::runtime_error when the rig's coils do not share one
/// geometry, or the table file is malformed.
CoilArrayField MakeCoilArray(const Rig& rig, CoilModelKind kind = CoilModelKind::kTable);

/// The shared per-ampere model MakeCoilArray would use for coils of `geometry`.
std::shared_ptr<const CoilFieldModel> SharedCoilModel(const CoilGeometry& geometry,
                                                      CoilModelKind kind);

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
/// K = M x n on the curved surface: a thin solenoid of sheet current B_r/mu0, evaluated in
/// closed form with SolenoidFieldRZ), magnetization along pose.direction, centred at
/// pose.position_m. Accurate to ~1e-12 relative (also valid inside the magnet, where it is B).
Eigen::Vector3d CylinderMagnetField(const MagnetSpec& magnet, const MagnetPose& pose,
                                    const Eigen::Vector3d& at_m);

/// True when `at_m` is inside (or on the surface of) the cylinder magnet at `pose`.
bool InsideCylinderMagnet(const MagnetSpec& magnet, const MagnetPose& pose,
                          const Eigen::Vector3d& at_m);
/// True when board point `at_m` is inside (or on) the winding of `coil`.
bool InsideCoilWinding(const CoilSpec& coil, const Eigen::Vector3d& at_m);

}  // namespace magloc::physics
