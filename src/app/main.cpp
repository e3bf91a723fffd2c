// magloc: one binary, one subcommand per capability. With no arguments on a terminal it starts
// the startup wizard (Table 3-5); with no arguments elsewhere it prints help.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <glog/logging.h>

#include "cli_suggest.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/core/io.h"
#include "magloc/core/rig.h"

namespace {

// --verbose may appear anywhere on the command line (it is taken out before parsing), or
// MAGLOC_VERBOSE=1 in the environment: it lets the libraries' own log lines (Ceres/glog, LCM)
// through to stderr. Without it they stay out of the user's terminal.
std::vector<char*> TakeVerbose(int argc, char** argv) {
  std::vector<char*> args;
  bool verbose = false;
  if (const char* env = std::getenv("MAGLOC_VERBOSE"); env != nullptr && *env != '\0' &&
                                                      std::strcmp(env, "0") != 0) {
    verbose = true;
  }
  for (int i = 0; i < argc; ++i) {
    if (i > 0 && std::strcmp(argv[i], "--verbose") == 0) {
      verbose = true;
      continue;
    }
    if (i > 0 && std::strcmp(argv[i], "--") == 0) {
      for (; i < argc; ++i) args.push_back(argv[i]);
      break;
    }
    args.push_back(argv[i]);
  }
  magloc::io::SetVerbose(verbose);
  FLAGS_minloglevel = verbose ? google::GLOG_INFO : google::GLOG_FATAL;
  FLAGS_logtostderr = true;
  return args;
}

int Run(int argc_in, char** argv_in) {
  using namespace magloc::app;
  std::vector<char*> args = TakeVerbose(argc_in, argv_in);
  const int argc = static_cast<int>(args.size());
  char** argv = args.data();
  CLI::App app{
      "magloc - magnetic localization of a levitated magnet (sensor array + 27-coil maglev).\n"
      "With no hardware attached everything runs against a simulation of the rig.\n"
      "Run `magloc` alone on a terminal for the startup wizard, or `magloc demo` to start.",
      "magloc"};
  app.require_subcommand(0, 1);
  app.set_version_flag("--version", "magloc 0.1.0");
  app.footer("Examples:\n  magloc demo\n  magloc rig --json\n  magloc sim localize --noise 0.05\n"
             "Each subcommand has --help with an example. --verbose (anywhere) shows the\n"
             "libraries' own log lines. Exit status: 0 ok, 1 the run failed, 2 bad usage or a\n"
             "bad input file.");

  RegisterDemo(app);
  RegisterLevitate(app);
  RegisterBridgeCheck(app);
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
    // An unknown word: name it, where it was, and the nearest name that exists.
    const std::string diagnosis =
        DiagnoseCommandLine(app, std::vector<std::string>(argv + 1, argv + argc));
    std::cerr << "magloc: " << (diagnosis.empty() ? std::string(e.what()) : diagnosis)
              << " (see --help)\n";
    return 2;
  } catch (const magloc::RigError& e) {
    std::cerr << "magloc: " << e.what() << "\n";
    return 2;
  } catch (const magloc::io::FileError& e) {
    std::cerr << "magloc: " << e.what() << "\n";
    return 2;
  } catch (const magloc::io::WriteError& e) {
    std::cerr << "magloc: " << e.what() << "\n";
    return 1;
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

}  // namespace

int main(int argc, char** argv) {
  // Anything that escapes Run (an exception while reporting one) still exits 1, not abort.
  try {
    return Run(argc, argv);
  } catch (...) {
    std::fputs("magloc: unexpected error\n", stderr);
    return 1;
  }
}
