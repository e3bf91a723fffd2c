// Placeholder registrations: these subcommands exist in the CLI but are not built yet.
// The issue that builds each one replaces this file.
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

namespace magloc::app {

void RegisterSimLevitate(CLI::App& sim) {
  CLI::App* cmd = sim.add_subcommand("levitate", "Closed-loop levitation in simulation [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("levitate: not implemented yet (issue 4)"); });
}

void RegisterSimStudy(CLI::App& sim) {
  CLI::App* cmd = sim.add_subcommand("study", "Sensor x coil-model error x alternation study grid [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("study: not implemented yet (issue 4)"); });
}

void RegisterBenchControl(CLI::App& bench) {
  CLI::App* cmd = bench.add_subcommand("control", "Control-cycle time and lockstep speed [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("control: not implemented yet (issue 4)"); });
}

void RegisterDemo(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("demo", "The main job: levitate along the circle in simulation [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("demo: not implemented yet (issue 4)"); });
}

}  // namespace magloc::app
