// Placeholder registrations: these subcommands exist in the CLI but are not built yet.
// The issue that builds each one replaces this file.
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

namespace magloc::app {

void RegisterSensors(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("sensors", "Read the sensor array (serial, USB or simulated) [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("sensors: not implemented yet (issue 6)"); });
}

void RegisterVirtualBoard(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("virtual-board", "Emulate the Arduino Due board on a pty [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("virtual-board: not implemented yet (issue 6)"); });
}

}  // namespace magloc::app
