// The rig: sensor array, coil array and magnet, as loaded from a YAML file under models/.
//
// Frames (DESIGN.md): board frame, origin at the centre of the sensor array, sensors in the
// plane z = 0, z up towards the coils and the magnet. All members are SI; the YAML file is in
// millimetres (keys end in `_mm`) and converted once, here.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace magloc {

/// One three-axis magnetometer. Its reading i is the field projected on axes.row(i)
/// (board-frame unit vectors; identity for an ideal board after eq. 3-3).
struct SensorSite {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
};

/// One electromagnet: a hollow thick solenoid (uniform winding density over its rectangular
/// cross-section), axisymmetric about `axis` through `centre_m` (the centre of the winding).
struct CoilSpec {
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< Unit; +current gives field along +axis.
  double inner_radius_m = 6.25e-3;
  double outer_radius_m = 12.5e-3;
  double height_m = 27e-3;
  int turns = 1000;
  double resistance_ohm = 8.8;
  double current_limit_A = 4.0;
  /// Field scale factor (1 for the nominal coil). The plant simulation perturbs it to model a
  /// coil whose real field differs from the model's.
  double gain = 1.0;
};

/// The levitated magnet: a uniformly magnetized cylinder, magnetized along its axis.
struct MagnetSpec {
  std::string shape = "cylinder";
  double diameter_m = 6.35e-3;
  double length_m = 6.35e-3;
  double remanence_T = 1.3;
  double density_kgpm3 = 7500.0;

  double Volume_m3() const;
  /// Dipole moment magnitude M_T = B_r V / mu0 in A m^2.
  double Moment_Am2() const;
  double Mass_kg() const;
  /// Principal moments of inertia of a solid cylinder (kg m^2): about the axis, and transverse.
  double AxialInertia_kgm2() const;
  double TransverseInertia_kgm2() const;
};

/// Where the magnet may plausibly be (board frame).
struct Workspace {
  double z_min_m = 0.062;
  double z_max_m = 0.102;
  double xy_radius_m = 0.08;
  bool Contains(const Eigen::Vector3d& p_m) const;
};

struct Rig {
  std::string name;
  std::string source_path;  ///< File it was loaded from ("" if built in code).
  std::vector<SensorSite> sensors;
  std::vector<CoilSpec> coils;
  MagnetSpec magnet;
  Workspace workspace;
  /// Time constant of the eddy-current lag of the coil field at the sensors (s): the copper
  /// spools and the plate under the sensors make the field there follow the currents through a
  /// first-order lag. 0 = none. YAML: `sensor_board: {eddy_tau_ms: T}`.
  double eddy_tau_s = 0.0;
  /// Height of the coil tops above the sensor plane (m); workspace heights refer to it.
  double coil_top_z_m() const;

  int num_sensors() const { return static_cast<int>(sensors.size()); }
  int num_axes() const { return 3 * num_sensors(); }
  int num_coils() const { return static_cast<int>(coils.size()); }
};

/// Thrown for a malformed or inconsistent rig file. what() is "file: key: what is wrong".
class RigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Loads and validates a rig file. @throws RigError with "file: key: what is wrong".
Rig LoadRig(const std::string& path);

/// Parses a rig from YAML text; `origin` names it in error messages.
/// @throws RigError with "origin: key: what is wrong".
Rig ParseRig(const std::string& yaml_text, const std::string& origin);

/// Path of the default rig (models/default_rig.yaml), honouring $MAGLOC_MODELS_DIR.
std::string DefaultRigPath();
/// Directory holding the shipped models (rigs, coil tables), honouring $MAGLOC_MODELS_DIR.
std::string ModelsDir();

}  // namespace magloc
