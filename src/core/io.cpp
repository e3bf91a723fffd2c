#include "magloc/core/io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace magloc::io {

namespace {

std::atomic<bool> g_verbose{false};

std::string Errno() { return std::strerror(errno); }

// Why a file could not be opened: "no such file" for ENOENT, else the system's words.
std::string OpenError() { return errno == ENOENT ? "no such file" : "cannot open: " + Errno(); }

std::string Label(const std::string& what, const std::string& path) {
  return what.empty() ? path : what + " " + path;
}

std::string KindOf(mode_t mode) {
  if (S_ISDIR(mode)) return "is a directory";
  if (S_ISCHR(mode) || S_ISBLK(mode)) return "is a device, not a file";
  if (S_ISFIFO(mode)) return "is a pipe or stream, not a file";
  if (S_ISSOCK(mode)) return "is a socket, not a file";
  return "is not a regular file";
}

std::string Folder(const std::string& path) {
  const auto slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

// A path is handed to the system as a C string, which ends at the first NUL: "a.yaml\0x" would
// open a.yaml. Such a path (from a binding or a file of names; argv cannot hold one) is
// refused, with the NUL shown as \0.
void RefuseNul(const std::string& path, const std::string& what) {
  if (path.find('\0') == std::string::npos) return;
  std::string shown;
  for (const char c : path.substr(0, 200))
    shown += c == '\0' ? std::string("\\0") : std::string(1, c);
  if (path.size() > 200) shown += "...";
  throw FileError(Label(what, shown) + ": a file name cannot contain a NUL byte");
}

}  // namespace

bool Verbose() { return g_verbose.load(); }
void SetVerbose(bool verbose) { g_verbose.store(verbose); }

std::int64_t CheckRegularFile(const std::string& path) {
  struct stat st {};
  if (path.empty()) throw FileError("(empty path): no file given");
  RefuseNul(path, "");
  if (::stat(path.c_str(), &st) != 0) throw FileError(path + ": " + OpenError());
  if (!S_ISREG(st.st_mode)) throw FileError(path + ": " + KindOf(st.st_mode));
  return static_cast<std::int64_t>(st.st_size);
}

std::string ReadSmallFile(const std::string& path, std::size_t max_bytes) {
  if (path.empty()) throw FileError("(empty path): no file given");
  RefuseNul(path, "");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw FileError(path + ": " + OpenError());
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const std::string why = Errno();
    ::close(fd);
    throw FileError(path + ": cannot open: " + why);
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw FileError(path + ": " + KindOf(st.st_mode));
  }
  if (static_cast<std::uint64_t>(st.st_size) > max_bytes) {
    ::close(fd);
    throw FileError(path + ": " + std::to_string(st.st_size) + " bytes is too large (limit " +
                    std::to_string(max_bytes >> 20) + " MiB)");
  }
  std::string out;
  out.resize(static_cast<std::size_t>(st.st_size));
  std::size_t have = 0;
  char probe = 0;
  for (;;) {
    char* dst = have < out.size() ? &out[have] : &probe;
    const std::size_t want = have < out.size() ? out.size() - have : 1;
    const ssize_t n = ::read(fd, dst, want);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      std::string why = path + ": read failed: ";
      why += Errno();
      ::close(fd);
      throw FileError(why);
    }
    if (n == 0) break;
    if (have >= out.size()) {  // grew while being read
      ::close(fd);
      throw FileError(path + ": changed size while being read");
    }
    have += static_cast<std::size_t>(n);
  }
  ::close(fd);
  out.resize(have);
  return out;
}

bool SameFile(const std::string& a, const std::string& b) {
  struct stat sa {}, sb {};
  if (::stat(a.c_str(), &sa) != 0 || ::stat(b.c_str(), &sb) != 0) return false;
  return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

void RefuseOutputIsInput(const std::string& output, const std::vector<std::string>& inputs,
                         const std::string& what) {
  struct stat so {};
  if (::stat(output.c_str(), &so) != 0 || !S_ISREG(so.st_mode)) return;
  for (const std::string& in : inputs) {
    if (!in.empty() && SameFile(output, in)) {
      throw FileError(Label(what, output) + ": is also an input (" + in +
                      "); write the output to another file");
    }
  }
}

void CheckOutputPath(const std::string& output, const std::vector<std::string>& inputs,
                     const std::string& what) {
  if (output.empty()) throw FileError(Label(what, "(empty path)") + ": no output file given");
  RefuseNul(output, what);
  for (const std::string& in : inputs) RefuseNul(in, "");
  RefuseOutputIsInput(output, inputs, what);
  struct stat st {};
  if (::stat(output.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) throw FileError(Label(what, output) + ": is a directory");
    return;
  }
  const std::string folder = Folder(output);
  if (::stat(folder.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    throw FileError(Label(what, output) + ": folder " + folder + " does not exist");
  }
  if (::access(folder.c_str(), W_OK) != 0) {
    throw FileError(Label(what, output) + ": cannot write in " + folder + ": " + Errno());
  }
}

AtomicOutput::AtomicOutput(std::string path, const std::vector<std::string>& inputs,
                           std::string what)
    : path_(std::move(path)), what_(std::move(what)) {
  if (path_.empty()) throw FileError(Label(what_, "(empty path)") + ": no output file given");
  RefuseNul(path_, what_);
  RefuseOutputIsInput(path_, inputs, what_);
  struct stat st {};
  if (::stat(path_.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) {
    if (S_ISDIR(st.st_mode)) throw FileError(Label(what_, path_) + ": is a directory");
    in_place_ = true;  // /dev/null, /dev/full, a FIFO: no rename over a device
    temp_ = path_;
    return;
  }
  std::string tmpl = path_ + ".tmp-XXXXXX";
  const int fd = ::mkstemp(tmpl.data());
  if (fd < 0) {
    throw FileError(Label(what_, path_) + ": cannot create a file in " + Folder(path_) + ": " +
                    Errno());
  }
  // mkstemp creates 0600; give the output the usual mode (0666 minus the umask).
  const mode_t mask = ::umask(0);
  ::umask(mask);
  (void)::fchmod(fd, 0666 & ~mask);
  ::close(fd);
  temp_ = tmpl;
}

AtomicOutput::~AtomicOutput() {
  if (file_ != nullptr) std::fclose(file_);
  if (!committed_ && !in_place_ && !temp_.empty()) ::unlink(temp_.c_str());
}

std::FILE* AtomicOutput::file() {
  if (file_ == nullptr) {
    file_ = std::fopen(temp_.c_str(), "w");
    if (file_ == nullptr) throw WriteError(Label(what_, path_) + ": cannot open for writing: " + Errno());
  }
  return file_;
}

void AtomicOutput::Write(const std::string& bytes) {
  std::FILE* f = file();
  if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) {
    throw WriteError(Label(what_, path_) + ": write failed: " + Errno());
  }
}

void AtomicOutput::Commit() {
  if (committed_) return;
  if (file_ != nullptr) {
    std::FILE* f = file_;
    file_ = nullptr;
    const bool flushed = std::fflush(f) == 0 && std::ferror(f) == 0;
    const std::string why = flushed ? "" : Errno();
    const bool synced = flushed && (in_place_ || ::fsync(::fileno(f)) == 0);
    const std::string why_sync = synced || !flushed ? "" : Errno();
    const bool closed = std::fclose(f) == 0;
    if (!flushed) throw WriteError(Label(what_, path_) + ": write failed: " + why);
    if (!synced) throw WriteError(Label(what_, path_) + ": write failed: " + why_sync);
    if (!closed) throw WriteError(Label(what_, path_) + ": write failed: " + Errno());
  } else if (!in_place_) {
    const int fd = ::open(temp_.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 || ::fsync(fd) != 0) {
      const std::string why = Errno();
      if (fd >= 0) ::close(fd);
      throw WriteError(Label(what_, path_) + ": write failed: " + why);
    }
    ::close(fd);
  }
  if (!in_place_) {
    if (::rename(temp_.c_str(), path_.c_str()) != 0) {
      throw WriteError(Label(what_, path_) + ": cannot replace: " + Errno());
    }
    const int dir = ::open(Folder(path_).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dir >= 0) {
      (void)::fsync(dir);
      ::close(dir);
    }
  }
  committed_ = true;
}

void WriteFileAtomic(const std::string& path, const std::string& contents,
                     const std::vector<std::string>& inputs, const std::string& what) {
  AtomicOutput out(path, inputs, what);
  out.Write(contents);
  out.Commit();
}

QuietStderr::QuietStderr(bool pass_through) {
  if (pass_through) return;
  std::fflush(stderr);
  const int null_fd = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  if (null_fd < 0) return;
  saved_fd_ = ::dup(STDERR_FILENO);
  if (saved_fd_ >= 0) ::dup2(null_fd, STDERR_FILENO);
  ::close(null_fd);
}

QuietStderr::~QuietStderr() {
  if (saved_fd_ < 0) return;
  std::fflush(stderr);
  ::dup2(saved_fd_, STDERR_FILENO);
  ::close(saved_fd_);
}

}  // namespace magloc::io
