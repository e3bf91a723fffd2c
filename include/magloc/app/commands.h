// Registration of every magloc subcommand. Each Register* lives in src/app/cmd_<name>.cpp,
// adds its subcommand (with flags, --help text and an example) and sets its callback.
#pragma once

#include <CLI/CLI.hpp>

namespace magloc::app {

// Physics core.
void RegisterRig(CLI::App& root);
void RegisterField(CLI::App& root);
void RegisterBenchField(CLI::App& bench);
// Localizers.
void RegisterSimLocalize(CLI::App& sim);
void RegisterLocalize(CLI::App& root);
void RegisterBenchLocalize(CLI::App& bench);
// Levitation loop.
void RegisterSimLevitate(CLI::App& sim);
void RegisterSimStudy(CLI::App& sim);
void RegisterBenchControl(CLI::App& bench);
void RegisterDemo(CLI::App& root);
// The closed loop on the rig (live board, bus coils and tracker).
void RegisterLevitate(CLI::App& root);
void RegisterBridgeCheck(CLI::App& root);
// Recording, replay, calibration.
void RegisterRecord(CLI::App& root);
void RegisterReplay(CLI::App& root);
void RegisterExport(CLI::App& root);
void RegisterCalibrate(CLI::App& root);
void RegisterError(CLI::App& root);
void RegisterCoilTest(CLI::App& root);
// Sensor hardware path.
void RegisterSensors(CLI::App& root);
void RegisterVirtualBoard(CLI::App& root);
// Viewer.
void RegisterViewer(CLI::App& root);
// Front end.
void RegisterWizard(CLI::App& root);
/// Runs the startup wizard on stdin/stdout; returns the exit status.
int RunWizard();

}  // namespace magloc::app
