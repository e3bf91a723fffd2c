// Placeholder registrations: these subcommands exist in the CLI but are not built yet.
// The issue that builds each one replaces this file.
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"

namespace magloc::app {

void RegisterRecord(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("record", "Record a run as an LCM log [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("record: not implemented yet (issue 5)"); });
}

void RegisterReplay(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("replay", "Replay a recorded LCM log through a localizer [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("replay: not implemented yet (issue 5)"); });
}

void RegisterExport(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("export", "Export an LCM log to CSV [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("export: not implemented yet (issue 5)"); });
}

void RegisterCalibrate(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("calibrate", "Calibrate the sensor array from a recording [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("calibrate: not implemented yet (issue 5)"); });
}

void RegisterError(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("error", "Localization error against ground truth [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("error: not implemented yet (issue 5)"); });
}

void RegisterCoilTest(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand("coil-test", "Coil calibration test (section 4.2.2) [not yet implemented]");
  cmd->allow_extras();
  cmd->callback([] { throw RunError("coil-test: not implemented yet (issue 5)"); });
}

}  // namespace magloc::app
