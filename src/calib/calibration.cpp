#include "magloc/calib/calibration.h"

#include <cmath>
#include <fstream>
#include <random>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/core/validate.h"

namespace magloc::calib {

ArrayCalibration ArrayCalibration::Identity(int num_sensors) {
  ArrayCalibration c;
  c.sensors.resize(static_cast<std::size_t>(num_sensors));
  c.description = "identity";
  return c;
}

Eigen::Vector3d SensorForward(const SensorCalibration& cal, const Eigen::Matrix3d& axes,
                              const Eigen::Vector3d& field_board_T) {
  const Eigen::Vector3d x = AngleAxisMatrix<double>(cal.rotation) * (axes * field_board_T);
  Eigen::Vector3d r;
  for (int a = 0; a < 3; ++a) {
    const AxisCalibration& c = cal.axes[static_cast<std::size_t>(a)];
    r(a) = AxisForward<double>(x(a), c.offset_T, c.gain, c.quadratic, c.cubic);
  }
  return r;
}

bool AxisInverse(const AxisCalibration& c, double reading_T, double* x_T) {
  const double y = (reading_T - c.offset_T) / kPolyScale_T;  // in units of the scale
  double u = y / c.gain;
  for (int it = 0; it < 30; ++it) {
    const double f = u * (c.gain + c.quadratic * u + c.cubic * u * u) - y;
    const double df = c.gain + 2.0 * c.quadratic * u + 3.0 * c.cubic * u * u;
    if (!(std::abs(df) > 1e-12)) return false;
    const double step = f / df;
    u -= step;
    if (std::abs(step) <= 1e-14 * (1.0 + std::abs(u))) {
      *x_T = u * kPolyScale_T;
      return std::isfinite(u);
    }
  }
  return false;
}

int ApplyCalibration(const ArrayCalibration& cal, sensors::SensorFrame* frame) {
  int invalidated = 0;
  const int n = std::min(cal.num_sensors(), frame->num_sensors);
  for (int s = 0; s < n; ++s) {
    const SensorCalibration& sc = cal.sensors[static_cast<std::size_t>(s)];
    bool ok = true;
    Eigen::Vector3d x;
    for (int a = 0; a < 3 && ok; ++a) {
      const auto i = static_cast<std::size_t>(3 * s + a);
      ok = frame->valid[i] && AxisInverse(sc.axes[static_cast<std::size_t>(a)],
                                          frame->field_T(3 * s + a), &x(a));
    }
    if (!ok) {
      for (int a = 0; a < 3; ++a) {
        const auto i = static_cast<std::size_t>(3 * s + a);
        if (frame->valid[i]) ++invalidated;
        frame->valid[i] = false;
        frame->field_T(3 * s + a) = 0.0;
      }
      continue;
    }
    frame->field_T.segment<3>(3 * s) = AngleAxisMatrix<double>(sc.rotation).transpose() * x;
  }
  return invalidated;
}

void ApplyCalibration(const ArrayCalibration& cal, Rig* rig) {
  const int n = std::min(cal.num_sensors(), rig->num_sensors());
  for (int s = 0; s < n; ++s) {
    rig->sensors[static_cast<std::size_t>(s)].position_m +=
        cal.sensors[static_cast<std::size_t>(s)].position_offset_m;
  }
}

namespace {
constexpr double kDegPerRad = 180.0 / kPi;

YAML::Node Vec(const Eigen::Vector3d& v, double scale) {
  YAML::Node n(YAML::NodeType::Sequence);
  for (int k = 0; k < 3; ++k) n.push_back(v(k) * scale);
  n.SetStyle(YAML::EmitterStyle::Flow);
  return n;
}

Eigen::Vector3d ReadVec(const YAML::Node& n, double scale, const std::string& path,
                        const std::string& key) {
  if (!n) throw io::FileError(path + ": " + key + ": missing");
  if (!n.IsSequence() || n.size() != 3) {
    throw io::FileError(path + ": " + key + ": expected a list of 3 numbers [a, b, c]");
  }
  Eigen::Vector3d v;
  for (std::size_t k = 0; k < 3; ++k) {
    const double x = validate::YamlNumber(n[k], path, key + "[" + std::to_string(k) + "]");
    v(static_cast<Eigen::Index>(k)) = x * scale;
  }
  return v;
}
}  // namespace

void SaveCalibration(const ArrayCalibration& cal, const std::string& path) {
  YAML::Emitter out;
  out << YAML::Comment(
      "magloc sensor-array calibration (section 4.2.1). Forward model per sensor axis a:\n"
      " x = R(rotation) * axes * B(position + position_offset);\n"
      " reading = offset + x (gain + quadratic u + cubic u^2), u = x / 1 gauss.");
  YAML::Node root;
  root["format"] = "magloc-array-calibration-1";
  root["description"] = cal.description;
  root["num_sensors"] = cal.num_sensors();
  YAML::Node list(YAML::NodeType::Sequence);
  for (int s = 0; s < cal.num_sensors(); ++s) {
    const SensorCalibration& sc = cal.sensors[static_cast<std::size_t>(s)];
    YAML::Node n;
    n["index"] = s;
    n["rotation_deg"] = Vec(sc.rotation, kDegPerRad);
    n["position_offset_mm"] = Vec(sc.position_offset_m, kMmPerM);
    Eigen::Vector3d off, g1, g2, g3;
    for (int a = 0; a < 3; ++a) {
      const AxisCalibration& c = sc.axes[static_cast<std::size_t>(a)];
      off(a) = c.offset_T;
      g1(a) = c.gain;
      g2(a) = c.quadratic;
      g3(a) = c.cubic;
    }
    n["offset_gauss"] = Vec(off, kGaussPerTesla);
    n["gain"] = Vec(g1, 1.0);
    n["quadratic_per_gauss"] = Vec(g2, 1.0);
    n["cubic_per_gauss2"] = Vec(g3, 1.0);
    list.push_back(n);
  }
  root["sensors"] = list;
  out << root;
  io::WriteFileAtomic(path, std::string(out.c_str()) + "\n");
}

ArrayCalibration LoadCalibration(const std::string& path) {
  const YAML::Node root = validate::LoadYamlFile(path);
  if (!root.IsMap()) throw io::FileError(path + ": (top): expected a calibration mapping");
  if (validate::YamlText(root["format"], path, "format") != "magloc-array-calibration-1") {
    throw io::FileError(path + ": format: expected 'magloc-array-calibration-1'");
  }
  ArrayCalibration cal;
  if (root["description"]) {
    cal.description = validate::YamlText(root["description"], path, "description");
  }
  const YAML::Node list = root["sensors"];
  if (!list || !list.IsSequence() || list.size() == 0) {
    throw io::FileError(path + ": sensors: expected a non-empty list");
  }
  for (std::size_t s = 0; s < list.size(); ++s) {
    const std::string where = "sensors[" + std::to_string(s) + "]";
    const YAML::Node n = list[s];
    if (!n.IsMap()) throw io::FileError(path + ": " + where + ": expected a mapping");
    SensorCalibration sc;
    const auto vec = [&](const char* key, double scale) {
      return ReadVec(n[key], scale, path, where + "." + key);
    };
    sc.rotation = vec("rotation_deg", 1.0 / kDegPerRad);
    sc.position_offset_m = vec("position_offset_mm", kMPerMm);
    const Eigen::Vector3d off = vec("offset_gauss", kTeslaPerGauss);
    const Eigen::Vector3d g1 = vec("gain", 1.0);
    const Eigen::Vector3d g2 = vec("quadratic_per_gauss", 1.0);
    const Eigen::Vector3d g3 = vec("cubic_per_gauss2", 1.0);
    const auto fail = [&](const std::string& key, const std::string& what) {
      throw io::FileError(path + ": " + where + "." + key + ": " + what);
    };
    for (int a = 0; a < 3; ++a) {
      if (!(g1(a) > 0.1 && g1(a) < 10.0)) {
        fail("gain", validate::Format(g1(a)) + " is not a plausible gain (0.1..10)");
      }
      sc.axes[static_cast<std::size_t>(a)] = {off(a), g1(a), g2(a), g3(a)};
    }
    if (sc.rotation.norm() > 0.5) {
      fail("rotation_deg", "more than ~29 degrees is not an adjustment");
    }
    if (sc.position_offset_m.norm() > 0.05) {
      fail("position_offset_mm", "more than 50 mm is not an adjustment");
    }
    if (kGaussPerTesla * off.cwiseAbs().maxCoeff() > 100.0) {
      fail("offset_gauss", "more than 100 G is not a sensor offset");
    }
    cal.sensors.push_back(sc);
  }
  if (root["num_sensors"] && validate::YamlInteger(root["num_sensors"], path, "num_sensors", 1,
                                                   1 << 20) != cal.num_sensors()) {
    throw io::FileError(path + ": num_sensors: does not match the sensors list (" +
                        std::to_string(cal.num_sensors()) + " entries)");
  }
  return cal;
}

ArrayCalibration DrawSensorErrors(int num_sensors, std::uint64_t seed, const SensorErrorSpec& spec) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  ArrayCalibration cal = ArrayCalibration::Identity(num_sensors);
  cal.description = "injected sensor errors, seed " + std::to_string(seed);
  for (SensorCalibration& sc : cal.sensors) {
    for (int k = 0; k < 3; ++k) sc.rotation(k) = spec.rotation_rad * n01(rng);
    for (int k = 0; k < 3; ++k) sc.position_offset_m(k) = spec.position_m * n01(rng);
    for (AxisCalibration& a : sc.axes) {
      a.offset_T = spec.offset_T * n01(rng);
      a.gain = 1.0 + spec.gain * n01(rng);
      a.quadratic = spec.quadratic * n01(rng);
      a.cubic = spec.cubic * n01(rng);
    }
  }
  return cal;
}

}  // namespace magloc::calib
