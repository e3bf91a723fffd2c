// Placeholder registrations: these subcommands exist in the CLI but are not built yet.
// The issue that builds each one replaces this file.
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

namespace magloc::app {

void RegisterViewer(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("viewer", "Three-projection viewer, live over LCM or from a log [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("viewer: not implemented yet (issue 7)"); });
}

}  // namespace magloc::app
