// Running processes from tests: the `magloc` binary (or any shell command) with its exit status,
// stdout and stderr; a child process kept alive for the length of a test (a virtual board, a
// recorder) and stopped with a signal; temporary folders that clean up after themselves.
// Header-only; include as "../support/magloc_cli.h". RunMagloc needs MAGLOC_BIN (the binary's
// path, a compile definition of the test target).
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace magloc::test {

/// What a command did. `status` is the exit status, or -1 when it died of a signal.
struct CliResult {
  int status = -1;
  std::string out, err;
};

inline std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

inline void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

inline bool PathExists(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0;
}

/// A fresh folder under /tmp ("/tmp/<prefix>XXXXXX"), removed with its contents when destroyed.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "magloc_test_") {
    std::string tmpl = "/tmp/" + prefix + "XXXXXX";
    if (::mkdtemp(tmpl.data()) != nullptr) path_ = tmpl;
  }
  ~TempDir() {
    if (!path_.empty()) (void)!std::system(("rm -rf '" + path_ + "'").c_str());
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  bool ok() const { return !path_.empty(); }
  const std::string& path() const { return path_; }
  /// A path inside the folder.
  std::string Path(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

/// Runs `command` with /bin/sh, standard input from /dev/null; stdout is captured, and stderr
/// too unless the command redirects it itself.
inline CliResult RunShell(const std::string& command) {
  static int counter = 0;
  const std::string err_path =
      "/tmp/magloc_test_stderr_" + std::to_string(::getpid()) + "_" + std::to_string(counter++);
  const std::string cmd = "{ " + command + " ; } 2>" + err_path + " </dev/null";
  CliResult r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int st = ::pclose(p);
  // /bin/sh reports a child killed by a signal as 128 + signal.
  r.status = WIFEXITED(st) && WEXITSTATUS(st) < 128 ? WEXITSTATUS(st) : -1;
  r.err = ReadFile(err_path);
  std::remove(err_path.c_str());
  return r;
}

#ifdef MAGLOC_BIN
/// Runs `magloc ARGS` (ARGS as a shell would split them).
inline CliResult RunMagloc(const std::string& args) {
  return RunShell(std::string(MAGLOC_BIN) + " " + args);
}
#endif

/// Waits up to `timeout` for `path` to exist.
inline bool WaitForPath(const std::string& path,
                        std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!PathExists(path)) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

/// A child process (argv[0] is the executable's path), stderr optionally to a file and stdout to
/// /dev/null; stopped with SIGTERM (then SIGKILL after 30 s) when destroyed.
class ChildProcess {
 public:
  explicit ChildProcess(std::vector<std::string> argv, const std::string& stderr_path = "") {
    std::vector<char*> args;
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    ::posix_spawn_file_actions_init(&fa);
    ::posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    ::posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    if (!stderr_path.empty()) {
      ::posix_spawn_file_actions_addopen(&fa, 2, stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                         0644);
    }
    if (::posix_spawn(&pid_, args[0], &fa, nullptr, args.data(), environ) != 0) pid_ = 0;
    ::posix_spawn_file_actions_destroy(&fa);
  }
  ~ChildProcess() { Stop(); }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  bool ok() const { return pid_ > 0 || exited_; }
  void Signal(int sig) {
    if (pid_ > 0) ::kill(pid_, sig);
  }
  /// Waits up to `timeout` for the child to end; its exit status, or -1 (a signal, or still
  /// running: then it is killed).
  int Wait(std::chrono::milliseconds timeout = std::chrono::seconds(60)) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (pid_ > 0) {
      int st = 0;
      if (::waitpid(pid_, &st, WNOHANG) == pid_) {
        Reap(st);
        break;
      }
      if (std::chrono::steady_clock::now() >= deadline) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &st, 0);
        pid_ = 0;
        exited_ = true;
        status_ = -1;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return status_;
  }
  /// SIGTERM and wait: the exit status (0 = a clean stop), or -1.
  int Stop() {
    if (pid_ <= 0) return status_;
    ::kill(pid_, SIGTERM);
    return Wait(std::chrono::seconds(30));
  }

 private:
  void Reap(int st) {
    status_ = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    pid_ = 0;
    exited_ = true;
  }
  pid_t pid_ = 0;
  bool exited_ = false;
  int status_ = -1;
};

}  // namespace magloc::test
