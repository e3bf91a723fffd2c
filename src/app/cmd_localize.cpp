// Placeholder registrations: these subcommands exist in the CLI but are not built yet.
// The issue that builds each one replaces this file.
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

namespace magloc::app {

void RegisterSimLocalize(CLI::App& sim) {
  CLI::App* cmd = sim.add_subcommand("localize", "Simulated localization experiment (Table 4-1) [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("localize: not implemented yet (issue 3)"); });
}

void RegisterLocalize(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("localize", "Localize recorded readings from a CSV file [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("localize: not implemented yet (issue 3)"); });
}

void RegisterBenchLocalize(CLI::App& bench) {
  CLI::App* cmd = bench.add_subcommand("localize", "Localizer solves per second, warm and cold [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("localize: not implemented yet (issue 3)"); });
}

}  // namespace magloc::app
