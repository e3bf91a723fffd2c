// What every file loader promises (COMMON.md: bad input -> "file: key: what is wrong"): it
// returns a usable value or throws an exception whose message starts with the file's name.
// Anything else - another exception, a crash, a sanitizer report, a leak - is a finding.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

namespace magloc::fuzz {

[[noreturn]] inline void Finding(const char* target, const std::string& what) {
  std::fprintf(stderr, "%s: finding: %s\n", target, what.c_str());
  std::abort();
}

/// Runs `load`; an exception is fine when its message starts with "<origin>:".
template <typename F>
void ExpectLoadOrCleanError(const char* target, const std::string& origin, F&& load) {
  try {
    load();
  } catch (const std::exception& e) {
    const std::string msg = e.what();
    if (msg.rfind(origin + ":", 0) != 0) {
      Finding(target, "error message does not name the file: \"" + msg + "\"");
    }
  }
}

}  // namespace magloc::fuzz
