// File input and output at the edge of every command: bounded reads of small files, input
// checks for large ones, and atomic outputs (a temporary file in the same folder, fsync,
// rename), so that a failed run leaves an existing output untouched.
//
// Errors: FileError for a bad input or an impossible output path (the command exits 2),
// WriteError when writing itself failed, e.g. a full disk (the command exits 1). Both read
// "path: what is wrong".
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

namespace magloc::io {

/// Bad input file or unusable output path: exit status 2.
class FileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// Writing an output failed (full disk, I/O error): exit status 1.
class WriteError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Largest configuration file (rig, calibration, coil model) read into memory.
inline constexpr std::size_t kSmallFileMaxBytes = 16u << 20;

/// Checks that `path` is an existing regular file (not a directory, device, FIFO or socket).
/// Returns its size. @throws FileError "path: is a directory" etc.
std::int64_t CheckRegularFile(const std::string& path);

/// Reads a whole regular file of at most `max_bytes`. Streams, devices and directories are
/// refused, and so is a file that grows past the cap while it is read.
/// @throws FileError "path: ...".
std::string ReadSmallFile(const std::string& path, std::size_t max_bytes = kSmallFileMaxBytes);

/// True when both paths exist and name the same file (device and inode).
bool SameFile(const std::string& a, const std::string& b);

/// An output file written atomically. Write to temp_path() (or through file()); Commit()
/// flushes, fsyncs and renames it onto the target. Destroyed without Commit(), the temporary
/// is removed and the target is untouched. A target that exists and is not a regular file
/// (/dev/null, /dev/full, a FIFO) is written in place, with every write error checked.
class AtomicOutput {
 public:
  /// `what` names the output in messages (e.g. "--out"). `inputs` are the files the run reads:
  /// an output that is one of them is refused (FileError) before anything is written.
  AtomicOutput(std::string path, const std::vector<std::string>& inputs = {},
               std::string what = "");
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  /// Where to write. A library that opens files by name (lcm::LogFile) opens this path.
  const std::string& temp_path() const { return temp_; }
  /// The target path.
  const std::string& path() const { return path_; }
  /// A stdio stream on temp_path(), opened on first use ("w"). @throws WriteError.
  std::FILE* file();
  /// Writes `bytes` through file(). @throws WriteError on failure.
  void Write(const std::string& bytes);
  /// Flushes and closes file() (if open), fsyncs the temporary, renames it onto the target and
  /// fsyncs the folder. @throws WriteError (the target is then untouched).
  void Commit();
  bool committed() const { return committed_; }

 private:
  std::string path_;
  std::string temp_;
  std::string what_;
  std::FILE* file_ = nullptr;
  bool in_place_ = false;
  bool committed_ = false;
};

/// Writes `contents` to `path` atomically (see AtomicOutput).
void WriteFileAtomic(const std::string& path, const std::string& contents,
                     const std::vector<std::string>& inputs = {}, const std::string& what = "");

/// Checks, before a run starts, that `output` can be written: not a directory, its folder
/// exists, and it is none of `inputs`. @throws FileError.
void CheckOutputPath(const std::string& output, const std::vector<std::string>& inputs,
                     const std::string& what = "");

/// Throws FileError when `output` names the same file as one of `inputs`.
void RefuseOutputIsInput(const std::string& output, const std::vector<std::string>& inputs,
                         const std::string& what = "");

/// While alive, the process's stderr (fd 2) goes to /dev/null unless `pass_through`: third-party
/// libraries that print on stderr (LCM's log reader) stay out of the user's terminal.
class QuietStderr {
 public:
  explicit QuietStderr(bool pass_through = false);
  ~QuietStderr();
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  int saved_fd_ = -1;
};

/// Verbose mode (--verbose or MAGLOC_VERBOSE=1): library output is let through.
bool Verbose();
void SetVerbose(bool verbose);

}  // namespace magloc::io
