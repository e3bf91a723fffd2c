// The levitation study: grid, shards, merge, table (see study.h).
#include "magloc/sim/study.h"

#include <algorithm>
#include <cmath>
#include <set>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "magloc/core/coil_model_error.h"
#include "magloc/core/validate.h"

namespace magloc::sim {

using nlohmann::json;

namespace {

template <typename T>
bool HasDuplicates(std::vector<T> v) {
  std::sort(v.begin(), v.end());
  return std::adjacent_find(v.begin(), v.end()) != v.end();
}

json NanToNull(double v) { return std::isnan(v) ? json(nullptr) : json(v); }

double NullToNan(const json& j, const char* key) {
  if (!j.contains(key) || j.at(key).is_null()) return std::numeric_limits<double>::quiet_NaN();
  if (!j.at(key).is_number()) throw StudyError(std::string("grid.") + key + ": not a number");
  return j.at(key).get<double>();
}

template <typename T>
T Get(const json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) throw StudyError(where + ": no \"" + key + "\"");
  try {
    return j.at(key).get<T>();
  } catch (const json::exception&) {
    throw StudyError(where + "." + key + ": wrong type");
  }
}

}  // namespace

std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> out;
  std::size_t a = 0;
  while (a <= text.size()) {
    const std::size_t b = text.find(',', a);
    const std::string t = text.substr(a, b == std::string::npos ? std::string::npos : b - a);
    if (!t.empty()) out.push_back(t);
    if (b == std::string::npos) break;
    a = b + 1;
  }
  return out;
}

void SetAxes(const StudyAxisLists& lists, StudyGrid* g) {
  g->sensors = SplitList(lists.sensors);
  g->errors = SplitList(lists.errors);
  g->coil_models = SplitList(lists.coil_models);
  g->alternation.clear();
  for (const auto& a : SplitList(lists.alternation)) {
    if (a != "on" && a != "off") throw StudyError("--alternation: '" + a + "' (off, on)");
    g->alternation.push_back(a == "on");
  }
  g->allocation_rows.clear();
  for (const auto& r : SplitList(lists.allocation_rows)) {
    long long v = 0;
    std::string why;
    if (!validate::ParseInteger(r, 5, 6, &v, &why)) {
      throw StudyError("--allocation-rows: '" + r + "': " + why);
    }
    g->allocation_rows.push_back(static_cast<int>(v));
  }
  g->estimators = SplitList(lists.estimators);
  g->heights_mm.clear();
  for (const auto& h : SplitList(lists.heights_mm)) {
    double v = 0.0;
    std::string why;
    if (!validate::ParseNumber(h, &v, &why)) throw StudyError("--heights-mm: '" + h + "': " + why);
    g->heights_mm.push_back(v);
  }
  for (const auto& e : g->errors) {
    try {
      ParseCoilModelError(e);
    } catch (const std::exception& ex) {
      throw StudyError(std::string("--errors: ") + ex.what());
    }
  }
  for (const auto& m : g->coil_models) {
    if (m != "physical" && m.rfind("calibrated", 0) != 0) {
      throw StudyError("--coil-models: '" + m + "' (physical, calibrated[:FRAMES])");
    }
  }
}

std::size_t StudyGrid::size() const {
  return sensors.size() * errors.size() * coil_models.size() * alternation.size() *
         allocation_rows.size() * estimators.size() * heights_mm.size();
}

std::string StudyGrid::Validate() const {
  if (sensors.empty()) return "--sensors: no sensor";
  if (errors.empty()) return "--errors: no coil-model error";
  if (coil_models.empty()) return "--coil-models: no coil model";
  if (alternation.empty()) return "--alternation: neither off nor on";
  if (allocation_rows.empty()) return "--allocation-rows: no allocation rows";
  if (estimators.empty()) return "--estimators: no estimator";
  if (heights_mm.empty()) return "--heights-mm: no height";
  for (const auto& s : sensors) {
    if (s != "hmc5983" && s != "future" && s != "ideal") {
      return "--sensors: unknown sensor '" + s + "' (hmc5983, future, ideal)";
    }
  }
  for (int r : allocation_rows) {
    if (r != 5 && r != 6) return fmt::format("--allocation-rows: {} (5 or 6)", r);
  }
  for (const auto& e : estimators) {
    if (e != "kalman" && e != "alpha-beta") {
      return "--estimators: unknown estimator '" + e + "' (kalman, alpha-beta)";
    }
  }
  for (double h : heights_mm) {
    if (!(h >= 15.0 && h <= 70.0)) return fmt::format("--heights-mm: {} is outside 15-70 mm", h);
  }
  if (HasDuplicates(sensors)) return "--sensors: a value twice";
  if (HasDuplicates(errors)) return "--errors: a value twice";
  if (HasDuplicates(coil_models)) return "--coil-models: a value twice";
  if (HasDuplicates(alternation)) return "--alternation: a value twice";
  if (HasDuplicates(allocation_rows)) return "--allocation-rows: a value twice";
  if (HasDuplicates(estimators)) return "--estimators: a value twice";
  if (HasDuplicates(heights_mm)) return "--heights-mm: a value twice";
  if (!(duration_s > 0.0) || !std::isfinite(duration_s)) return "--duration: must be positive";
  if (localizer.empty()) return "--localizer: empty";
  if (path.empty()) return "--path: empty";
  if (!std::isnan(field_along_axis_mT) &&
      std::find(allocation_rows.begin(), allocation_rows.end(), 6) == allocation_rows.end()) {
    return "--field-along-axis-mT: no 6-row cell in the grid";
  }
  return "";
}

json StudyGrid::ToJson() const {
  json alt = json::array();
  for (bool a : alternation) alt.push_back(a ? "on" : "off");
  return json{{"sensors", sensors},
              {"errors", errors},
              {"coil_models", coil_models},
              {"alternation", alt},
              {"allocation_rows", allocation_rows},
              {"estimators", estimators},
              {"heights_mm", heights_mm},
              {"localizer", localizer},
              {"path", path},
              {"duration_s", duration_s},
              {"seed", seed},
              {"alt_period_ms", NanToNull(alt_period_ms)},
              {"alt_window_ms", NanToNull(alt_window_ms)},
              {"alt_settle_ms", NanToNull(alt_settle_ms)},
              {"field_along_axis_mT", NanToNull(field_along_axis_mT)}};
}

StudyGrid StudyGrid::FromJson(const json& j) {
  const std::string w = "grid";
  StudyGrid g;
  g.sensors = Get<std::vector<std::string>>(j, "sensors", w);
  g.errors = Get<std::vector<std::string>>(j, "errors", w);
  g.coil_models = Get<std::vector<std::string>>(j, "coil_models", w);
  g.alternation.clear();
  for (const auto& a : Get<std::vector<std::string>>(j, "alternation", w)) {
    if (a != "on" && a != "off") throw StudyError("grid.alternation: '" + a + "' (on|off)");
    g.alternation.push_back(a == "on");
  }
  g.allocation_rows = Get<std::vector<int>>(j, "allocation_rows", w);
  g.estimators = Get<std::vector<std::string>>(j, "estimators", w);
  g.heights_mm = Get<std::vector<double>>(j, "heights_mm", w);
  g.localizer = Get<std::string>(j, "localizer", w);
  g.path = Get<std::string>(j, "path", w);
  g.duration_s = Get<double>(j, "duration_s", w);
  g.seed = Get<std::uint64_t>(j, "seed", w);
  g.alt_period_ms = NullToNan(j, "alt_period_ms");
  g.alt_window_ms = NullToNan(j, "alt_window_ms");
  g.alt_settle_ms = NullToNan(j, "alt_settle_ms");
  g.field_along_axis_mT = NullToNan(j, "field_along_axis_mT");
  return g;
}

json StudyCell::ToJson() const {
  return json{{"index", index},
              {"sensor", sensor},
              {"coil_model_error", error},
              {"coil_model", coil_model},
              {"alternation", alternation},
              {"allocation_rows", allocation_rows},
              {"estimator", estimator},
              {"height_mm", height_mm}};
}

bool StudyCell::operator==(const StudyCell& o) const {
  return index == o.index && sensor == o.sensor && error == o.error && coil_model == o.coil_model &&
         alternation == o.alternation && allocation_rows == o.allocation_rows &&
         estimator == o.estimator && height_mm == o.height_mm;
}

std::vector<StudyCell> ExpandGrid(const StudyGrid& g) {
  std::vector<StudyCell> cells;
  cells.reserve(g.size());
  for (const auto& sensor : g.sensors) {
    for (const auto& error : g.errors) {
      for (const auto& model : g.coil_models) {
        for (bool alt : g.alternation) {
          for (int rows : g.allocation_rows) {
            for (const auto& est : g.estimators) {
              for (double h : g.heights_mm) {
                StudyCell c;
                c.index = cells.size();
                c.sensor = sensor;
                c.error = error;
                c.coil_model = model;
                c.alternation = alt;
                c.allocation_rows = rows;
                c.estimator = est;
                c.height_mm = h;
                cells.push_back(c);
              }
            }
          }
        }
      }
    }
  }
  return cells;
}

Shard ParseShard(const std::string& text) {
  const std::size_t slash = text.find('/');
  auto parse = [&](const std::string& s, long long* v) {
    if (s.empty() || s.size() > 9 ||
        !std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      return false;
    }
    *v = std::stoll(s);
    return true;
  };
  long long i = 0, n = 0;
  if (slash == std::string::npos || !parse(text.substr(0, slash), &i) ||
      !parse(text.substr(slash + 1), &n)) {
    throw StudyError("--shard: expected I/N (e.g. 0/4), got '" + text + "'");
  }
  if (n < 1) throw StudyError("--shard: N must be at least 1");
  if (i >= n) throw StudyError(fmt::format("--shard: I must be 0..{} for N = {}", n - 1, n));
  return Shard{static_cast<int>(i), static_cast<int>(n)};
}

std::vector<StudyCell> CellsOfShard(const std::vector<StudyCell>& cells, const Shard& shard) {
  std::vector<StudyCell> out;
  for (const StudyCell& c : cells) {
    if (shard.Contains(c.index)) out.push_back(c);
  }
  return out;
}

namespace {

json Document(const StudyGrid& grid, json cells) {
  return json{{"grid", grid.ToJson()}, {"duration_s", grid.duration_s},
              {"seed", grid.seed},     {"localizer", grid.localizer},
              {"path", grid.path},     {"cells", std::move(cells)}};
}

}  // namespace

json RunStudy(const StudyGrid& grid, const Shard& shard, const CellRunner& run,
              const StudyProgress& progress) {
  if (const std::string e = grid.Validate(); !e.empty()) throw StudyError(e);
  if (!(shard.count >= 1 && shard.index >= 0 && shard.index < shard.count)) {
    throw StudyError("--shard: bad shard");
  }
  const std::vector<StudyCell> mine = CellsOfShard(ExpandGrid(grid), shard);
  json cells = json::array();
  std::size_t done = 0;
  for (const StudyCell& c : mine) {
    json r = run(grid, c);
    if (!r.is_object()) throw StudyError(fmt::format("cell {}: the run gave no result", c.index));
    r["cell"] = c.ToJson();
    r["coil_model"] = c.coil_model;
    cells.push_back(std::move(r));
    if (progress) progress(++done, mine.size());
  }
  json doc = Document(grid, std::move(cells));
  if (shard.count > 1) doc["shard"] = {{"index", shard.index}, {"count", shard.count}};
  return doc;
}

namespace {

StudyCell CellFromJson(const json& j, const std::string& where) {
  StudyCell c;
  c.index = Get<std::size_t>(j, "index", where);
  c.sensor = Get<std::string>(j, "sensor", where);
  c.error = Get<std::string>(j, "coil_model_error", where);
  c.coil_model = Get<std::string>(j, "coil_model", where);
  c.alternation = Get<bool>(j, "alternation", where);
  c.allocation_rows = Get<int>(j, "allocation_rows", where);
  c.estimator = Get<std::string>(j, "estimator", where);
  c.height_mm = Get<double>(j, "height_mm", where);
  return c;
}

}  // namespace

json MergeStudyParts(const std::vector<json>& parts, const std::vector<std::string>& names) {
  if (parts.empty()) throw StudyError("--merge: no part files");
  auto name = [&](std::size_t i) {
    return i < names.size() ? names[i] : fmt::format("part {}", i + 1);
  };
  const json grid_json = Get<json>(parts[0], "grid", name(0));
  const StudyGrid grid = StudyGrid::FromJson(grid_json);
  if (const std::string e = grid.Validate(); !e.empty()) {
    throw StudyError(name(0) + ": its grid is not valid: " + e);
  }
  const std::vector<StudyCell> expected = ExpandGrid(grid);
  // Compare grids by their normalized JSON (FromJson(ToJson()) is the identity).
  const json grid_norm = grid.ToJson();
  int count = -1;
  std::vector<std::string> shard_owner;
  std::vector<json> cells(expected.size());
  std::vector<std::string> cell_owner(expected.size());
  for (std::size_t p = 0; p < parts.size(); ++p) {
    const json& part = parts[p];
    const std::string w = name(p);
    if (!part.is_object()) throw StudyError(w + ": not a study document");
    if (StudyGrid::FromJson(Get<json>(part, "grid", w)).ToJson() != grid_norm) {
      throw StudyError(w + ": a different grid from " + name(0) + "'s");
    }
    Shard shard;
    if (part.contains("shard")) {
      shard.index = Get<int>(part["shard"], "index", w + ".shard");
      shard.count = Get<int>(part["shard"], "count", w + ".shard");
    }
    if (shard.count < 1 || shard.index < 0 || shard.index >= shard.count) {
      throw StudyError(fmt::format("{}: bad shard {}/{}", w, shard.index, shard.count));
    }
    if (count < 0) {
      count = shard.count;
      shard_owner.assign(static_cast<std::size_t>(count), "");
    } else if (shard.count != count) {
      throw StudyError(fmt::format("{}: shard {}/{}, but {} is one of {}", w, shard.index,
                                   shard.count, name(0), count));
    }
    std::string& owner = shard_owner[static_cast<std::size_t>(shard.index)];
    if (!owner.empty()) {
      throw StudyError(
          fmt::format("{}: shard {}/{} again (also {})", w, shard.index, count, owner));
    }
    owner = w;
    const json list = Get<json>(part, "cells", w);
    if (!list.is_array()) throw StudyError(w + ".cells: not a list");
    for (const json& cell : list) {
      const StudyCell c = CellFromJson(Get<json>(cell, "cell", w + ".cells[]"), w + ".cell");
      if (c.index >= expected.size()) {
        throw StudyError(
            fmt::format("{}: cell {} is beyond the grid's {} cells", w, c.index, expected.size()));
      }
      if (!(c == expected[c.index])) {
        throw StudyError(fmt::format("{}: cell {} is {}, but the grid's cell {} is {}", w, c.index,
                                     c.ToJson().dump(), c.index,
                                     expected[c.index].ToJson().dump()));
      }
      if (!shard.Contains(c.index)) {
        throw StudyError(fmt::format("{}: cell {} does not belong to shard {}/{}", w, c.index,
                                     shard.index, count));
      }
      if (!cell_owner[c.index].empty()) {
        throw StudyError(
            fmt::format("{}: cell {} twice (also in {})", w, c.index, cell_owner[c.index]));
      }
      cell_owner[c.index] = w;
      cells[c.index] = cell;
    }
  }
  std::vector<std::string> missing_shards;
  for (int s = 0; s < count; ++s) {
    if (shard_owner[static_cast<std::size_t>(s)].empty()) {
      missing_shards.push_back(fmt::format("{}/{}", s, count));
    }
  }
  if (!missing_shards.empty()) {
    throw StudyError(fmt::format("--merge: shard {} missing", fmt::join(missing_shards, ", ")));
  }
  std::vector<std::size_t> missing;
  for (std::size_t k = 0; k < expected.size(); ++k) {
    if (cell_owner[k].empty()) missing.push_back(k);
  }
  if (!missing.empty()) {
    throw StudyError(fmt::format("--merge: {} of {} cells missing (first: cell {}, shard {}/{})",
                                 missing.size(), expected.size(), missing.front(),
                                 missing.front() % static_cast<std::size_t>(count), count));
  }
  return Document(grid, json(cells));
}

namespace {

double Num(const json& j, std::initializer_list<const char*> path, double fallback) {
  const json* p = &j;
  for (const char* k : path) {
    if (!p->is_object() || !p->contains(k)) return fallback;
    p = &(*p)[k];
  }
  return p->is_number() ? p->get<double>() : fallback;
}

}  // namespace

std::vector<std::string> StudyTable(const json& study) {
  std::vector<std::string> lines;
  lines.push_back(fmt::format(
      "{:<8} {:<10} {:<15} {:<4} {:>4} {:<10} {:>5} {:<6} {:>12} {:>8} {:>5} {:>6} {:>8} "
      "{:>7} {:>7}  {}",
      "sensor", "coil error", "coil model", "alt", "rows", "estimator", "h mm", "stable",
      "tracking mm", "loc mm", "good", "sat %", "est Hz", "mode/s", "hover A", "failure"));
  const std::string loc = study.value("localizer", std::string("maglev"));
  for (const json& cell : study.at("cells")) {
    const json& c = cell.at("cell");
    const bool stable = cell.value("stable", false);
    const double sim_time = Num(cell, {"sim_time_s"}, 0.0);
    const double estimates = Num(cell, {"localization_error_mm", loc.c_str(), "estimates"}, 0.0);
    const double good = Num(cell, {"localization_error_mm", loc.c_str(), "good_fraction"}, 0.0);
    const double loc_rms = Num(cell, {"localization_error_mm", loc.c_str(), "rms"}, NAN);
    const double mode = Num(cell, {"lqr", "open_loop_max_real_per_s"}, NAN);
    const double hover = Num(cell, {"lqr", "hover_max_current_A"}, NAN);
    auto opt = [](double v, const char* f) {
      return std::isnan(v) ? std::string("-") : fmt::format(fmt::runtime(f), v);
    };
    lines.push_back(fmt::format(
        "{:<8} {:<10} {:<15} {:<4} {:>4} {:<10} {:>5.0f} {:<6} {:>12} {:>8} {:>4.0f}% {:>5.1f}% "
        "{:>8} {:>7} {:>7}  {}",
        c.value("sensor", ""), c.value("coil_model_error", ""), c.value("coil_model", ""),
        c.value("alternation", false) ? "on" : "off", c.value("allocation_rows", 0),
        c.value("estimator", ""), c.value("height_mm", 0.0), stable ? "yes" : "NO",
        stable ? fmt::format("{:.3f}", Num(cell, {"tracking_error_mm", "rms"}, NAN))
               : fmt::format("fell {:.3f}s", Num(cell, {"fell_at_s"}, NAN)),
        estimates > 0 ? opt(loc_rms, "{:.3f}") : std::string("-"), 100.0 * good,
        100.0 * Num(cell, {"saturated_axis_fraction"}, 0.0),
        sim_time > 0 ? fmt::format("{:.0f}", estimates / sim_time) : std::string("-"),
        opt(mode, "{:+.1f}"), opt(hover, "{:.2f}"), cell.value("failure", "")));
  }
  return lines;
}

}  // namespace magloc::sim
