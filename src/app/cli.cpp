#include "magloc/app/cli.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <utility>

#include <fmt/format.h>

namespace magloc::app {

CLI::Option* AddRigOption(CLI::App* cmd, std::string* rig_path) {
  return cmd->add_option("--rig", *rig_path,
                         "Rig description (YAML; default models/default_rig.yaml)");
}
CLI::Option* AddJsonOption(CLI::App* cmd, bool* json) {
  return cmd->add_flag("--json", *json, "Print machine-readable JSON on stdout");
}
CLI::Option* AddSeedOption(CLI::App* cmd, std::uint64_t* seed) {
  return cmd->add_option("--seed", *seed, "Seed of every random draw (runs are reproducible)")
      ->capture_default_str();
}
CLI::Validator LcmUrl() {
  return CLI::Validator(
      [](std::string& url) -> std::string {
        static const char* const kProviders[] = {"udpm", "mpudpm", "memq", "file", "tcpq"};
        const std::size_t colon = url.find("://");
        const std::string provider = colon == std::string::npos ? "" : url.substr(0, colon);
        for (const char* p : kProviders) {
          if (provider == p) return {};
        }
        return "'" + url.substr(0, 60) + (url.size() > 60 ? "...'" : "'") +
               " is not an LCM URL: expected udpm://GROUP:PORT?ttl=0, memq://, file://PATH, "
               "tcpq://HOST:PORT or mpudpm://";
      },
      "LCM URL", "LcmUrl");
}

CLI::Option* AddLcmOption(CLI::App* cmd, std::string* lcm_url) {
  if (lcm_url->empty()) *lcm_url = kDefaultLcmUrl;
  return cmd->add_option("--lcm", *lcm_url, "LCM provider URL (udpm://..., file://..., memq://)")
      ->capture_default_str()
      ->check(LcmUrl());
}

CLI::Option* AddSensorOption(CLI::App* cmd, std::string* sensor, const std::string& description) {
  return cmd->add_option("--sensor", *sensor, description)
      ->check(CLI::IsMember({"hmc5983", "future", "ideal"}));
}
CLI::Option* AddSetpointPathOption(CLI::App* cmd, std::string* path,
                                   const std::vector<std::string>& allowed,
                                   const std::string& description) {
  return cmd->add_option("--path", *path, description)->check(CLI::IsMember(allowed));
}
CLI::Option* AddHeightOption(CLI::App* cmd, double* height_mm, const std::string& description) {
  return cmd->add_option("--height-mm", *height_mm, description)->check(NumberInRange(15.0, 70.0));
}
CLI::Option* AddCoilModelErrorOption(CLI::App* cmd, std::string* error,
                                     const std::string& description, const std::string& name) {
  return cmd->add_option(name, *error, description);
}
std::vector<CLI::Option*> AddAlternationTimingOptions(CLI::App* cmd, double* period_ms,
                                                      double* window_ms, double* settle_ms) {
  return {cmd->add_option("--alt-period-ms", *period_ms,
                          "Alternation period (ms; default: the coils drive >= 55 % of it, at "
                          "least 20 ms, a whole number of control cycles)")
              ->check(PositiveNumber(1e4)),
          cmd->add_option("--alt-window-ms", *window_ms,
                          "Alternation quiet window (ms; default settle + the sensor's "
                          "conversion window, HMC5983 6 ms, future 1 ms)")
              ->check(NonNegativeNumber(1e4)),
          cmd->add_option("--alt-settle-ms", *settle_ms,
                          "Settling before sampling (ms; default: latency + the amplifier's slew "
                          "to zero + the decay of the coil field below one sensor LSB)")
              ->check(NonNegativeNumber(1e4))};
}

namespace {

CLI::Validator NumberCheck(std::function<std::string(double)> check, const std::string& desc) {
  return CLI::Validator(
      [check = std::move(check)](std::string& text) -> std::string {
        double v = 0.0;
        std::string why;
        if (!validate::ParseNumber(text, &v, &why)) return why;
        return check(v);
      },
      desc);
}

}  // namespace

CLI::Validator FiniteNumber() {
  return NumberCheck([](double v) { return validate::CheckFinite(v); }, "NUMBER");
}
CLI::Validator PositiveNumber(double max) {
  return NumberCheck([max](double v) { return validate::CheckPositive(v, max); }, "POSITIVE");
}
CLI::Validator NonNegativeNumber(double max) {
  return NumberCheck([max](double v) { return validate::CheckNonNegative(v, max); },
                     "NONNEGATIVE");
}
CLI::Validator NumberInRange(double lo, double hi) {
  return NumberCheck([lo, hi](double v) { return validate::CheckRange(v, lo, hi); },
                     "NUMBER in " + validate::Format(lo) + ".." + validate::Format(hi));
}
CLI::Validator WholeNumber(long long lo, long long hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) -> std::string {
        long long v = 0;
        std::string why;
        if (!validate::ParseInteger(text, lo, hi, &v, &why)) return why;
        text = std::to_string(v);
        return "";
      },
      "INT in " + std::to_string(lo) + ".." + std::to_string(hi));
}

std::string ResolveModelPath(const std::string& path) {
  if (path.empty() || path.front() == '/' || ::access(path.c_str(), F_OK) == 0) return path;
  // A relative path that is not here: the shipped models' folder, as for the default rig, with
  // or without its "models/" prefix (`--rig models/default_rig.yaml` from any folder).
  const std::string models = ModelsDir();
  const std::string prefix = "models/";
  const std::string inside = path.rfind(prefix, 0) == 0 ? path.substr(prefix.size()) : path;
  for (const std::string& candidate :
       {fmt::format("{}/{}", models, inside), fmt::format("{}/{}", models, path)}) {
    if (::access(candidate.c_str(), F_OK) == 0) return candidate;
  }
  return path;
}

Rig LoadRigOrDefault(const std::string& path) {
  return LoadRig(path.empty() ? DefaultRigPath() : ResolveModelPath(path));
}

bool StdoutIsTerminal() { return isatty(STDOUT_FILENO) == 1; }
bool StdinIsTerminal() { return isatty(STDIN_FILENO) == 1; }

Progress::Progress(std::string label, long total)
    : label_(std::move(label)), total_(total > 0 ? total : 1), enabled_(isatty(STDERR_FILENO) == 1) {}

Progress::~Progress() { Finish(); }

void Progress::Update(long done) {
  if (!enabled_ || finished_) return;
  const long percent = std::min(100L, 100 * done / total_);
  if (percent == last_percent_) return;
  last_percent_ = percent;
  const int width = 30;
  const int filled = static_cast<int>(percent * width / 100);
  std::fprintf(stderr, "\r%s [%.*s%*s] %3ld%%", label_.c_str(), filled,
               "##############################", width - filled, "", percent);
  std::fflush(stderr);
}

void Progress::Finish() {
  if (!enabled_ || finished_) return;
  finished_ = true;
  if (last_percent_ >= 0) std::fprintf(stderr, "\n");
}

std::vector<double> ParseNumberList(const std::string& text, std::size_t n,
                                    const std::string& flag) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    while (used < item.size() && std::isspace(static_cast<unsigned char>(item[used]))) ++used;
    if (used == 0 || used != item.size() || !std::isfinite(v)) {
      throw UsageError(fmt::format("{}: '{}' is not a number (expected {} comma-separated numbers)",
                                   flag, item, n));
    }
    out.push_back(v);
  }
  if (out.size() != n) {
    throw UsageError(flag + ": expected " + std::to_string(n) + " comma-separated numbers, got " +
                     std::to_string(out.size()) + " in '" + text + "'");
  }
  return out;
}

}  // namespace magloc::app
