// Rig loading and validation: the one place where a rig file becomes a magloc::Rig.
#include "magloc/core/rig.h"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include <Eigen/LU>
#include <yaml-cpp/yaml.h>

#include "magloc/core/io.h"
#include "magloc/core/quote.h"
#include "magloc/core/units.h"
#include "magloc/core/validate.h"

namespace magloc {

double MagnetSpec::Volume_m3() const {
  return kPi * 0.25 * diameter_m * diameter_m * length_m;
}
double MagnetSpec::Moment_Am2() const { return remanence_T * Volume_m3() / kMu0; }
double MagnetSpec::Mass_kg() const { return density_kgpm3 * Volume_m3(); }
double MagnetSpec::AxialInertia_kgm2() const {
  const double r = 0.5 * diameter_m;
  return 0.5 * Mass_kg() * r * r;
}
double MagnetSpec::TransverseInertia_kgm2() const {
  const double r = 0.5 * diameter_m;
  return Mass_kg() * (3.0 * r * r + length_m * length_m) / 12.0;
}

bool Workspace::Contains(const Eigen::Vector3d& p_m) const {
  return p_m.allFinite() && p_m.z() >= z_min_m && p_m.z() <= z_max_m &&
         std::hypot(p_m.x(), p_m.y()) <= xy_radius_m;
}

double Rig::coil_top_z_m() const {
  double top = 0.0;
  for (const CoilSpec& c : coils) top = std::max(top, c.centre_m.z() + 0.5 * c.height_m);
  return top;
}

std::string ModelsDir() {
  if (const char* env = std::getenv("MAGLOC_MODELS_DIR"); env != nullptr && *env != '\0') {
    return env;
  }
#ifdef MAGLOC_MODELS_DIR
  return MAGLOC_MODELS_DIR;
#else
  return "models";
#endif
}

std::string DefaultRigPath() { return ModelsDir() + "/default_rig.yaml"; }

namespace {

// Whole-rig limits checked at load, so that a rig the later stages cannot use is a bad file
// (exit 2) and not a failed run: the localizer's sensor range, and a workspace of bench size
// (a metre either way; the default is 20..60 mm above the coils within 80 mm).
constexpr int kRigMinSensors = 3;
constexpr int kRigMaxSensors = 64;
constexpr double kRigMaxWorkspaceMm = 1000.0;

// Reads typed values out of YAML nodes, turning every problem into "origin: key: what".
class Reader {
 public:
  explicit Reader(std::string origin) : origin_(std::move(origin)) {}

  [[noreturn]] void Fail(const std::string& key, const std::string& what) const {
    throw RigError(origin_ + ": " + key + ": " + what);
  }

  void CheckKeys(const YAML::Node& map, const std::string& key,
                 const std::set<std::string>& allowed) const {
    if (!map.IsMap()) Fail(key, "expected a mapping");
    for (const auto& kv : map) {
      const std::string k = kv.first.Scalar();
      if (allowed.count(k) == 0) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        // A key of a 100 KB line is named by its first characters.
        Fail(Join(key, k.size() > kMaxQuotedChars ? Quoted(k) : k),
             "unknown key (allowed: " + list + ")");
      }
    }
  }

  static std::string Join(const std::string& a, const std::string& b) {
    return a.empty() ? b : a + "." + b;
  }

  double Number(const YAML::Node& n, const std::string& key) const {
    if (!n || !n.IsScalar()) Fail(key, "expected a number");
    double v = 0.0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      Fail(key, "expected a number, got " + Quoted(n.Scalar()));
    }
    if (!std::isfinite(v)) Fail(key, "must be finite");
    return v;
  }

  // Every physical quantity of a rig is below 1e6 in its file unit (mm, A, ohm, kg/m^3):
  // larger values are typos, and they would overflow the derived quantities (moment, mass).
  double Positive(const YAML::Node& map, const std::string& parent, const std::string& k,
                  const double* fallback = nullptr, double max = 1e6) const {
    const std::string key = Join(parent, k);
    if (!map[k]) {
      if (fallback != nullptr) return *fallback;
      Fail(key, "missing");
    }
    const double v = Number(map[k], key);
    const std::string why = validate::CheckPositive(v, max);
    if (!why.empty()) Fail(key, why);
    return v;
  }

  std::string Text(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) Fail(key, "expected text");
    return n.Scalar();
  }

  Eigen::Vector3d Vec3(const YAML::Node& n, const std::string& key) const {
    if (!n) Fail(key, "missing");
    if (!n.IsSequence() || n.size() != 3) Fail(key, "expected a list of 3 numbers [x, y, z]");
    Eigen::Vector3d v(Number(n[0], key + "[0]"), Number(n[1], key + "[1]"),
                      Number(n[2], key + "[2]"));
    if (v.cwiseAbs().maxCoeff() > 1e6) Fail(key, "components must be within +-1e6");
    return v;
  }

  Eigen::Vector3d Unit(const YAML::Node& n, const std::string& key) const {
    const Eigen::Vector3d v = Vec3(n, key);
    const double norm = v.norm();
    if (std::abs(norm - 1.0) > 1e-3) {
      Fail(key, "must be a unit vector (norm " + Format(norm) + ")");
    }
    return v / norm;
  }

  static std::string Format(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
  }

 private:
  std::string origin_;
};

SensorSite ParseSensor(const Reader& rd, const YAML::Node& n, const std::string& key) {
  rd.CheckKeys(n, key, {"position_mm", "axes"});
  SensorSite s;
  s.position_m = rd.Vec3(n["position_mm"], key + ".position_mm") * kMPerMm;
  if (n["axes"]) {
    const YAML::Node& a = n["axes"];
    if (!a.IsSequence() || a.size() != 3) {
      rd.Fail(key + ".axes", "expected 3 unit vectors (the board-frame direction of x, y, z)");
    }
    for (int i = 0; i < 3; ++i) {
      s.axes.row(i) =
          rd.Unit(a[static_cast<std::size_t>(i)], key + ".axes[" + std::to_string(i) + "]");
    }
    if (std::abs(s.axes.determinant()) < 0.5) {
      rd.Fail(key + ".axes", "axes are nearly parallel (|det| < 0.5)");
    }
  }
  return s;
}

CoilSpec ParseCoil(const Reader& rd, const YAML::Node& n, const std::string& key,
                   const CoilSpec& defaults, bool is_default) {
  static const std::set<std::string> kKeys = {
      "centre_mm", "axis", "inner_diameter_mm", "outer_diameter_mm", "height_mm",
      "turns",     "resistance_ohm", "current_limit_A", "gain"};
  rd.CheckKeys(n, key, kKeys);
  CoilSpec c = defaults;
  if (!is_default) {
    c.centre_m = rd.Vec3(n["centre_mm"], key + ".centre_mm") * kMPerMm;
  } else if (n["centre_mm"]) {
    rd.Fail(key + ".centre_mm", "a centre belongs to each coil, not to the defaults");
  }
  if (n["axis"]) c.axis = rd.Unit(n["axis"], key + ".axis");
  const double inner_d = 2.0 * c.inner_radius_m * kMmPerM;
  const double outer_d = 2.0 * c.outer_radius_m * kMmPerM;
  const double height = c.height_m * kMmPerM;
  const double turns = c.turns;
  c.inner_radius_m = 0.5 * rd.Positive(n, key, "inner_diameter_mm", &inner_d) * kMPerMm;
  c.outer_radius_m = 0.5 * rd.Positive(n, key, "outer_diameter_mm", &outer_d) * kMPerMm;
  c.height_m = rd.Positive(n, key, "height_mm", &height) * kMPerMm;
  const double t = rd.Positive(n, key, "turns", &turns, 1e7);
  if (t != std::floor(t)) rd.Fail(key + ".turns", "must be a whole number");
  c.turns = static_cast<int>(t);  // 1..1e7: fits an int
  c.resistance_ohm = rd.Positive(n, key, "resistance_ohm", &c.resistance_ohm);
  c.current_limit_A = rd.Positive(n, key, "current_limit_A", &c.current_limit_A);
  c.gain = rd.Positive(n, key, "gain", &c.gain);
  if (c.outer_radius_m <= c.inner_radius_m) {
    rd.Fail(key + ".outer_diameter_mm", "must be larger than inner_diameter_mm");
  }
  return c;
}

}  // namespace

namespace {

Rig ParseRigTree(const YAML::Node& root, const std::string& origin);

}  // namespace

Rig ParseRig(const std::string& yaml_text, const std::string& origin) {
  YAML::Node root;
  try {
    root = validate::ParseYaml(yaml_text, origin);
  } catch (const io::FileError& e) {
    throw RigError(e.what());
  }
  try {
    return ParseRigTree(root, origin);
  } catch (const YAML::Exception& e) {
    // Every typed read above names its key; this is the net under them.
    throw RigError(origin + ": line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
}

namespace {

Rig ParseRigTree(const YAML::Node& root, const std::string& origin) {
  const Reader rd(origin);
  if (!root || !root.IsMap()) rd.Fail("(top)", "expected a mapping with sensors, coils, magnet");
  rd.CheckKeys(root, "", {"name", "description", "sensors", "coils", "magnet", "workspace",
                          "sensor_board"});

  Rig rig;
  rig.name = root["name"] ? rd.Text(root["name"], "name") : "unnamed";
  if (root["description"]) (void)rd.Text(root["description"], "description");

  const YAML::Node sensors = root["sensors"];
  if (!sensors) rd.Fail("sensors", "missing");
  if (!sensors.IsSequence() || sensors.size() == 0) {
    rd.Fail("sensors", "expected a non-empty list of sensors");
  }
  // The localizers fit 6 unknowns to 3 axes per sensor and hold at most 64 sensors
  // (sensors::kMaxSensors, which this layer does not see; rig_test checks the two agree).
  if (sensors.size() < static_cast<std::size_t>(kRigMinSensors) ||
      sensors.size() > static_cast<std::size_t>(kRigMaxSensors)) {
    rd.Fail("sensors",
            "expected " + std::to_string(kRigMinSensors) + " to " + std::to_string(kRigMaxSensors) +
                " sensors (the localizer's range), got " + std::to_string(sensors.size()));
  }
  for (std::size_t i = 0; i < sensors.size(); ++i) {
    rig.sensors.push_back(ParseSensor(rd, sensors[i], "sensors[" + std::to_string(i) + "]"));
  }
  for (std::size_t i = 0; i < rig.sensors.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if ((rig.sensors[i].position_m - rig.sensors[j].position_m).norm() < 1e-4) {
        rd.Fail("sensors[" + std::to_string(i) + "].position_mm",
                "coincides with sensors[" + std::to_string(j) + "]");
      }
    }
  }

  const YAML::Node coils = root["coils"];
  if (!coils) rd.Fail("coils", "missing");
  rd.CheckKeys(coils, "coils", {"defaults", "list"});
  CoilSpec defaults;
  if (coils["defaults"]) defaults = ParseCoil(rd, coils["defaults"], "coils.defaults", defaults, true);
  const YAML::Node list = coils["list"];
  if (!list) rd.Fail("coils.list", "missing");
  if (!list.IsSequence()) rd.Fail("coils.list", "expected a list of coils");
  if (list.size() == 0) rd.Fail("coils.list", "expected at least one coil, got none");
  for (std::size_t i = 0; i < list.size(); ++i) {
    rig.coils.push_back(
        ParseCoil(rd, list[i], "coils.list[" + std::to_string(i) + "]", defaults, false));
  }
  for (std::size_t i = 0; i < rig.coils.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      const double d = (rig.coils[i].centre_m - rig.coils[j].centre_m).norm();
      if (d < rig.coils[i].outer_radius_m + rig.coils[j].outer_radius_m - 1e-9 &&
          std::abs(rig.coils[i].centre_m.z() - rig.coils[j].centre_m.z()) <
              0.5 * (rig.coils[i].height_m + rig.coils[j].height_m)) {
        rd.Fail("coils.list[" + std::to_string(i) + "].centre_mm",
                "overlaps coils.list[" + std::to_string(j) + "] (centres " +
                    Reader::Format(d * kMmPerM) + " mm apart)");
      }
    }
  }

  const YAML::Node magnet = root["magnet"];
  if (!magnet) rd.Fail("magnet", "missing");
  rd.CheckKeys(magnet, "magnet", {"shape", "diameter_mm", "length_mm", "remanence_T",
                                  "density_kgpm3"});
  if (magnet["shape"] && rd.Text(magnet["shape"], "magnet.shape") != "cylinder") {
    rd.Fail("magnet.shape",
            "only 'cylinder' is supported, got " + Quoted(magnet["shape"].Scalar()));
  }
  rig.magnet.diameter_m = rd.Positive(magnet, "magnet", "diameter_mm") * kMPerMm;
  rig.magnet.length_m = rd.Positive(magnet, "magnet", "length_mm") * kMPerMm;
  rig.magnet.remanence_T = rd.Positive(magnet, "magnet", "remanence_T");
  rig.magnet.density_kgpm3 = rd.Positive(magnet, "magnet", "density_kgpm3");
  if (rig.magnet.remanence_T > 2.0) {
    rd.Fail("magnet.remanence_T", "above 2 T is not a permanent magnet (got " +
                                      Reader::Format(rig.magnet.remanence_T) + ")");
  }

  if (const YAML::Node ws = root["workspace"]) {
    rd.CheckKeys(ws, "workspace", {"height_above_coils_mm", "xy_radius_mm"});
    const double top = rig.coil_top_z_m();
    if (ws["height_above_coils_mm"]) {
      const YAML::Node h = ws["height_above_coils_mm"];
      if (!h.IsSequence() || h.size() != 2) {
        rd.Fail("workspace.height_above_coils_mm", "expected [min, max]");
      }
      const double lo = rd.Number(h[0], "workspace.height_above_coils_mm[0]");
      const double hi = rd.Number(h[1], "workspace.height_above_coils_mm[1]");
      if (!(lo >= 0.0 && hi > lo)) {
        rd.Fail("workspace.height_above_coils_mm", "expected 0 <= min < max");
      }
      if (hi > kRigMaxWorkspaceMm) {
        rd.Fail("workspace.height_above_coils_mm", "max must be at most " +
                                                       Reader::Format(kRigMaxWorkspaceMm) +
                                                       " mm, got " + Reader::Format(hi));
      }
      rig.workspace.z_min_m = top + lo * kMPerMm;
      rig.workspace.z_max_m = top + hi * kMPerMm;
    }
    if (ws["xy_radius_mm"]) {
      rig.workspace.xy_radius_m =
          rd.Positive(ws, "workspace", "xy_radius_mm", nullptr, kRigMaxWorkspaceMm) * kMPerMm;
    }
  }
  if (const YAML::Node board = root["sensor_board"]) {
    rd.CheckKeys(board, "sensor_board", {"eddy_tau_ms"});
    if (board["eddy_tau_ms"]) {
      const double tau = rd.Number(board["eddy_tau_ms"], "sensor_board.eddy_tau_ms");
      if (!(tau >= 0.0 && tau <= 100.0)) {
        rd.Fail("sensor_board.eddy_tau_ms", "expected 0..100 ms, got " + Reader::Format(tau));
      }
      rig.eddy_tau_s = tau * 1e-3;
    }
  }
  return rig;
}

}  // namespace

Rig LoadRig(const std::string& path) {
  std::string text;
  try {
    text = io::ReadSmallFile(path);
  } catch (const io::FileError& e) {
    throw RigError(e.what());
  }
  Rig rig = ParseRig(text, path);
  rig.source_path = path;
  return rig;
}

}  // namespace magloc
