// Placeholder registrations: these subcommands exist in the CLI but are not built yet.
// The issue that builds each one replaces this file.
#include <cstdio>
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

namespace magloc::app {

void RegisterWizard(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("wizard", "The startup wizard of Table 3-5 [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("wizard: not implemented yet (issue 8)"); });
}

int RunWizard() {
  std::fprintf(stderr, "magloc: the wizard is not implemented yet (issue 8); see magloc --help\n");
  return 1;
}

}  // namespace magloc::app
