#include "magloc/localize/readings_csv.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <utility>

#include <fmt/format.h>

#include "magloc/core/quote.h"
#include "magloc/core/units.h"

namespace magloc::localize {

namespace {
bool Blank(const std::string& line) { return line.find_first_not_of(" \t\r") == std::string::npos; }
}  // namespace

std::vector<std::string> ReadingsCsvReader::SplitLine(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream ss(line);
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  for (std::string& c : out) {
    const auto b = c.find_first_not_of(" \t\r");
    const auto e = c.find_last_not_of(" \t\r");
    c = b == std::string::npos ? std::string() : c.substr(b, e - b + 1);
  }
  return out;
}

bool ReadingsCsvReader::ParseNumber(const std::string& cell, double* value) {
  if (cell.empty()) return false;
  char* end = nullptr;
  *value = std::strtod(cell.c_str(), &end);
  return end == cell.c_str() + cell.size() && std::isfinite(*value);
}

ReadingsCsvReader::ReadingsCsvReader(std::istream& in, std::string name, int num_sensors,
                                     int num_coils)
    : in_(in), name_(std::move(name)), num_sensors_(num_sensors), num_coils_(num_coils) {
  std::string line;
  std::vector<std::string> first;
  while (std::getline(in_, line)) {
    ++line_no_;
    if (Blank(line)) continue;
    first = SplitLine(line);
    break;
  }
  if (first.empty()) throw CsvError(name_ + ": no readings (the file is empty)");
  const int ns = num_sensors_, nc = num_coils_;
  double probe;
  if (ParseNumber(first[0], &probe)) {
    // No header: t, b..., [i...], [gx gy gz].
    first_ = first;
    first_pending_ = true;
    first_line_ = line_no_;
    int k = 0;
    col_["t"] = k++;
    for (int s = 0; s < ns; ++s) {
      for (const char* a : {"x", "y", "z"}) col_[fmt::format("b{}{}", s, a)] = k++;
    }
    const int rest = static_cast<int>(first.size()) - k;
    if (rest == nc || rest == nc + 3) {
      for (int i = 0; i < nc; ++i) col_[fmt::format("i{}", i)] = k++;
    }
    if (static_cast<int>(first.size()) - k == 3) {
      for (const char* g : {"gx", "gy", "gz"}) col_[g] = k++;
    }
  } else {
    for (std::size_t k = 0; k < first.size(); ++k) col_[first[k]] = static_cast<int>(k);
  }
  if (!col_.count("t")) throw CsvError(fmt::format("{}: no column 't'", name_));
  t_col_ = col_["t"];
  for (int s = 0; s < ns; ++s) {
    for (const char* a : {"x", "y", "z"}) {
      const std::string c = fmt::format("b{}{}", s, a);
      if (!col_.count(c)) {
        throw CsvError(fmt::format("{}: no column '{}' (rig has {} sensors)", name_, c, ns));
      }
      field_cols_.push_back(col_[c]);
    }
  }
  have_currents_ = col_.count("i0") > 0;
  if (have_currents_) {
    for (int i = 0; i < nc; ++i) {
      const std::string c = fmt::format("i{}", i);
      if (!col_.count(c)) {
        throw CsvError(fmt::format("{}: no column '{}' (rig has {} coils)", name_, c, nc));
      }
      current_cols_.push_back(col_[c]);
    }
  }
  have_given_ = col_.count("gx") && col_.count("gy") && col_.count("gz");
  if (have_given_) given_cols_ = {col_["gx"], col_["gy"], col_["gz"]};
  int m = 0;
  for (const auto& kv : col_) m = std::max(m, kv.second);
  needed_ = static_cast<std::size_t>(m) + 1;
}

bool ReadingsCsvReader::Parse(const std::vector<std::string>& cells, long line, ReadingsRow* row,
                              std::string* why) const {
  if (cells.size() < needed_) {
    *why = fmt::format("{} columns, need {}", cells.size(), needed_);
    return false;
  }
  double t;
  const std::string& t_cell = cells[static_cast<std::size_t>(t_col_)];
  if (!ParseNumber(t_cell, &t) || std::abs(t) > 1e12) {
    *why = "bad t (a finite time in seconds, |t| <= 1e12)";
    return false;
  }
  row->line = line;
  row->t_text = t_cell;
  row->frame.Reset(num_sensors_, static_cast<std::int64_t>(std::llround(t * 1e6)));
  for (std::size_t i = 0; i < field_cols_.size(); ++i) {
    const std::string& c = cells[static_cast<std::size_t>(field_cols_[i])];
    double v;
    if (c.empty()) {
      row->frame.valid[i] = false;
    } else if (ParseNumber(c, &v)) {
      row->frame.field_T[static_cast<Eigen::Index>(i)] = v * kTeslaPerGauss;
    } else {
      static const char* const kAxis[] = {"x", "y", "z"};
      *why = fmt::format("column b{}{}: {} is not a number", i / 3, kAxis[i % 3], Quoted(c));
      return false;
    }
  }
  row->currents_A.resize(have_currents_ ? num_coils_ : 0);
  for (std::size_t i = 0; i < current_cols_.size(); ++i) {
    if (!ParseNumber(cells[static_cast<std::size_t>(current_cols_[i])],
                     &row->currents_A[static_cast<Eigen::Index>(i)])) {
      *why = fmt::format("column i{}: not a number", i);
      return false;
    }
  }
  static const char* const kGiven[] = {"gx", "gy", "gz"};
  for (std::size_t k = 0; k < given_cols_.size(); ++k) {
    if (!ParseNumber(cells[static_cast<std::size_t>(given_cols_[k])],
                     &row->given_direction[static_cast<Eigen::Index>(k)])) {
      *why = fmt::format("column {}: not a number", kGiven[k]);
      return false;
    }
  }
  return true;
}

bool ReadingsCsvReader::Next(ReadingsRow* row, const SkipFn& on_skip) {
  std::string line, why;
  while (true) {
    std::vector<std::string> cells;
    long at = 0;
    if (first_pending_) {
      cells = std::move(first_);
      first_pending_ = false;
      at = first_line_;
    } else {
      if (!std::getline(in_, line)) return false;
      at = ++line_no_;
      if (Blank(line)) continue;
      cells = SplitLine(line);
    }
    if (Parse(cells, at, row, &why)) return true;
    ++skipped_;
    if (on_skip) on_skip(at, why);
  }
}

}  // namespace magloc::localize
