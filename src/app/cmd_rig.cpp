// `magloc rig`: the rig summary, readable or as JSON (lengths in mm).
#include <cstdio>
#include <iostream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/core/units.h"

namespace magloc::app {
namespace {

nlohmann::json Mm(const Eigen::Vector3d& v_m) {
  return {v_m.x() * kMmPerM, v_m.y() * kMmPerM, v_m.z() * kMmPerM};
}

nlohmann::json RigJson(const Rig& rig) {
  nlohmann::json j;
  j["name"] = rig.name;
  j["source"] = rig.source_path;
  for (int i = 0; i < rig.num_sensors(); ++i) {
    const SensorSite& s = rig.sensors[static_cast<std::size_t>(i)];
    nlohmann::json axes = nlohmann::json::array();
    for (int a = 0; a < 3; ++a) axes.push_back({s.axes(a, 0), s.axes(a, 1), s.axes(a, 2)});
    j["sensors"].push_back({{"index", i}, {"position_mm", Mm(s.position_m)}, {"axes", axes}});
  }
  for (int i = 0; i < rig.num_coils(); ++i) {
    const CoilSpec& c = rig.coils[static_cast<std::size_t>(i)];
    j["coils"].push_back({{"index", i},
                          {"centre_mm", Mm(c.centre_m)},
                          {"axis", {c.axis.x(), c.axis.y(), c.axis.z()}},
                          {"inner_diameter_mm", 2 * c.inner_radius_m * kMmPerM},
                          {"outer_diameter_mm", 2 * c.outer_radius_m * kMmPerM},
                          {"height_mm", c.height_m * kMmPerM},
                          {"turns", c.turns},
                          {"resistance_ohm", c.resistance_ohm},
                          {"current_limit_A", c.current_limit_A},
                          {"gain", c.gain}});
  }
  const MagnetSpec& m = rig.magnet;
  j["magnet"] = {{"shape", m.shape},
                 {"diameter_mm", m.diameter_m * kMmPerM},
                 {"length_mm", m.length_m * kMmPerM},
                 {"remanence_T", m.remanence_T},
                 {"density_kgpm3", m.density_kgpm3},
                 {"moment_Am2", m.Moment_Am2()},
                 {"mass_kg", m.Mass_kg()}};
  j["workspace"] = {{"z_min_mm", rig.workspace.z_min_m * kMmPerM},
                    {"z_max_mm", rig.workspace.z_max_m * kMmPerM},
                    {"xy_radius_mm", rig.workspace.xy_radius_m * kMmPerM},
                    {"coil_top_z_mm", rig.coil_top_z_m() * kMmPerM}};
  return j;
}

void PrintRig(const Rig& rig) {
  const MagnetSpec& m = rig.magnet;
  std::cout << fmt::format("Rig '{}' ({})\n", rig.name, rig.source_path);
  std::cout << fmt::format("  sensors: {} three-axis ({} axes)\n", rig.num_sensors(), rig.num_axes());
  for (int i = 0; i < rig.num_sensors(); ++i) {
    const Eigen::Vector3d p = rig.sensors[static_cast<std::size_t>(i)].position_m * kMmPerM;
    std::cout << fmt::format("    {:2d}  ({:7.2f}, {:7.2f}, {:6.2f}) mm\n", i, p.x(), p.y(), p.z());
  }
  std::cout << fmt::format("  coils: {}\n", rig.num_coils());
  for (int i = 0; i < rig.num_coils(); ++i) {
    const CoilSpec& c = rig.coils[static_cast<std::size_t>(i)];
    const Eigen::Vector3d p = c.centre_m * kMmPerM;
    std::cout << fmt::format(
        "    {:2d}  centre ({:7.2f}, {:7.2f}, {:6.2f}) mm  ID {:.1f} OD {:.1f} H {:.1f} mm  "
        "{} turns  {:.1f} ohm  +-{:.1f} A\n",
        i, p.x(), p.y(), p.z(), 2 * c.inner_radius_m * kMmPerM, 2 * c.outer_radius_m * kMmPerM,
        c.height_m * kMmPerM, c.turns, c.resistance_ohm, c.current_limit_A);
  }
  std::cout << fmt::format(
      "  magnet: {} D {:.2f} x L {:.2f} mm, Br {:.2f} T, {:.0f} kg/m^3 -> moment {:.4f} A m^2, "
      "mass {:.3f} g\n",
      m.shape, m.diameter_m * kMmPerM, m.length_m * kMmPerM, m.remanence_T, m.density_kgpm3,
      m.Moment_Am2(), m.Mass_kg() * 1e3);
  std::cout << fmt::format(
      "  workspace: z {:.1f}..{:.1f} mm (coil tops at {:.1f} mm), |xy| <= {:.1f} mm\n",
      rig.workspace.z_min_m * kMmPerM, rig.workspace.z_max_m * kMmPerM,
      rig.coil_top_z_m() * kMmPerM, rig.workspace.xy_radius_m * kMmPerM);
}

}  // namespace

void RegisterRig(CLI::App& root) {
  struct Opts {
    std::string rig;
    bool json = false;
  };
  auto opts = std::make_shared<Opts>();
  CLI::App* cmd = root.add_subcommand("rig", "Print the rig: sensors, coils, magnet, workspace");
  cmd->footer("Example:\n  magloc rig --rig models/rig_64_sensors.yaml --json");
  AddRigOption(cmd, &opts->rig);
  AddJsonOption(cmd, &opts->json);
  cmd->callback([opts] {
    const Rig rig = LoadRigOrDefault(opts->rig);
    if (opts->json) {
      std::cout << RigJson(rig).dump(2) << "\n";
    } else {
      PrintRig(rig);
    }
  });
}

}  // namespace magloc::app
