// libFuzzer target: the readings CSV reader of `magloc localize --in` (src/app/cmd_localize.cpp),
// run in process through the real command line: `localize --in FILE --out /dev/null` with the
// dipole or the given-orientation localizer (the first input byte chooses). The command must
// finish or reject the file with a UsageError / RunError; any other exception is a finding.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "fuzz_file.h"
#include "loader_contract.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/core/rig.h"

namespace {
std::ostringstream g_discard;  // the command's per-row messages on std::cerr
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // The command prints a summary on stdout and one line per skipped row on std::cerr; libFuzzer
  // and the sanitizers report on fd 2 directly, so they stay visible.
  if (std::freopen("/dev/null", "w", stdout) == nullptr) return 0;
  std::cerr.rdbuf(g_discard.rdbuf());
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  static const std::string path = magloc::fuzz::TempInputPath("_readings.csv");
  const char* algo = (data[0] & 1) != 0 ? "given-orientation" : "dipole";
  if (!magloc::fuzz::WriteInput(path, data + 1, size - 1)) return 0;
  CLI::App app("csv_fuzzer", "magloc");
  magloc::app::RegisterLocalize(app);
  std::vector<std::string> args = {"localize", "--in", path, "--out", "/dev/null", "--algo", algo};
  std::vector<const char*> argv = {"magloc"};
  for (const std::string& a : args) argv.push_back(a.c_str());
  try {
    app.parse(static_cast<int>(argv.size()), argv.data());
  } catch (const magloc::app::UsageError&) {
  } catch (const magloc::app::RunError&) {
  } catch (const magloc::RigError& e) {
    magloc::fuzz::Finding("csv_fuzzer", std::string("the default rig did not load: ") + e.what());
  } catch (const std::exception& e) {
    magloc::fuzz::Finding("csv_fuzzer", std::string("exception escaped: ") + e.what());
  }
  g_discard.str("");
  return 0;
}
