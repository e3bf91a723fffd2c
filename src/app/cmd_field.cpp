// `magloc field`: evaluate the field models at points (for scripts and cross-checks), and
// `magloc bench field`: evaluation rates of field, Jacobian, G and A(pose).
//
// Input in millimetres and unit vectors, output in tesla (JSON) or readable text.
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"

namespace magloc::app {
namespace {

constexpr double kUnitTolerance = 1e-3;

struct FieldArgs {
  std::string rig_path;
  bool json = false;
  std::string magnet;
  int coil = -1;
  double current_A = 1.0;
  std::string model;
  std::vector<std::string> at;
  bool gain_matrix = false;
};

std::string FormatMm(const Eigen::Vector3d& p_m) {
  // "+ 0.0" turns -0 into 0 for display.
  return fmt::format("({:.3f}, {:.3f}, {:.3f})", p_m.x() * kMmPerM + 0.0, p_m.y() * kMmPerM + 0.0,
                     p_m.z() * kMmPerM + 0.0);
}

nlohmann::ordered_json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

std::vector<Eigen::Vector3d> ParsePoints(const std::vector<std::string>& at) {
  std::vector<Eigen::Vector3d> points;
  for (const std::string& s : at) {
    const std::vector<double> v = ParseNumberList(s, 3, "--at");
    for (double x : v) {
      if (!std::isfinite(x)) throw UsageError("--at " + s + ": coordinates must be finite");
    }
    points.emplace_back(v[0] * kMPerMm, v[1] * kMPerMm, v[2] * kMPerMm);
  }
  return points;
}

struct PointResult {
  Eigen::Vector3d at_m;
  Eigen::Vector3d B_T;
};

void PrintPoints(const FieldArgs& args, const nlohmann::ordered_json& source, const std::string& header,
                 const std::vector<PointResult>& results) {
  if (args.json) {
    nlohmann::ordered_json j = source;
    j["units"] = {{"at", "mm"}, {"B", "T"}};
    j["points"] = nlohmann::ordered_json::array();
    for (const PointResult& r : results) {
      j["points"].push_back({{"at_mm", Vec(r.at_m * kMmPerM)}, {"B_T", Vec(r.B_T)}});
    }
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::cout << header << "\n";
  for (const PointResult& r : results) {
    std::cout << fmt::format("  at {} mm:  B = ({: .6e}, {: .6e}, {: .6e}) T   |B| = {:.6g} G\n",
                             FormatMm(r.at_m), r.B_T.x() + 0.0, r.B_T.y() + 0.0,
                             r.B_T.z() + 0.0,
                             r.B_T.norm() * kGaussPerTesla);
  }
}

void RunMagnet(const FieldArgs& args, const Rig& rig) {
  const std::string model = args.model.empty() ? "dipole" : args.model;
  if (model != "dipole" && model != "cylinder") {
    throw UsageError("--model " + model + ": with --magnet use dipole or cylinder");
  }
  const std::vector<double> v = ParseNumberList(args.magnet, 6, "--magnet");
  for (double x : v) {
    if (!std::isfinite(x)) throw UsageError("--magnet " + args.magnet + ": values must be finite");
  }
  MagnetPose pose;
  pose.position_m = Eigen::Vector3d(v[0], v[1], v[2]) * kMPerMm;
  const Eigen::Vector3d u(v[3], v[4], v[5]);
  const double norm = u.norm();
  if (std::abs(norm - 1.0) > kUnitTolerance) {
    throw UsageError(fmt::format(
        "--magnet: direction ({}, {}, {}) has norm {:.6g}; give a unit vector (norms within "
        "{} of 1 are normalised, others are rejected)",
        v[3], v[4], v[5], norm, kUnitTolerance));
  }
  pose.direction = u / norm;
  const std::vector<Eigen::Vector3d> points = ParsePoints(args.at);
  const MagnetSpec& magnet = rig.magnet;
  const double moment = magnet.Moment_Am2();
  std::vector<PointResult> results;
  for (const Eigen::Vector3d& p : points) {
    if (physics::InsideCylinderMagnet(magnet, pose, p)) {
      throw UsageError(fmt::format(
          "--at {} mm is inside (or on) the magnet (cylinder D {} x L {} mm centred at {} mm): "
          "the models are for points outside it",
          FormatMm(p), magnet.diameter_m * kMmPerM, magnet.length_m * kMmPerM,
          FormatMm(pose.position_m)));
    }
    const Eigen::Vector3d B =
        model == "dipole"
            ? physics::DipoleField(moment * pose.direction, pose.position_m, p)
            : physics::CylinderMagnetField(magnet, pose, p);
    results.push_back({p, B});
  }
  nlohmann::ordered_json source = {
      {"source", "magnet"},
      {"model", model},
      {"magnet",
       {{"position_mm", Vec(pose.position_m * kMmPerM)},
        {"direction", Vec(pose.direction)},
        {"diameter_mm", magnet.diameter_m * kMmPerM},
        {"length_mm", magnet.length_m * kMmPerM},
        {"remanence_T", magnet.remanence_T},
        {"moment_Am2", moment}}}};
  const std::string header = fmt::format(
      "Magnet field ({} model; moment {:.6g} A m^2) at {} mm, direction ({:.6g}, {:.6g}, {:.6g}):",
      model, moment, FormatMm(pose.position_m), pose.direction.x(), pose.direction.y(),
      pose.direction.z());
  PrintPoints(args, source, header, results);
}

physics::CoilModelKind CoilKind(const std::string& model) {
  if (model.empty() || model == "table") return physics::CoilModelKind::kTable;
  if (model == "exact") return physics::CoilModelKind::kExact;
  throw UsageError("--model " + model + ": with --coil or --gain-matrix use exact or table");
}

void RunCoil(const FieldArgs& args, const Rig& rig) {
  const physics::CoilModelKind kind = CoilKind(args.model);
  if (args.coil < 0 || args.coil >= rig.num_coils()) {
    throw UsageError(fmt::format("--coil {}: index out of range (the rig has {} coils, 0..{})",
                                 args.coil, rig.num_coils(), rig.num_coils() - 1));
  }
  if (!std::isfinite(args.current_A)) throw UsageError("--current: must be finite");
  const CoilSpec& spec = rig.coils[static_cast<std::size_t>(args.coil)];
  if (std::abs(args.current_A) > spec.current_limit_A) {
    std::cerr << fmt::format("magloc field: note: {} A exceeds coil {}'s limit of {} A\n",
                             args.current_A, args.coil, spec.current_limit_A);
  }
  const std::vector<Eigen::Vector3d> points = ParsePoints(args.at);
  const physics::CoilArrayField coils = physics::MakeCoilArray(rig, kind);
  std::vector<PointResult> results;
  for (const Eigen::Vector3d& p : points) {
    if (physics::InsideCoilWinding(spec, p)) {
      throw UsageError(fmt::format(
          "--at {} mm is inside (or on) the winding of coil {} (centre {} mm): the models are "
          "for points outside the winding",
          FormatMm(p), args.coil, FormatMm(spec.centre_m)));
    }
    results.push_back({p, args.current_A * coils.FieldPerAmp(args.coil, p)});
  }
  const std::string model = kind == physics::CoilModelKind::kTable ? "table" : "exact";
  nlohmann::ordered_json source = {{"source", "coil"},
                           {"model", model},
                           {"model_detail", coils.model().Describe()},
                           {"coil",
                            {{"index", args.coil},
                             {"centre_mm", Vec(spec.centre_m * kMmPerM)},
                             {"axis", Vec(spec.axis)},
                             {"current_A", args.current_A},
                             {"gain", spec.gain}}}};
  const std::string header =
      fmt::format("Field of coil {} at {} A ({}; centre {} mm):", args.coil, args.current_A,
                  coils.model().Describe(), FormatMm(spec.centre_m));
  PrintPoints(args, source, header, results);
}

void RunGainMatrix(const FieldArgs& args, const Rig& rig) {
  const physics::CoilModelKind kind = CoilKind(args.model);
  const physics::CoilArrayField coils = physics::MakeCoilArray(rig, kind);
  const Eigen::MatrixXd G = physics::GainMatrix(rig, coils);
  const std::string model = kind == physics::CoilModelKind::kTable ? "table" : "exact";
  if (args.json) {
    nlohmann::ordered_json j;
    j["model"] = model;
    j["model_detail"] = coils.model().Describe();
    j["rows"] = G.rows();
    j["cols"] = G.cols();
    j["units"] = "T/A";
    j["row_order"] = "sensor-major: row 3*s+a is sensor s, axis a (0 x, 1 y, 2 z)";
    j["G"] = nlohmann::ordered_json::array();
    for (int r = 0; r < G.rows(); ++r) {
      nlohmann::ordered_json row = nlohmann::ordered_json::array();
      for (int c = 0; c < G.cols(); ++c) row.push_back(G(r, c));
      j["G"].push_back(row);
    }
    std::cout << j.dump() << "\n";
    return;
  }
  std::cout << fmt::format("Gain matrix G ({} x {}, gauss per ampere; {}):\n", G.rows(), G.cols(),
                           coils.model().Describe());
  std::cout << "  row       ";
  for (int c = 0; c < G.cols(); ++c) std::cout << fmt::format("{:>7d}", c);
  std::cout << "\n";
  const char* axis_names = "xyz";
  for (int r = 0; r < G.rows(); ++r) {
    std::cout << fmt::format("  s{:02d}.{}    ", r / 3, axis_names[r % 3]);
    for (int c = 0; c < G.cols(); ++c) std::cout << fmt::format("{:7.2f}", G(r, c) * kGaussPerTesla);
    std::cout << "\n";
  }
  std::cout << fmt::format("  max |G| = {:.3f} G/A\n", G.cwiseAbs().maxCoeff() * kGaussPerTesla);
}

void RunField(const FieldArgs& args) {
  const int modes = (args.magnet.empty() ? 0 : 1) + (args.coil >= 0 || args.coil < -1 ? 1 : 0) +
                    (args.gain_matrix ? 1 : 0);
  if (modes != 1) {
    throw UsageError("give exactly one of --magnet X,Y,Z,UX,UY,UZ, --coil INDEX or --gain-matrix");
  }
  if (!args.gain_matrix && args.at.empty()) {
    throw UsageError("give at least one --at X,Y,Z (mm) to evaluate the field at");
  }
  if (args.gain_matrix && !args.at.empty()) {
    throw UsageError("--gain-matrix evaluates at the rig's sensors; --at is not used with it");
  }
  const Rig rig = LoadRigOrDefault(args.rig_path);
  if (!args.magnet.empty()) {
    RunMagnet(args, rig);
  } else if (args.gain_matrix) {
    RunGainMatrix(args, rig);
  } else {
    RunCoil(args, rig);
  }
}

}  // namespace

void RegisterField(CLI::App& root) {
  auto args = std::make_shared<FieldArgs>();
  CLI::App* cmd = root.add_subcommand(
      "field", "Evaluate the field models at points (magnet dipole/cylinder, coil exact/table, G)");
  AddRigOption(cmd, &args->rig_path);
  AddJsonOption(cmd, &args->json);
  cmd->add_option("--magnet", args->magnet,
                  "Magnet pose X,Y,Z,UX,UY,UZ: centre in mm (board frame) and unit direction "
                  "(norm within 1e-3 of 1 is normalised, otherwise rejected)");
  CLI::Option* coil_opt = cmd->add_option("--coil", args->coil, "Coil index (0-based)");
  CLI::Option* current_opt =
      cmd->add_option("--current", args->current_A, "Coil current in amperes (default 1)");
  cmd->add_option("--model", args->model,
                  "Model: dipole|cylinder with --magnet (default dipole); exact|table with "
                  "--coil or --gain-matrix (default table)");
  cmd->add_option("--at", args->at, "Evaluation point X,Y,Z in mm (repeatable)")
      ->allow_extra_args(false);
  cmd->add_flag("--gain-matrix", args->gain_matrix,
                "Print the sensor gain matrix G (3S x N, T/A, rows sensor-major x,y,z)");
  cmd->footer(
      "Output: with --json {\"points\": [{\"at_mm\": [x,y,z], \"B_T\": [bx,by,bz]}, ...]} (tesla);\n"
      "--gain-matrix --json prints {\"G\": [[...], ...]} with rows 3*sensor+axis.\n"
      "Points inside the magnet or the coil's winding are rejected.\n"
      "Examples:\n"
      "  magloc field --magnet 0,0,80,0,0,1 --model cylinder --at 19,19,0 --at 57,57,0 --json\n"
      "  magloc field --coil 9 --current 4 --model exact --at 0,0,0 --json\n"
      "  magloc field --gain-matrix --json");
  cmd->callback([args, coil_opt, current_opt] {
    if (coil_opt->count() > 0 && args->coil < 0) {
      throw UsageError(fmt::format("--coil {}: index must be >= 0", args->coil));
    }
    if (coil_opt->count() == 0) args->coil = -1;
    if (current_opt->count() > 0 && coil_opt->count() == 0) {
      throw UsageError("--current is only used with --coil INDEX");
    }
    RunField(*args);
  });
}

namespace {

// Runs `fn` repeatedly for at least `seconds`; returns evaluations per second.
template <typename Fn>
double Rate(double seconds, long batch, Fn fn) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  long count = 0;
  double elapsed = 0.0;
  do {
    for (long i = 0; i < batch; ++i) fn();
    count += batch;
    elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  } while (elapsed < seconds);
  return count / elapsed;
}

volatile double g_sink = 0.0;

}  // namespace

void RegisterBenchField(CLI::App& bench) {
  auto rig_path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  auto seconds = std::make_shared<double>(0.2);
  CLI::App* cmd = bench.add_subcommand(
      "field", "Benchmark field, Jacobian, G and A(pose) evaluation (single thread)");
  AddRigOption(cmd, rig_path.get());
  AddJsonOption(cmd, json.get());
  cmd->add_option("--seconds", *seconds, "Minimum time per measurement (default 0.2 s)")
      ->check(NumberInRange(0.001, 60.0));
  cmd->footer("Example: magloc bench field --json");
  cmd->callback([rig_path, json, seconds] {
    const Rig rig = LoadRigOrDefault(*rig_path);
    const physics::CoilArrayField table = physics::MakeCoilArray(rig, physics::CoilModelKind::kTable);
    const physics::CoilArrayField exact = physics::MakeCoilArray(rig, physics::CoilModelKind::kExact);
    MagnetPose pose;
    pose.position_m = {0.01, -0.005, 0.08};
    pose.direction = Eigen::Vector3d(0.1, 0.2, 1.0).normalized();
    const double m = rig.magnet.Moment_Am2();
    const Eigen::Vector3d sensor = rig.sensors.empty() ? Eigen::Vector3d::Zero()
                                                       : rig.sensors.front().position_m;
    const double t = *seconds;
    struct Item {
      std::string name;
      std::string unit;
      double rate;
    };
    std::vector<Item> items;
    items.push_back({"dipole_field", "evaluations", Rate(t, 1000, [&] {
                       g_sink = g_sink + physics::DipoleField(m * pose.direction, pose.position_m, sensor).x();
                     })});
    items.push_back({"dipole_field_with_jacobians", "evaluations", Rate(t, 1000, [&] {
                       Eigen::Matrix3d Jp, Ju;
                       g_sink = g_sink + physics::DipoleFieldWithJacobians(m, pose.position_m, pose.direction, sensor, &Jp, &Ju).x() + Jp(0, 0) + Ju(0, 0);
                     })});
    items.push_back({"cylinder_field", "evaluations", Rate(t, 100, [&] {
                       g_sink = g_sink + physics::CylinderMagnetField(rig.magnet, pose, sensor).x();
                     })});
    items.push_back({"coil_field_table", "evaluations", Rate(t, 1000, [&] {
                       g_sink = g_sink + table.FieldPerAmp(0, sensor).x();
                     })});
    items.push_back({"coil_field_exact", "evaluations", Rate(t, 10, [&] {
                       g_sink = g_sink + exact.FieldPerAmp(0, sensor).x();
                     })});
    items.push_back({"coil_field_gradient_table", "evaluations", Rate(t, 1000, [&] {
                       Eigen::Matrix3d G;
                       g_sink = g_sink + table.FieldPerAmpWithGradient(0, pose.position_m, &G).x() + G(0, 0);
                     })});
    items.push_back({"coil_field_gradient_exact", "evaluations", Rate(t, 10, [&] {
                       Eigen::Matrix3d G;
                       g_sink = g_sink + exact.FieldPerAmpWithGradient(0, pose.position_m, &G).x() + G(0, 0);
                     })});
    items.push_back({"gain_matrix_table", "matrices", Rate(t, 1, [&] {
                       g_sink = g_sink + physics::GainMatrix(rig, table)(0, 0);
                     })});
    items.push_back({"gain_matrix_exact", "matrices", Rate(t, 1, [&] {
                       g_sink = g_sink + physics::GainMatrix(rig, exact)(0, 0);
                     })});
    items.push_back({"wrench_matrix_table", "matrices", Rate(t, 10, [&] {
                       g_sink = g_sink + physics::WrenchMatrix(table, pose, m)(0, 0);
                     })});
    items.push_back({"wrench_matrix_exact", "matrices", Rate(t, 1, [&] {
                       g_sink = g_sink + physics::WrenchMatrix(exact, pose, m)(0, 0);
                     })});
    if (*json) {
      nlohmann::ordered_json j;
      j["rig"] = rig.name;
      j["sensors"] = rig.num_sensors();
      j["coils"] = rig.num_coils();
      for (const Item& it : items) {
        j["results"][it.name] = {{"per_second", it.rate}, {"ns_each", 1e9 / it.rate},
                                 {"unit", it.unit}};
      }
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << fmt::format("Field model evaluation rates (rig '{}': {} sensors, {} coils; one thread)\n",
                               rig.name, rig.num_sensors(), rig.num_coils());
      for (const Item& it : items) {
        std::cout << fmt::format("  {:<30s} {:>14.1f} {}/s  ({:.3g} us each)\n", it.name, it.rate,
                                 it.unit, 1e6 / it.rate);
      }
    }
  });
}

}  // namespace magloc::app
