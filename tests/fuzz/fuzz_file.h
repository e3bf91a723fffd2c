// Helper for fuzz targets whose code under test reads a file by name: the input is written to
// one temporary file per process (on tmpfs when there is one), rewritten for every input.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace magloc::fuzz {

inline std::string TempInputPath(const char* suffix) {
  const char* dir = ::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  return std::string(dir) + "/magloc_fuzz_" + std::to_string(::getpid()) + suffix;
}

/// Writes the input to `path` (truncating); false if it could not be written.
inline bool WriteInput(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return false;
  const bool ok = std::fwrite(data, 1, size, f) == size;
  return std::fclose(f) == 0 && ok;
}

}  // namespace magloc::fuzz
