// The study's grid, shard partition and merge (sim/study.h), with a stand-in cell runner: no
// levitation is run here (the CLI test runs a tiny real grid).
#include "magloc/sim/study.h"

#include <cmath>
#include <set>
#include <tuple>

#include <gtest/gtest.h>

namespace magloc::sim {
namespace {

using nlohmann::json;

StudyGrid SmallGrid() {
  StudyGrid g;
  g.sensors = {"hmc5983", "future"};
  g.errors = {"none", "realistic", "0.001"};
  g.coil_models = {"physical"};
  g.alternation = {false, true};
  g.allocation_rows = {5, 6};
  g.estimators = {"kalman"};
  g.heights_mm = {20.0, 40.0};
  return g;
}

/// A deterministic stand-in for a levitation run: its figures are a function of the cell.
json FakeRun(const StudyGrid&, const StudyCell& c) {
  const bool stable = c.sensor == "future" && c.allocation_rows == 6;
  return json{{"stable", stable},
              {"failure", stable ? "" : "tilted"},
              {"fell_at_s", stable ? -1.0 : 0.01 * static_cast<double>(c.index + 1)},
              {"sim_time_s", 5.0},
              {"tracking_error_mm", {{"rms", 0.1 + 0.001 * static_cast<double>(c.index)}}},
              {"saturated_axis_fraction", c.sensor == "hmc5983" ? 0.3 : 0.0}};
}

TEST(StudyGrid, ExpandsEveryCombinationOnceLastAxisFastest) {
  const StudyGrid g = SmallGrid();
  const auto cells = ExpandGrid(g);
  ASSERT_EQ(cells.size(), 2u * 3u * 1u * 2u * 2u * 1u * 2u);
  EXPECT_EQ(cells.size(), g.size());
  std::set<std::tuple<std::string, std::string, std::string, bool, int, std::string, double>> seen;
  for (std::size_t k = 0; k < cells.size(); ++k) {
    EXPECT_EQ(cells[k].index, k);
    const auto& c = cells[k];
    EXPECT_TRUE(seen.insert({c.sensor, c.error, c.coil_model, c.alternation, c.allocation_rows,
                             c.estimator, c.height_mm})
                    .second)
        << "cell " << k << " repeats " << c.ToJson().dump();
  }
  // Height is the fastest axis, sensor the slowest.
  EXPECT_EQ(cells[0].height_mm, 20.0);
  EXPECT_EQ(cells[1].height_mm, 40.0);
  EXPECT_EQ(cells[0].allocation_rows, cells[1].allocation_rows);
  EXPECT_EQ(cells[2].allocation_rows, 6);
  EXPECT_EQ(cells[cells.size() / 2 - 1].sensor, "hmc5983");
  EXPECT_EQ(cells[cells.size() / 2].sensor, "future");
}

TEST(StudyGrid, ValidatesItsAxes) {
  EXPECT_EQ(SmallGrid().Validate(), "");
  EXPECT_EQ(StudyGrid().Validate(), "");
  EXPECT_EQ(StudyGrid().size(), 192u);  // 2 x 3 x 2 x 2 x 2 x 2 x 2: the README study.
  StudyGrid g = SmallGrid();
  g.allocation_rows = {4};
  EXPECT_NE(g.Validate().find("--allocation-rows"), std::string::npos);
  g = SmallGrid();
  g.estimators = {"pid"};
  EXPECT_NE(g.Validate().find("--estimators"), std::string::npos);
  g = SmallGrid();
  g.heights_mm = {20.0, 20.0};
  EXPECT_NE(g.Validate().find("twice"), std::string::npos);
  g = SmallGrid();
  g.heights_mm = {90.0};
  EXPECT_NE(g.Validate().find("--heights-mm"), std::string::npos);
  g = SmallGrid();
  g.sensors.clear();
  EXPECT_NE(g.Validate().find("--sensors"), std::string::npos);
  g = SmallGrid();
  g.allocation_rows = {5};
  g.field_along_axis_mT = 1.0;
  EXPECT_NE(g.Validate().find("--field-along-axis-mT"), std::string::npos);
}

TEST(StudyGrid, AxesParseFromCommaLists) {
  EXPECT_EQ(SplitList("a,,b,"), (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(SplitList("").empty());
  StudyGrid g;
  StudyAxisLists l;
  l.sensors = "future";
  l.errors = "0.01";
  l.coil_models = "calibrated:16";
  l.alternation = "on";
  l.allocation_rows = "6,5";
  l.estimators = "kalman";
  l.heights_mm = "25.5";
  SetAxes(l, &g);
  EXPECT_EQ(g.sensors, (std::vector<std::string>{"future"}));
  EXPECT_EQ(g.coil_models, (std::vector<std::string>{"calibrated:16"}));
  EXPECT_EQ(g.alternation, (std::vector<bool>{true}));
  EXPECT_EQ(g.allocation_rows, (std::vector<int>{6, 5}));
  EXPECT_EQ(g.heights_mm, (std::vector<double>{25.5}));
  // The defaults are the default grid's axes.
  StudyGrid d;
  SetAxes(StudyAxisLists(), &d);
  EXPECT_EQ(d.ToJson(), StudyGrid().ToJson());
  const auto refused = [](StudyAxisLists bad, const std::string& flag) {
    StudyGrid x;
    try {
      SetAxes(bad, &x);
    } catch (const StudyError& e) {
      return std::string(e.what()).find(flag) == 0;
    }
    return false;
  };
  StudyAxisLists bad;
  bad.alternation = "maybe";
  EXPECT_TRUE(refused(bad, "--alternation"));
  bad = StudyAxisLists();
  bad.allocation_rows = "5.5";
  EXPECT_TRUE(refused(bad, "--allocation-rows"));
  bad = StudyAxisLists();
  bad.heights_mm = "high";
  EXPECT_TRUE(refused(bad, "--heights-mm"));
  bad = StudyAxisLists();
  bad.errors = "lots";
  EXPECT_TRUE(refused(bad, "--errors"));
  bad = StudyAxisLists();
  bad.coil_models = "empirical";
  EXPECT_TRUE(refused(bad, "--coil-models"));
}

TEST(StudyGrid, JsonRoundTripKeepsUnsetOverrides) {
  StudyGrid g = SmallGrid();
  g.alt_window_ms = 9.0;
  const json j = g.ToJson();
  EXPECT_TRUE(j["alt_period_ms"].is_null());
  const StudyGrid back = StudyGrid::FromJson(j);
  EXPECT_EQ(back.ToJson(), j);
  EXPECT_TRUE(std::isnan(back.alt_period_ms));
  EXPECT_EQ(back.alt_window_ms, 9.0);
  json bad = j;
  bad.erase("heights_mm");
  EXPECT_THROW(StudyGrid::FromJson(bad), StudyError);
}

TEST(StudyShard, ParsesIOverN) {
  const Shard s = ParseShard("2/5");
  EXPECT_EQ(s.index, 2);
  EXPECT_EQ(s.count, 5);
  for (const char* bad : {"5/5", "1/0", "-1/3", "1", "a/b", "1/3/4", "/3", "1/", ""}) {
    EXPECT_THROW(ParseShard(bad), StudyError) << bad;
  }
}

TEST(StudyShard, ShardsPartitionTheGrid) {
  const auto cells = ExpandGrid(SmallGrid());
  for (int n : {1, 2, 3, 7, 100}) {
    std::vector<int> owner(cells.size(), -1);
    std::size_t smallest = cells.size(), largest = 0;
    for (int i = 0; i < n; ++i) {
      const auto mine = CellsOfShard(cells, Shard{i, n});
      smallest = std::min(smallest, mine.size());
      largest = std::max(largest, mine.size());
      for (const auto& c : mine) {
        EXPECT_EQ(owner[c.index], -1) << "cell " << c.index << " in two shards of " << n;
        owner[c.index] = i;
        EXPECT_EQ(static_cast<int>(c.index % static_cast<std::size_t>(n)), i);
      }
    }
    for (std::size_t k = 0; k < cells.size(); ++k) EXPECT_GE(owner[k], 0) << k;
    EXPECT_LE(largest - smallest, 1u) << n;
  }
}

TEST(StudyMerge, ShardsMergeToTheUnshardedRun) {
  const StudyGrid g = SmallGrid();
  const json whole = RunStudy(g, Shard{0, 1}, FakeRun);
  EXPECT_FALSE(whole.contains("shard"));
  ASSERT_EQ(whole["cells"].size(), g.size());
  std::vector<json> parts;
  for (int i = 0; i < 3; ++i) {
    parts.push_back(RunStudy(g, Shard{i, 3}, FakeRun));
    EXPECT_EQ(parts.back()["shard"]["index"], i);
  }
  // Any order of the part files.
  std::swap(parts[0], parts[2]);
  EXPECT_EQ(MergeStudyParts(parts), whole);
  EXPECT_EQ(StudyTable(MergeStudyParts(parts)), StudyTable(whole));
  // One part of one shard is a whole run too.
  EXPECT_EQ(MergeStudyParts({whole}), whole);
}

TEST(StudyMerge, RejectsPartsThatDoNotMakeOneGrid) {
  const StudyGrid g = SmallGrid();
  std::vector<json> parts;
  for (int i = 0; i < 3; ++i) parts.push_back(RunStudy(g, Shard{i, 3}, FakeRun));
  auto fails_with = [](const std::vector<json>& p, const std::string& what) {
    try {
      MergeStudyParts(p, {"a.json", "b.json", "c.json", "d.json"});
    } catch (const StudyError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "merged, expected: " << what;
  };
  fails_with({parts[0], parts[1]}, "shard 2/3 missing");
  fails_with({parts[0], parts[1], parts[2], parts[1]}, "again");
  StudyGrid other = g;
  other.duration_s = 2.0;
  fails_with({parts[0], parts[1], RunStudy(other, Shard{2, 3}, FakeRun)}, "different grid");
  fails_with({parts[0], parts[1], RunStudy(g, Shard{1, 2}, FakeRun)}, "is one of 3");
  json dropped = parts[1];
  dropped["cells"].erase(dropped["cells"].begin());
  fails_with({parts[0], dropped, parts[2]}, "cells missing");
  json moved = parts[1];
  moved["cells"].push_back(parts[0]["cells"][0]);
  fails_with({parts[0], moved, parts[2]}, "does not belong to shard");
  json twice = parts[1];
  twice["cells"].push_back(parts[1]["cells"][0]);
  fails_with({parts[0], twice, parts[2]}, "twice");
  json relabelled = parts[1];
  relabelled["cells"][0]["cell"]["sensor"] = "ideal";
  fails_with({parts[0], relabelled, parts[2]}, "but the grid's cell");
  json beyond = parts[1];
  beyond["cells"][0]["cell"]["index"] = 10000;
  fails_with({parts[0], beyond, parts[2]}, "beyond the grid");
  fails_with({json::object(), parts[1], parts[2]}, "no \"grid\"");
  EXPECT_THROW(MergeStudyParts({}), StudyError);
}

TEST(StudyTable, OneLinePerCellWithTheVerdict) {
  const StudyGrid g = SmallGrid();
  const json whole = RunStudy(g, Shard{0, 1}, FakeRun);
  const auto lines = StudyTable(whole);
  ASSERT_EQ(lines.size(), g.size() + 1);
  for (std::size_t k = 0; k < g.size(); ++k) {
    const json& cell = whole["cells"][k];
    const std::string& line = lines[k + 1];
    if (cell["stable"].get<bool>()) {
      EXPECT_NE(line.find(" yes "), std::string::npos) << line;
    } else {
      EXPECT_NE(line.find("fell"), std::string::npos) << line;
      EXPECT_NE(line.find("tilted"), std::string::npos) << line;
    }
  }
}

TEST(StudyRun, ProgressCountsTheShardsCells) {
  const StudyGrid g = SmallGrid();
  std::size_t calls = 0, last_total = 0;
  RunStudy(g, Shard{1, 4}, FakeRun, [&](std::size_t done, std::size_t total) {
    ++calls;
    EXPECT_EQ(done, calls);
    last_total = total;
  });
  EXPECT_EQ(calls, CellsOfShard(ExpandGrid(g), Shard{1, 4}).size());
  EXPECT_EQ(last_total, calls);
}

}  // namespace
}  // namespace magloc::sim
