#include "cli_suggest.h"

#include <algorithm>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>

namespace magloc::app {

int EditDistance(const std::string& a, const std::string& b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<int>> d(n + 1, std::vector<int>(m + 1, 0));
  for (std::size_t i = 0; i <= n; ++i) d[i][0] = static_cast<int>(i);
  for (std::size_t j = 0; j <= m; ++j) d[0][j] = static_cast<int>(j);
  for (std::size_t i = 1; i <= n; ++i) {
    for (std::size_t j = 1; j <= m; ++j) {
      const int cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[n][m];
}

std::string NearestName(const std::string& word, const std::vector<std::string>& names) {
  std::string best;
  int best_d = 0;
  for (const std::string& n : names) {
    const int dist = EditDistance(word, n);
    if (best.empty() || dist < best_d) {
      best = n;
      best_d = dist;
    }
  }
  const int limit = std::max(2, static_cast<int>(word.size()) / 3);
  return !best.empty() && best_d <= limit ? best : std::string();
}

namespace {

/// The path of subcommand names from the root ("sim localize"; "magloc" for the root).
std::string PathOf(const CLI::App* app) {
  std::vector<std::string> names;
  for (const CLI::App* a = app; a != nullptr && a->get_parent() != nullptr; a = a->get_parent()) {
    names.push_back(a->get_name());
  }
  if (names.empty()) return "magloc";
  std::reverse(names.begin(), names.end());
  return fmt::format("{}", fmt::join(names, " "));
}

/// The option of `app` or of the apps above it (options fall through to parents) named `flag`.
const CLI::Option* FindOption(const CLI::App* app, const std::string& flag) {
  for (const CLI::App* a = app; a != nullptr; a = a->get_parent()) {
    for (const CLI::Option* o : a->get_options()) {
      if (o->check_name(flag)) return o;
    }
    if (!a->get_fallthrough()) break;
  }
  return nullptr;
}

std::vector<std::string> FlagNames(const CLI::App* app) {
  std::vector<std::string> names;
  for (const CLI::App* a = app; a != nullptr; a = a->get_parent()) {
    for (const CLI::Option* o : a->get_options()) {
      for (const std::string& l : o->get_lnames()) names.push_back("--" + l);
    }
    if (!a->get_fallthrough()) break;
  }
  return names;
}

std::vector<std::string> SubcommandNames(const CLI::App* app) {
  std::vector<std::string> names;
  for (const CLI::App* s : app->get_subcommands([](const CLI::App*) { return true; })) {
    if (!s->get_name().empty()) names.push_back(s->get_name());
  }
  return names;
}

std::string DidYouMean(const std::string& nearest) {
  return nearest.empty() ? std::string() : fmt::format(" (did you mean {}?)", nearest);
}

}  // namespace

std::string DiagnoseCommandLine(const CLI::App& root, const std::vector<std::string>& args) {
  const CLI::App* app = &root;
  bool positional_seen = false;  // after a positional, words are values, not subcommands
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--") break;
    if (a.size() > 2 && a.rfind("--", 0) == 0) {
      const std::string flag = a.substr(0, a.find('='));
      const CLI::Option* o = FindOption(app, flag);
      if (o == nullptr) {
        return fmt::format("{}: unknown flag {}{}", PathOf(app), flag,
                           DidYouMean(NearestName(flag, FlagNames(app))));
      }
      // Its value is the next word (unless given with '=' or the option takes none).
      if (a.find('=') == std::string::npos && o->get_expected_min() > 0) ++i;
      continue;
    }
    if (a.size() > 1 && a[0] == '-') continue;  // short flags: CLI11's own message
    const std::vector<std::string> subs = SubcommandNames(app);
    if (!positional_seen && !subs.empty()) {
      const CLI::App* next = nullptr;
      for (const CLI::App* s : app->get_subcommands([](const CLI::App*) { return true; })) {
        if (s->check_name(a)) next = s;
      }
      if (next != nullptr) {
        app = next;
        continue;
      }
      if (app->get_require_subcommand_min() > 0 || app->get_options().empty() || app == &root) {
        std::string list;
        for (const std::string& s : subs) list += (list.empty() ? "" : ", ") + s;
        const std::string near = NearestName(a, subs);
        return fmt::format("{}: unknown subcommand '{}'{}", PathOf(app), a,
                           near.empty() ? fmt::format(" (one of: {})", list)
                                        : fmt::format(" (did you mean '{}'?)", near));
      }
    }
    positional_seen = true;
  }
  return {};
}

}  // namespace magloc::app
