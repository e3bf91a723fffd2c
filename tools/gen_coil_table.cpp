// gen_coil_table: writes the coil field table (models/coil_table.txt) from the exact thick-coil
// evaluator. Deterministic: the same command regenerates the file byte for byte.
//
//   gen_coil_table --out models/coil_table.txt [--rig models/default_rig.yaml]
//                  [--step-mm 1] [--r-max-mm 220] [--z-max-mm 120]
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"

int main(int argc, char** argv) {
  CLI::App app{"Generate the per-ampere coil field table (B_r, B_z and derivatives on an (r, z) grid)"};
  std::string out_path;
  std::string rig_path;
  double step_mm = 1.0;
  double r_max_mm = 220.0;
  double z_max_mm = 120.0;
  app.add_option("--out", out_path, "Output file (default: stdout)");
  app.add_option("--rig", rig_path, "Rig whose coil winding to tabulate (default: the default rig)");
  app.add_option("--step-mm", step_mm, "Grid spacing in mm")->check(CLI::Range(0.05, 10.0));
  app.add_option("--r-max-mm", r_max_mm, "Largest radius in mm")->check(CLI::Range(1.0, 2000.0));
  app.add_option("--z-max-mm", z_max_mm, "Largest |z| in mm")->check(CLI::Range(1.0, 2000.0));
  app.footer("Example: gen_coil_table --out models/coil_table.txt");
  CLI11_PARSE(app, argc, argv);
  try {
    const magloc::Rig rig =
        magloc::LoadRig(rig_path.empty() ? magloc::DefaultRigPath() : rig_path);
    if (rig.coils.empty()) throw std::runtime_error("the rig has no coils");
    const auto geometry = magloc::physics::CoilGeometry::From(rig.coils.front());
    magloc::physics::CoilTableGrid grid;
    grid.step_m = step_mm * 1e-3;
    grid.r_max_m = r_max_mm * 1e-3;
    grid.z_max_m = z_max_mm * 1e-3;
    const std::string text = magloc::physics::GenerateCoilTableText(geometry, grid);
    if (out_path.empty()) {
      std::cout << text;
    } else {
      std::ofstream out(out_path, std::ios::binary);
      if (!out) throw std::runtime_error(out_path + ": cannot write");
      out << text;
      if (!out) throw std::runtime_error(out_path + ": write failed");
      std::cerr << "gen_coil_table: wrote " << out_path << " (" << text.size() << " bytes)\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "gen_coil_table: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
