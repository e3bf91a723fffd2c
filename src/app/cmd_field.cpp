// Placeholder registrations: these subcommands exist in the CLI but are not built yet.
// The issue that builds each one replaces this file.
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

namespace magloc::app {

void RegisterField(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("field", "Evaluate the field models at points (dipole, cylinder, coil) [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("field: not implemented yet (issue 2)"); });
}

void RegisterBenchField(CLI::App& bench) {
  CLI::App* cmd = bench.add_subcommand("field", "Benchmark field, Jacobian, G and A(pose) evaluation [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("field: not implemented yet (issue 2)"); });
}

}  // namespace magloc::app
