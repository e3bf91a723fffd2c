// magloc sim study: the grid of levitation cells, its shards and their merge.
#include <cstdint>
#include <iostream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/core/io.h"
#include "magloc/sim/study.h"

namespace magloc::app {

using nlohmann::json;

namespace {

/// A study cell's levitation options: the grid's settings and the cell's axes.
LevitationOptions StudyCellOptions(const sim::StudyGrid& g, const sim::StudyCell& cell) {
  LevitationOptions c;
  c.localizer = g.localizer;
  c.alongside = "none";
  c.lockstep = true;
  c.duration_s = g.duration_s;
  c.path = g.path;
  c.alt_period_ms = g.alt_period_ms;
  c.alt_window_ms = g.alt_window_ms;
  c.alt_settle_ms = g.alt_settle_ms;
  c.sensor = cell.sensor;
  c.coil_model_error = cell.error;
  c.coil_model = cell.coil_model;
  c.alternation = cell.alternation;
  c.allocation_rows = cell.allocation_rows;
  c.field_along_axis_mT =
      cell.allocation_rows == 6 ? g.field_along_axis_mT : std::numeric_limits<double>::quiet_NaN();
  c.estimator = cell.estimator;
  c.height_mm = cell.height_mm;
  return c;
}

/// One study cell: its levitation options (the grid's settings + the cell's axes), run
/// lockstep on magnetic localization alone, scored from the start (a fall takes ~30 ms).
json RunStudyCell(const Rig& rig, const sim::StudyGrid& g, const sim::StudyCell& cell) {
  const LevitationOptions c = StudyCellOptions(g, cell);
  LevitationSimConfig cfg = ConfigFromOptions(rig, c, g.seed);
  cfg.score_after_s = 0.0;
  const auto gain = CoilModelFromOptions(rig, c, &cfg, /*quiet=*/true);
  const LevitationResult r = RunSimulated(
      rig, cfg, MakeLocalizerFactory(cfg.coil_model_uncertainty, gain), Scheduler::kLockstep);
  return ResultJson(cfg, r);
}

void PrintStudy(const json& doc, bool as_json) {
  if (as_json) {
    std::cout << doc.dump(2) << "\n";
    return;
  }
  fmt::print("magnetic localization alone ({}), path {}, {:g} s per cell, seed {}{}\n",
             doc.value("localizer", ""), doc.value("path", ""), doc.value("duration_s", 0.0),
             doc.value("seed", std::uint64_t{0}),
             doc.contains("shard")
                 ? fmt::format(", shard {}/{} ({} cells)", doc["shard"].value("index", 0),
                               doc["shard"].value("count", 1), doc["cells"].size())
                 : std::string());
  for (const auto& l : sim::StudyTable(doc)) fmt::print("{}\n", l);
}

}  // namespace

void RegisterSimStudy(CLI::App& sim) {
  CLI::App* cmd = sim.add_subcommand(
      "study",
      "Grid: sensor x coil-model error x coil model x alternation x allocation rows x "
      "estimator x height, magnetic localization alone; shards and their merge");
  auto g = std::make_shared<sim::StudyGrid>();
  auto rig_path = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  auto lists = std::make_shared<sim::StudyAxisLists>();
  auto shard_text = std::make_shared<std::string>("0/1");
  auto out_path = std::make_shared<std::string>();
  auto merge_paths = std::make_shared<std::vector<std::string>>();
  AddRigOption(cmd, rig_path.get());
  AddJsonOption(cmd, json_out.get());
  std::vector<CLI::Option*> grid_flags;
  grid_flags.push_back(AddSeedOption(cmd, &g->seed));
  grid_flags.push_back(
      cmd->add_option("--localizer", g->localizer, "Magnetic localizer in the loop")
          ->check(CLI::IsMember({"maglev", "dipole", "given-orientation"})));
  grid_flags.push_back(cmd->add_option("--sensors", lists->sensors,
                                       "Sensor axis (comma list: hmc5983, future, ideal)")
                           ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--errors", lists->errors,
                                       "Coil-model-error axis (comma list: none, realistic, "
                                       "FRACTION)")
                           ->capture_default_str());
  grid_flags.push_back(
      cmd->add_option("--coil-models", lists->coil_models,
                      "Coil-model axis: physical (nominal) and/or calibrated[:FRAMES] (in-place "
                      "coil test first; comma list)")
          ->capture_default_str());
  grid_flags.push_back(
      cmd->add_option("--alternation", lists->alternation, "Alternation axis (comma list: off, on)")
          ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--allocation-rows", lists->allocation_rows,
                                       "Allocation-rows axis (comma list: 5, 6)")
                           ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--estimators", lists->estimators,
                                       "Estimator axis (comma list: alpha-beta, kalman)")
                           ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--heights-mm", lists->heights_mm,
                                       "Height axis, above the coil tops (comma list, mm)")
                           ->capture_default_str());
  grid_flags.push_back(
      AddSetpointPathOption(cmd, &g->path, {"hold", "circle", "steps"}, "hold|circle|steps")
          ->capture_default_str());
  grid_flags.push_back(cmd->add_option("--duration", g->duration_s, "Simulated seconds per cell")
                           ->check(PositiveNumber(86400.0))
                           ->capture_default_str());
  for (CLI::Option* alt :
       AddAlternationTimingOptions(cmd, &g->alt_period_ms, &g->alt_window_ms, &g->alt_settle_ms)) {
    grid_flags.push_back(alt);
  }
  grid_flags.push_back(cmd->add_option("--field-along-axis-mT", g->field_along_axis_mT,
                                       "6-row cells: field along the magnet axis (mT; default "
                                       "1.0)")
                           ->check(FiniteNumber()));
  CLI::Option* shard_opt = cmd->add_option(
      "--shard", *shard_text,
      "Run only shard I of N: the cells k with k mod N == I (e.g. 0/4); write it with --out");
  cmd->add_option("--out", *out_path,
                  "Also write the study document (JSON; a part file with --shard) here");
  cmd->add_option(
      "--merge", *merge_paths,
      "Merge part files (all N shards of one grid) and print what the unsharded run prints");
  cmd->footer(
      "Every cell: lockstep, the controller following the magnetic localizer alone (no\n"
      "Optotrak), seeded, scored from the start. A cell is stable if the magnet never left the\n"
      "10 mm / 0.5 rad envelope for the whole duration. Columns: est Hz = localizer estimates\n"
      "per simulated second; mode/s = the fastest open-loop mode of the LQR's model (Kalman\n"
      "cells); hover A = the largest hover current (limit 4 A).\n"
      "Example:\n  magloc sim study --duration 5 --json\n"
      "  for i in 0 1 2 3; do magloc sim study --shard $i/4 --out part$i.json; done\n"
      "  magloc sim study --merge part*.json");
  cmd->callback([=] {
    if (!merge_paths->empty()) {
      if (shard_opt->count() > 0) throw UsageError("--merge: not with --shard");
      for (CLI::Option* f : grid_flags) {
        if (f->count() > 0) {
          throw UsageError("--merge: the grid comes from the part files; drop " + f->get_name());
        }
      }
      std::vector<json> parts;
      for (const std::string& path : *merge_paths) {
        std::string text;
        try {
          text = io::ReadSmallFile(path, 256u << 20);
        } catch (const io::FileError& e) {
          throw UsageError(std::string("--merge: ") + e.what());
        }
        json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
        if (j.is_discarded()) throw UsageError("--merge: " + path + ": not JSON");
        parts.push_back(std::move(j));
      }
      json doc;
      try {
        doc = sim::MergeStudyParts(parts, *merge_paths);
      } catch (const sim::StudyError& e) {
        throw UsageError(e.what());
      }
      if (!out_path->empty())
        io::WriteFileAtomic(*out_path, doc.dump(2) + "\n", *merge_paths, "--out");
      PrintStudy(doc, *json_out);
      return;
    }
    try {
      sim::SetAxes(*lists, g.get());
    } catch (const sim::StudyError& e) {
      throw UsageError(e.what());
    }
    for (const auto& m : g->coil_models) {
      try {
        if (m != "physical") sim::CoilTestFrames(m, 10);
      } catch (const sim::SetupError& e) {
        throw UsageError(e.what());
      }
    }
    if (const std::string e = g->Validate(); !e.empty()) throw UsageError(e);
    sim::Shard shard;
    try {
      shard = sim::ParseShard(*shard_text);
    } catch (const sim::StudyError& e) {
      throw UsageError(e.what());
    }
    if (!out_path->empty()) io::CheckOutputPath(*out_path, {}, "--out");
    const Rig rig = LoadRigOrDefault(*rig_path);
    // Every cell's flags are checked before the first one runs (a bad one fails in seconds).
    for (const sim::StudyCell& cell : sim::CellsOfShard(sim::ExpandGrid(*g), shard)) {
      ConfigFromOptions(rig, StudyCellOptions(*g, cell), g->seed);
    }
    Progress progress("study",
                      static_cast<long>(sim::CellsOfShard(sim::ExpandGrid(*g), shard).size()));
    const json doc = sim::RunStudy(
        *g, shard,
        [&rig](const sim::StudyGrid& grid, const sim::StudyCell& cell) {
          return RunStudyCell(rig, grid, cell);
        },
        [&progress](std::size_t done, std::size_t) { progress.Update(static_cast<long>(done)); });
    progress.Finish();
    if (!out_path->empty()) io::WriteFileAtomic(*out_path, doc.dump(2) + "\n", {}, "--out");
    PrintStudy(doc, *json_out);
  });
}

}  // namespace magloc::app
