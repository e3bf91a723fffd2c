// The levitation study: a grid of closed-loop runs on magnetic localization
// alone, its cells, shards of it and the merge of the shards.
//
// A grid is seven axes (sensor x coil-model error x coil model x alternation x allocation rows
// x estimator x height) and the settings every cell shares (localizer, path, duration, seed and
// the optional alternation / 6th-row overrides). Cells are numbered in the order of the axes
// above, the last axis fastest: cell k = the k-th of that nested loop. Shard I of N runs the
// cells with k mod N == I, so every shard gets a similar mix of cheap and expensive cells.
//
// A study document (JSON) is what `magloc sim study --json` prints and what a shard's
// `--out part.json` holds:
//   {"grid": StudyGrid::ToJson(), "shard": {"index": I, "count": N} (parts only),
//    "duration_s", "seed", "localizer", "path",            (the grid's settings, as before)
//    "cells": [ {"cell": StudyCell::ToJson(), ...the run's result keys...}, ... ]}
// with the cells in index order. MergeStudyParts() checks that the parts are the N shards of one
// grid, each complete, and returns the document the unsharded run would have printed.
//
// Running a cell is the caller's (the app maps a cell to a levitation config and runs it):
// RunStudy() takes a CellRunner, so the grid, the partition and the merge are pure and tested
// without a levitation run.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace magloc::sim {

/// A study input or part file that does not make sense (exit 2 in the CLI).
class StudyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct StudyGrid {
  // Axes.
  std::vector<std::string> sensors{"hmc5983", "future"};
  std::vector<std::string> errors{"none", "0.001", "realistic"};
  std::vector<std::string> coil_models{"physical", "calibrated"};
  std::vector<bool> alternation{false, true};
  std::vector<int> allocation_rows{5, 6};
  std::vector<std::string> estimators{"alpha-beta", "kalman"};
  std::vector<double> heights_mm{20.0, 40.0};
  // Settings every cell shares.
  std::string localizer = "maglev";
  std::string path = "circle";
  double duration_s = 5.0;
  std::uint64_t seed = 1;
  /// Alternation timing overrides (ms) and the 6th row's field (mT); NaN = the defaults.
  double alt_period_ms = std::numeric_limits<double>::quiet_NaN();
  double alt_window_ms = std::numeric_limits<double>::quiet_NaN();
  double alt_settle_ms = std::numeric_limits<double>::quiet_NaN();
  double field_along_axis_mT = std::numeric_limits<double>::quiet_NaN();

  /// Number of cells (the product of the axis sizes).
  std::size_t size() const;
  /// "" if valid, else "--flag: what is wrong" (empty axis, duplicate value, unknown sensor or
  /// estimator, rows other than 5 / 6, a height outside 15-70 mm, duration <= 0).
  std::string Validate() const;
  /// Every field; NaN overrides as null. FromJson(ToJson()) == *this.
  nlohmann::json ToJson() const;
  /// @throws StudyError naming the missing or malformed key.
  static StudyGrid FromJson(const nlohmann::json& j);
};

struct StudyCell {
  std::size_t index = 0;
  std::string sensor, error, coil_model;
  bool alternation = false;
  int allocation_rows = 5;
  std::string estimator;
  double height_mm = 40.0;
  nlohmann::json ToJson() const;
  bool operator==(const StudyCell& o) const;
};

/// The seven axes as `magloc sim study` takes them: comma lists ("hmc5983,future", "5,6").
struct StudyAxisLists {
  std::string sensors = "hmc5983,future";
  std::string errors = "none,0.001,realistic";
  std::string coil_models = "physical,calibrated";
  std::string alternation = "off,on";
  std::string allocation_rows = "5,6";
  std::string estimators = "alpha-beta,kalman";
  std::string heights_mm = "20,40";
};
/// The non-empty items of a comma list.
std::vector<std::string> SplitList(const std::string& text);
/// Sets the axes of `grid` from `lists` (the settings are left alone; Validate() checks the
/// rest). @throws StudyError "--flag: ..." for an entry that does not parse (alternation other
/// than off/on, rows other than a whole 5 or 6, a height that is not a number, a coil-model
/// error ParseCoilModelError refuses, a coil model other than physical or calibrated[...]).
void SetAxes(const StudyAxisLists& lists, StudyGrid* grid);

/// The grid's cells in index order (see the header comment).
std::vector<StudyCell> ExpandGrid(const StudyGrid& grid);

struct Shard {
  int index = 0;
  int count = 1;
  bool Contains(std::size_t cell_index) const {
    return static_cast<int>(cell_index % static_cast<std::size_t>(count)) == index;
  }
};
/// "I/N", 0 <= I < N, N >= 1. @throws StudyError "--shard: ...".
Shard ParseShard(const std::string& text);
/// The cells of `shard` (cell k with k mod N == I), in index order.
std::vector<StudyCell> CellsOfShard(const std::vector<StudyCell>& cells, const Shard& shard);

/// Runs one cell and returns its result (the app's run JSON: "stable", "failure",
/// "fell_at_s", "tracking_error_mm", "localization_error_mm", "saturated_axis_fraction", ...).
using CellRunner = std::function<nlohmann::json(const StudyGrid&, const StudyCell&)>;
/// Called after each cell: (cells done, cells in this shard).
using StudyProgress = std::function<void(std::size_t, std::size_t)>;

/// Runs the cells of `shard` (all of them for 0/1) and returns the study document; with
/// shard.count > 1 it carries "shard" (a part).
nlohmann::json RunStudy(const StudyGrid& grid, const Shard& shard, const CellRunner& run,
                        const StudyProgress& progress = nullptr);

/// Checks that `parts` are the shards 0..N-1 of one grid (same grid, same N, each shard once,
/// each holding exactly its cells, each cell's axes those of its index) and returns the
/// unsharded document (cells in index order, no "shard"). `names` (optional, parallel to
/// `parts`) name the parts in errors. @throws StudyError saying which part and what.
nlohmann::json MergeStudyParts(const std::vector<nlohmann::json>& parts,
                               const std::vector<std::string>& names = {});

/// The study table: a header line, then one line per cell (sensor, coil error, coil model,
/// alternation, rows, estimator, height, stable, tracking or fall time, localization RMS,
/// good estimates, saturated axes, fastest open-loop mode, hover current, failure).
std::vector<std::string> StudyTable(const nlohmann::json& study);

}  // namespace magloc::sim
