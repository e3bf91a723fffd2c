// Shared pieces of the magloc command line: errors and exit codes, common flags, rig loading.
//
// Exit status: 0 success, 1 the run failed (RunError or any runtime failure), 2 bad usage
// (UsageError, CLI parse errors, bad rig/config files). Every failure prints one line
// "magloc <command>: <reason>" on stderr.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "magloc/core/rig.h"
#include "magloc/core/validate.h"

namespace magloc::app {

/// Bad flags, bad files, impossible requests: exit status 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// The run itself failed (device lost, localization failed, test failed): exit status 1.
class RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Adds `--rig PATH` (default: models/default_rig.yaml) to `cmd`.
CLI::Option* AddRigOption(CLI::App* cmd, std::string* rig_path);
/// Adds `--json` (machine-readable output on stdout) to `cmd`.
CLI::Option* AddJsonOption(CLI::App* cmd, bool* json);
/// Adds `--seed S` (seeded randomness; default 1) to `cmd`.
CLI::Option* AddSeedOption(CLI::App* cmd, std::uint64_t* seed);
/// An LCM provider URL (udpm, mpudpm, memq, file, tcpq): refused at parse time, exit 2, before
/// liblcm prints its own error and the run goes on without a bus.
CLI::Validator LcmUrl();
/// Adds `--lcm URL` (LCM provider; default udpm://239.255.76.67:7667?ttl=0) to `cmd`.
CLI::Option* AddLcmOption(CLI::App* cmd, std::string* lcm_url);
constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0";

// Option groups that several subcommands share: one registration (name, check) each; the
// description says what the flag means to that subcommand.
/// `--sensor NAME`, one of the simulated magnetometers: hmc5983 | future | ideal.
CLI::Option* AddSensorOption(CLI::App* cmd, std::string* sensor, const std::string& description);
/// `--path NAME`, a setpoint path out of `allowed` (of hold, circle, steps).
CLI::Option* AddSetpointPathOption(CLI::App* cmd, std::string* path,
                                   const std::vector<std::string>& allowed,
                                   const std::string& description);
/// `--height-mm MM`, the path centre's height above the coil tops, 15-70 mm.
CLI::Option* AddHeightOption(CLI::App* cmd, double* height_mm, const std::string& description);
/// `NAME` (`--coil-model-error` unless given): how the real coils differ from the model,
/// none | realistic | FRACTION (core/coil_model_error.h reads it).
CLI::Option* AddCoilModelErrorOption(CLI::App* cmd, std::string* error,
                                     const std::string& description,
                                     const std::string& name = "--coil-model-error");
/// `--alt-period-ms`, `--alt-window-ms`, `--alt-settle-ms`: the alternation's timing (ms; NaN
/// defaults: derived, sim/alternation_timing.h).
std::vector<CLI::Option*> AddAlternationTimingOptions(CLI::App* cmd, double* period_ms,
                                                      double* window_ms, double* settle_ms);

/// A model file's path as given, or, when it is relative and not found from the current folder,
/// the same file in the shipped models' folder (ModelsDir(), where the default rig is found),
/// with or without a leading "models/". Unchanged when neither exists (the loader says so).
std::string ResolveModelPath(const std::string& path);
/// Loads the rig at `path` ("" = default; ResolveModelPath). A RigError propagates (main maps it
/// to exit 2).
Rig LoadRigOrDefault(const std::string& path);

/// True when stdout (fd 1) / stdin (fd 0) is a terminal: progress bars and the wizard use it.
bool StdoutIsTerminal();
bool StdinIsTerminal();

/// A one-line progress bar on stderr when it is a terminal; silent otherwise.
class Progress {
 public:
  Progress(std::string label, long total);
  ~Progress();
  void Update(long done);
  void Finish();

 private:
  std::string label_;
  long total_;
  long last_percent_ = -1;
  bool enabled_;
  bool finished_ = false;
};

// Flag validators (CLI11 checks): a bad value fails the parse with "--flag: what is wrong"
// (exit 2). NaN and infinities never pass; the checks are those of core/validate.h.
CLI::Validator FiniteNumber();
CLI::Validator PositiveNumber(double max = validate::kNoLimit);
CLI::Validator NonNegativeNumber(double max = validate::kNoLimit);
CLI::Validator NumberInRange(double lo, double hi);
/// For integer flags: a whole number in [lo, hi]. "1e3" is read as 1000; "1.5" and values out
/// of range are refused (never truncated or wrapped).
CLI::Validator WholeNumber(long long lo, long long hi);

/// Parses "x,y,z" (or "x,y,z,ux,uy,uz" with n = 6) into numbers; throws UsageError naming
/// `flag` when it is malformed.
std::vector<double> ParseNumberList(const std::string& text, std::size_t n,
                                    const std::string& flag);

}  // namespace magloc::app
