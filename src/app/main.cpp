// magloc: one binary, one subcommand per capability. With no arguments on a terminal it starts
// the startup wizard (Table 3-5); with no arguments elsewhere it prints help.
#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>

#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/core/rig.h"

int main(int argc, char** argv) {
  using namespace magloc::app;
  CLI::App app{
      "magloc - magnetic localization of a levitated magnet (sensor array + 27-coil maglev).\n"
      "With no hardware attached everything runs against a simulation of the rig.\n"
      "Run `magloc` alone on a terminal for the startup wizard, or `magloc demo` to start.",
      "magloc"};
  app.require_subcommand(0, 1);
  app.set_version_flag("--version", "magloc 0.1.0");
  app.footer("Examples:\n  magloc demo\n  magloc rig --json\n  magloc sim localize --noise 0.05\n"
             "Each subcommand has --help with an example.");

  RegisterDemo(app);
  RegisterLevitate(app);
  RegisterWizard(app);
  RegisterRig(app);
  RegisterField(app);
  CLI::App* sim = app.add_subcommand("sim", "Simulated experiments (localization, levitation)");
  sim->require_subcommand(1);
  RegisterSimLocalize(*sim);
  RegisterSimLevitate(*sim);
  RegisterSimStudy(*sim);
  RegisterLocalize(app);
  RegisterSensors(app);
  RegisterVirtualBoard(app);
  RegisterRecord(app);
  RegisterReplay(app);
  RegisterExport(app);
  RegisterCalibrate(app);
  RegisterError(app);
  RegisterCoilTest(app);
  RegisterViewer(app);
  CLI::App* bench = app.add_subcommand("bench", "Benchmarks printing JSON (field, localize, control)");
  bench->require_subcommand(1);
  RegisterBenchField(*bench);
  RegisterBenchLocalize(*bench);
  RegisterBenchControl(*bench);

  if (argc == 1) {
    if (StdinIsTerminal() && StdoutIsTerminal()) return RunWizard();
    std::cout << app.help();
    return 0;
  }

  std::string which = "magloc";
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "magloc: " << e.what() << " (see --help)\n";
    return 2;
  } catch (const magloc::RigError& e) {
    std::cerr << "magloc: " << e.what() << "\n";
    return 2;
  } catch (const UsageError& e) {
    std::cerr << "magloc: " << e.what() << "\n";
    return 2;
  } catch (const RunError& e) {
    std::cerr << "magloc: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "magloc: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
