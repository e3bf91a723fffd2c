// `magloc wizard` (and `magloc` alone on a terminal): the terminal shell around the pure
// decision tree in wizard.h. It asks Table 3-5's questions, runs each action by executing the
// equivalent magloc subcommand (so the wizard can do nothing a script cannot), and prints
// those commands at the end so that the session can be repeated non-interactively.
#include <dirent.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/app/wizard.h"

namespace magloc::app {
namespace {

struct WizardOptions {
  std::string runs_dir = "magloc-runs";
  std::string source;  // "" = detect
  bool dry_run = false;
  bool quick = false;
  bool in_process = false;  // the levitation demo on the simulated clock, one thread
  std::string lcm_url;  // "" = each command's default
};

std::string ReadFirstLine(const std::string& path) {
  std::ifstream in(path);
  std::string s;
  std::getline(in, s);
  return s;
}

/// Looks for an Arduino Due (VID 2341, PID 003e: native USB port) in sysfs and returns its
/// serial device ("serial:/dev/ttyACM0"), or "" when none is attached.
std::string DetectBoard() {
  DIR* dir = opendir("/sys/bus/usb/devices");
  if (dir == nullptr) return "";
  std::string found;
  while (dirent* e = readdir(dir)) {
    const std::string base = std::string("/sys/bus/usb/devices/") + e->d_name;
    if (ReadFirstLine(base + "/idVendor") != "2341" || ReadFirstLine(base + "/idProduct") != "003e") {
      continue;
    }
    // The tty lives under <dev>/<dev>:1.0/tty/ttyACMn.
    DIR* sub = opendir(base.c_str());
    while (sub != nullptr && found.empty()) {
      dirent* s = readdir(sub);
      if (s == nullptr) break;
      const std::string tty_dir = base + "/" + s->d_name + "/tty";
      if (DIR* t = opendir(tty_dir.c_str())) {
        while (dirent* tt = readdir(t)) {
          if (std::strncmp(tt->d_name, "ttyACM", 6) == 0) {
            found = std::string("serial:/dev/") + tt->d_name;
            break;
          }
        }
        closedir(t);
      }
    }
    if (sub != nullptr) closedir(sub);
    if (found.empty()) found = "usb";
    break;
  }
  closedir(dir);
  return found;
}

std::string SelfExe() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) return "magloc";
  buf[n] = '\0';
  return buf;
}

std::string Quote(const std::string& s) {
  if (s.find_first_of(" \t'\"$\\") == std::string::npos && !s.empty()) return s;
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string CommandLine(const std::vector<std::string>& args) {
  std::string line = "magloc";
  for (const auto& a : args) line += " " + Quote(a);
  return line;
}

/// Runs `magloc args...` as a child process with the terminal; returns its exit status.
int RunChild(const std::vector<std::string>& args) {
  std::fflush(stdout);
  std::fflush(stderr);
  const std::string exe = SelfExe();
  const pid_t pid = fork();
  if (pid < 0) return 1;
  if (pid == 0) {
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>("magloc"));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(exe.c_str(), argv.data());
    std::fprintf(stderr, "magloc wizard: cannot run %s: %s\n", exe.c_str(), std::strerror(errno));
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 1;
}

int Run(const WizardOptions& opt) {
  using wizard::Node;
  std::cout << "magloc startup wizard (thesis Table 3-5). Answer each question; end of input "
               "(Ctrl-D) quits.\n";
  std::string source = opt.source;
  if (source.empty()) {
    source = DetectBoard();
    if (source.empty()) {
      std::cout << "No sensor board found (Arduino Due, USB 2341:003e): using the simulated "
                   "rig.\n";
      source = "sim";
    } else {
      std::cout << "Sensor board found: " << source << "\n";
    }
  }
  if (!opt.dry_run) {
    if (mkdir(opt.runs_dir.c_str(), 0755) != 0 && errno != EEXIST) {
      std::cerr << "magloc wizard: cannot create " << opt.runs_dir << ": " << std::strerror(errno)
                << "\n";
      return 1;
    }
  }
  std::cout << "Recordings and calibrations go to " << opt.runs_dir << "/\n";

  std::vector<std::string> script;
  int failures = 0;
  Node node = Node::kAskCoilTest;
  while (true) {
    if (wizard::IsPrompt(node)) {
      std::cout << wizard::Prompt(node) << " " << std::flush;
      std::string line;
      if (!std::getline(std::cin, line)) {
        std::cout << "\nEnd of input: leaving the wizard.\n";
        break;
      }
      if (!StdinIsTerminal()) std::cout << line << "\n";  // keep piped sessions readable
      const auto next = wizard::Transition(node, line);
      if (!next) {
        std::cout << wizard::Hint(node) << "\n";
        continue;
      }
      node = *next;
      continue;
    }
    std::cout << "[" << static_cast<int>(node) << "] " << wizard::Describe(node) << "\n";
    const auto commands = wizard::Commands(node, opt.runs_dir, source, opt.quick);
    bool left = false;
    for (std::size_t k = 0; k < commands.size() && !left; ++k) {
      std::vector<std::string> cmd = commands[k];
      if (const std::string todo = wizard::OperatorStepBefore(node, source, k); !todo.empty()) {
        script.push_back("# " + todo);
        std::cout << "  " << todo << "\n";
        if (!opt.dry_run) {
          std::cout << "  Press Enter when done. " << std::flush;
          std::string line;
          if (!std::getline(std::cin, line)) {
            std::cout << "\nEnd of input: leaving the wizard.\n";
            left = true;
            break;
          }
        }
      }
      const bool live_coil_test =
          cmd[0] == "coil-test" && std::find(cmd.begin(), cmd.end(), "--run") != cmd.end();
      if (!opt.lcm_url.empty() && (cmd[0] == "demo" || cmd[0] == "replay" || live_coil_test)) {
        cmd.insert(cmd.end(), {"--lcm", opt.lcm_url});
      }
      if (opt.in_process && cmd[0] == "demo") cmd.push_back("--in-process");
      const std::string line = CommandLine(cmd);
      script.push_back(line);
      std::cout << "  $ " << line << "\n";
      if (opt.dry_run) continue;
      const int rc = RunChild(cmd);
      if (rc != 0) {
        ++failures;
        std::cout << "  (that step failed with exit status " << rc << ")\n";
      }
    }
    if (left) break;
    const auto next = wizard::Transition(node, "");
    if (!next) break;
    node = *next;
  }

  if (!script.empty()) {
    std::cout << "\nThe same session without the wizard:\n";
    for (const auto& line : script) std::cout << "  " << line << "\n";
  }
  return failures == 0 ? 0 : 1;
}

}  // namespace

void RegisterWizard(CLI::App& root) {
  auto opt = std::make_shared<WizardOptions>();
  CLI::App* cmd = root.add_subcommand(
      "wizard", "The startup wizard of Table 3-5 (also: `magloc` alone on a terminal)");
  cmd->add_option("--runs-dir", opt->runs_dir, "Where recordings and calibrations go")
      ->capture_default_str();
  cmd->add_option("--source", opt->source,
                  "Sensor source: sim, serial:PATH, usb (default: detect the board, else sim)");
  cmd->add_option("--lcm", opt->lcm_url, "LCM provider URL for the runs that use the bus")
      ->check(LcmUrl());
  cmd->add_flag("--dry-run", opt->dry_run, "Ask the questions, print the commands, run nothing");
  cmd->add_flag("--quick", opt->quick, "Short runs everywhere (for rehearsals and tests)");
  cmd->add_flag("--in-process", opt->in_process,
                "Levitation demo in one thread on the simulated clock, paced to the wall clock "
                "(still recorded over the bus): a busy or slow machine slows it, never drops it");
  cmd->footer("Example:\n  magloc wizard --quick\n  printf 'n\\nn\\nn\\nn\\nn\\nn\\n' | magloc wizard --dry-run");
  cmd->callback([opt] {
    const int rc = Run(*opt);
    if (rc != 0) throw RunError("wizard: one or more steps failed (see above)");
  });
}

int RunWizard() {
  const int rc = Run(WizardOptions{});
  return rc;
}

}  // namespace magloc::app
