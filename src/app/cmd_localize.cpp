// magloc sim localize | magloc localize | magloc bench localize.
#include <time.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/core/io.h"
#include "magloc/core/units.h"
#include "magloc/localize/experiment.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/localize/readings_csv.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sim_paths.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::app {

namespace {

using localize::LocalizerKind;

/// CPU time of the calling thread (s): rates per CPU second are what one free core would do,
/// also when the machine is shared.
double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

physics::CoilArrayField MakeCoils(const Rig& rig) {
  try {
    return physics::MakeCoilArray(rig, physics::CoilModelKind::kTable);
  } catch (const std::exception&) {
    return physics::MakeCoilArray(rig, physics::CoilModelKind::kExact);
  }
}

template <typename F>
auto ParseOr(F&& f, const std::string& what) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    throw UsageError(what + ": " + e.what());
  }
}

nlohmann::json StatsJson(const localize::ErrorStats& s) {
  return {{"mean", s.mean}, {"median", s.median}, {"p95", s.p95}, {"max", s.max}};
}

struct SimFlags {
  std::string algo = "maglev", sensor = "ideal", path = "trajectory", coils = "off",
              weighting = "noise", truth = "cylinder", background = "off", rig;
  std::string noise_of = "reading";
  double noise = 0.0, grid_spacing_mm = 40.0;
  int frames = 1000, cold_candidates = 3;
  bool fit_background = false, json = false;
  std::uint64_t seed = 1;
};

}  // namespace

void RegisterSimLocalize(CLI::App& sim) {
  auto flags = std::make_shared<SimFlags>();
  CLI::App* cmd = sim.add_subcommand(
      "localize", "Simulated localization experiment (Tables 4-1, 4-2, 4-5): errors vs truth");
  cmd->add_option("--algo", flags->algo, "Localizer: dipole|maglev|given-orientation")
      ->capture_default_str();
  cmd->add_option("--noise", flags->noise,
                  "Thesis percentError as a fraction: each reading *= 1 + U(-P, P)")
      ->capture_default_str();
  cmd->add_option("--noise-of", flags->noise_of,
                  "What --noise is a percentage of: reading (the whole reading, coils included) | "
                  "magnet (the magnet's field only; reproduces Table 4-2's shape)")
      ->check(CLI::IsMember({"reading", "magnet"}))
      ->capture_default_str();
  cmd->add_option("--sensor", flags->sensor,
                  "Sensor model: hmc5983 (+-8.1 G, 230 LSB/G, 2 mG, saturates) | future | ideal")
      ->capture_default_str();
  cmd->add_option("--frames", flags->frames, "Number of frames")->capture_default_str();
  cmd->add_option("--path", flags->path,
                  "random (independent poses, cold start each) | trajectory (smooth hand-like)")
      ->capture_default_str();
  cmd->add_option("--coils", flags->coils,
                  "Coil currents in the readings: off | random (+-4 A) | levitation (hold vs gravity)")
      ->capture_default_str();
  cmd->add_option("--weighting", flags->weighting, "Residual weighting: noise | none (thesis)")
      ->capture_default_str();
  cmd->add_option("--truth", flags->truth, "Magnet field truth: cylinder (exact) | dipole")
      ->capture_default_str();
  cmd->add_option("--background", flags->background,
                  "Uniform background field in the readings: off | earth ([0.2, 0, -0.45] G)")
      ->capture_default_str();
  cmd->add_flag("--fit-background", flags->fit_background,
                "Fit the background field as 3 more unknowns");
  cmd->add_option("--grid-spacing-mm", flags->grid_spacing_mm, "Cold-start grid spacing (mm)")
      ->capture_default_str();
  cmd->add_option("--cold-candidates", flags->cold_candidates,
                  "Cold start: LM from up to this many best grid points (1..8)")
      ->capture_default_str();
  AddRigOption(cmd, &flags->rig);
  AddSeedOption(cmd, &flags->seed);
  AddJsonOption(cmd, &flags->json);
  cmd->footer(
      "Example:\n  magloc sim localize --algo dipole --noise 0.05 --weighting none --frames 10000\n"
      "  magloc sim localize --path random --frames 10000 --json\n"
      "  magloc sim localize --coils levitation --sensor future");
  cmd->callback([flags] {
    const SimFlags& f = *flags;
    const Rig rig = LoadRigOrDefault(f.rig);
    localize::ExperimentConfig config;
    config.localizer.kind = ParseOr([&] { return localize::LocalizerKindByName(f.algo); }, "--algo");
    config.localizer.weighting =
        ParseOr([&] { return localize::WeightingByName(f.weighting); }, "--weighting");
    config.path = ParseOr([&] { return localize::PathKindByName(f.path); }, "--path");
    config.coils = ParseOr([&] { return localize::CoilPatternByName(f.coils); }, "--coils");
    config.array.truth = ParseOr([&] { return sensors::TruthModelByName(f.truth); }, "--truth");
    config.array.spec = ParseOr([&] { return sensors::SensorSpecByName(f.sensor); }, "--sensor");
    if (!(f.noise >= 0.0 && f.noise < 1.0)) throw UsageError("--noise: a fraction in [0, 1)");
    if (f.frames < 1) throw UsageError("--frames: at least 1");
    if (f.background == "earth") {
      config.array.noise.background_T = sensors::EarthField_T();
    } else if (f.background != "off") {
      throw UsageError("--background: off | earth");
    }
    config.array.noise.percent = f.noise;
    config.array.noise.percent_of_magnet_only = f.noise_of == "magnet";
    config.localizer.sensor = config.array.spec;
    config.localizer.noise.percent = f.noise;
    config.localizer.fit_background = f.fit_background;
    config.localizer.grid_spacing_m = f.grid_spacing_mm * kMPerMm;
    config.localizer.cold_candidates = f.cold_candidates;
    if (!(f.grid_spacing_mm >= 2.0) || f.cold_candidates < 1 || f.cold_candidates > 8) {
      throw UsageError("--grid-spacing-mm >= 2 and 1 <= --cold-candidates <= 8");
    }
    config.frames = f.frames;
    config.seed = f.seed;
    const bool need_coils =
        config.coils != localize::CoilPattern::kOff || config.localizer.kind == LocalizerKind::kMaglev;
    std::unique_ptr<physics::CoilArrayField> coils;
    Eigen::MatrixXd G;
    if (need_coils) {
      coils = std::make_unique<physics::CoilArrayField>(MakeCoils(rig));
      G = physics::GainMatrix(rig, *coils);
    }
    Progress progress("sim localize", f.frames);
    const localize::ExperimentResult r = localize::RunLocalizeExperiment(
        rig, config, G, coils.get(), [&](long done) { progress.Update(done); });
    progress.Finish();
    if (f.json) {
      nlohmann::json j;
      j["algo"] = f.algo;
      j["noise"] = f.noise;
      j["sensor"] = f.sensor;
      j["path"] = f.path;
      j["coils"] = f.coils;
      j["weighting"] = f.weighting;
      j["truth"] = f.truth;
      j["rig"] = rig.name;
      j["seed"] = f.seed;
      j["frames"] = r.frames;
      j["position_error_mm"] = StatsJson(r.position_error_mm);
      j["orientation_error_rad"] = StatsJson(r.orientation_error_rad);
      j["failure_rate"] = r.failure_rate;
      j["solves_per_second"] = r.solves_per_second;
      j["mean_iterations"] = r.mean_iterations;
      nlohmann::json counts;
      for (int s = 0; s < 5; ++s) {
        counts[localize::ToString(static_cast<localize::EstimateStatus>(s))] =
            r.status_counts[static_cast<std::size_t>(s)];
      }
      j["status_counts"] = counts;
      std::cout << j.dump(2) << "\n";
      return;
    }
    fmt::print("sim localize: algo {}, noise {:g}%, sensor {}, path {}, coils {}, weighting {}, "
               "truth {}, rig {} ({} sensors), seed {}, {} frames\n",
               f.algo, 100 * f.noise, f.sensor, f.path, f.coils, f.weighting, f.truth, rig.name,
               rig.num_sensors(), f.seed, r.frames);
    fmt::print("  {:<24} {:>12} {:>12} {:>12} {:>12}\n", "", "mean", "median", "p95", "max");
    const auto row = [](const char* name, const localize::ErrorStats& s) {
      fmt::print("  {:<24} {:>12.4g} {:>12.4g} {:>12.4g} {:>12.4g}\n", name, s.mean, s.median,
                 s.p95, s.max);
    };
    row("position error (mm)", r.position_error_mm);
    row("orientation error (rad)", r.orientation_error_rad);
    fmt::print("  failure rate (> 10 mm)   {:.4g}\n", r.failure_rate);
    fmt::print("  solves per second        {:.0f}\n", r.solves_per_second);
    fmt::print("  mean iterations          {:.2f}\n", r.mean_iterations);
    fmt::print("  status                  ");
    for (int s = 0; s < 5; ++s) {
      fmt::print(" {} {}", localize::ToString(static_cast<localize::EstimateStatus>(s)),
                 r.status_counts[static_cast<std::size_t>(s)]);
    }
    fmt::print("\n");
  });
}

// ---------------------------------------------------------------------------------------------
// magloc localize --in FILE.csv --out FILE.csv

void RegisterLocalize(CLI::App& root) {
  struct Flags {
    std::string in, out, algo = "maglev", weighting = "noise", sensor = "hmc5983", rig;
    double noise = 0.0;
    bool fit_background = false;
  };
  auto flags = std::make_shared<Flags>();
  CLI::App* cmd = root.add_subcommand("localize", "Localize recorded readings from a CSV file");
  cmd->add_option("--in", flags->in, "Input CSV: t, b0x, b0y, b0z, ... (gauss, board frame; "
                                     "empty = missing axis), optional i0..iN (A), gx, gy, gz")
      ->required();
  cmd->add_option("--out", flags->out,
                  "Output CSV: t, x_mm, y_mm, z_mm, ux, uy, uz, status, iterations, cost")
      ->required();
  cmd->add_option("--algo", flags->algo, "dipole|maglev|given-orientation")->capture_default_str();
  cmd->add_option("--weighting", flags->weighting, "noise|none")->capture_default_str();
  cmd->add_option("--sensor", flags->sensor, "Noise model of the recording: hmc5983|future|ideal")
      ->capture_default_str();
  cmd->add_option("--noise", flags->noise, "Proportional noise of the recording (fraction)")
      ->capture_default_str();
  cmd->add_flag("--fit-background", flags->fit_background, "Fit a uniform background field");
  AddRigOption(cmd, &flags->rig);
  cmd->footer(
      "Rows that do not parse are reported on stderr by line number and skipped.\n"
      "Example:\n  magloc localize --in run.csv --out poses.csv --algo maglev");
  cmd->callback([flags] {
    const Flags& f = *flags;
    const Rig rig = LoadRigOrDefault(f.rig);
    localize::LocalizerOptions opt;
    opt.kind = ParseOr([&] { return localize::LocalizerKindByName(f.algo); }, "--algo");
    opt.weighting = ParseOr([&] { return localize::WeightingByName(f.weighting); }, "--weighting");
    opt.sensor = ParseOr([&] { return sensors::SensorSpecByName(f.sensor); }, "--sensor");
    opt.noise.percent = f.noise;
    opt.fit_background = f.fit_background;
    try {
      io::CheckRegularFile(f.in);
    } catch (const io::FileError& e) {
      throw UsageError(std::string("--in: ") + e.what());
    }
    io::CheckOutputPath(f.out, {f.in, f.rig}, "--out");
    std::ifstream in(f.in);
    if (!in) throw UsageError("--in: cannot open " + f.in);
    const int nc = rig.num_coils();
    std::unique_ptr<localize::ReadingsCsvReader> reader;
    try {
      reader = std::make_unique<localize::ReadingsCsvReader>(in, f.in, rig.num_sensors(), nc);
    } catch (const localize::CsvError& e) {
      throw UsageError(std::string("--in: ") + e.what());
    }
    const bool have_currents = reader->has_currents();
    const bool have_given = reader->has_given_direction();
    if (opt.kind == LocalizerKind::kMaglev && !have_currents) {
      throw UsageError("--algo maglev needs current columns i0..i" + std::to_string(nc - 1));
    }
    if (opt.kind == LocalizerKind::kGivenOrientation && !have_given) {
      throw UsageError("--algo given-orientation needs columns gx, gy, gz");
    }
    Eigen::MatrixXd G;
    if (have_currents && opt.kind != LocalizerKind::kDipole) {
      G = physics::GainMatrix(rig, MakeCoils(rig));
    }
    localize::LmLocalizer localizer(rig, opt, G);
    // Written to a temporary next to --out and renamed at the end: a failed run (or one that
    // localized nothing) leaves an existing --out untouched.
    io::AtomicOutput out_file(f.out, {f.in, f.rig}, "--out");
    std::string out = "t,x_mm,y_mm,z_mm,ux,uy,uz,status,iterations,cost\n";
    long converged = 0, rows = 0;
    const auto on_skip = [&f](long line, const std::string& why) {
      std::cerr << fmt::format("magloc localize: {}:{}: {}; row skipped\n", f.in, line, why);
    };
    localize::ReadingsRow row;
    while (reader->Next(&row, on_skip)) {
      localize::LocalizerInput input;
      input.frame = &row.frame;
      input.currents_A = have_currents ? &row.currents_A : nullptr;
      input.given_direction = have_given ? &row.given_direction : nullptr;
      const localize::PoseEstimate e = localizer.Solve(input);
      const Eigen::Vector3d p = e.pose.position_m * kMmPerM;
      const Eigen::Vector3d& u = e.pose.direction;
      out += fmt::format("{},{:.6f},{:.6f},{:.6f},{:.8f},{:.8f},{:.8f},{},{},{:.6g}\n", row.t_text,
                         p.x(), p.y(), p.z(), u.x(), u.y(), u.z(), localize::ToString(e.status),
                         e.iterations, e.cost);
      ++rows;
      const bool ok = e.status == localize::EstimateStatus::kOk ||
                      e.status == localize::EstimateStatus::kColdStart;
      converged += ok ? 1 : 0;
      if (out.size() >= (1u << 20)) {
        out_file.Write(out);
        out.clear();
      }
    }
    const long skipped = reader->skipped();
    if (converged == 0) {
      throw RunError(fmt::format("{}: 0 of {} rows converged ({} could not be read); {} not "
                                 "written", f.in, rows + skipped, skipped, f.out));
    }
    out_file.Write(out);
    out_file.Commit();
    std::cerr << fmt::format("magloc localize: {} rows localized ({} converged), {} skipped -> "
                             "{}\n", rows, converged, skipped, f.out);
  });
}

// ---------------------------------------------------------------------------------------------
// magloc bench localize

void RegisterBenchLocalize(CLI::App& bench) {
  struct Flags {
    std::string rig;
    bool json = false;
    double seconds = 0.5;
    std::uint64_t seed = 1;
  };
  auto flags = std::make_shared<Flags>();
  CLI::App* cmd = bench.add_subcommand(
      "localize", "Localizer solves per second, warm and cold start, one thread");
  AddRigOption(cmd, &flags->rig);
  AddJsonOption(cmd, &flags->json);
  AddSeedOption(cmd, &flags->seed);
  cmd->add_option("--seconds", flags->seconds, "Time per case (s)")->capture_default_str();
  cmd->footer(
      "Warm: frames along the hand trajectory (2 ms apart, future sensor noise), each solve\n"
      "warm-started from the previous one. Cold: random workspace poses, Reset() before each.\n"
      "solves_per_second is wall clock; solves_per_cpu_second divides by this thread's CPU\n"
      "time (what one free core does when the machine is shared; cpu = share it got).\n"
      "Example:\n  magloc bench localize --json");
  cmd->callback([flags] {
    const Flags& f = *flags;
    if (!(f.seconds > 0)) throw UsageError("--seconds must be > 0");
    const Rig rig = LoadRigOrDefault(f.rig);
    const physics::CoilArrayField coils = MakeCoils(rig);
    const Eigen::MatrixXd G = physics::GainMatrix(rig, coils);
    const int kFrames = 2000;
    sensors::SimulatedArrayConfig sc;
    sc.spec = sensors::FutureSensor();
    sc.truth = sensors::TruthModel::kCylinder;
    sc.seed = f.seed;
    sensors::SimulatedSensorArray array(rig, sc, G);
    // Frames: warm (trajectory) and cold (random), each with and without coil current.
    std::vector<sensors::SensorFrame> warm_off(kFrames), warm_on(kFrames), cold_off(kFrames),
        cold_on(kFrames);
    std::vector<Eigen::VectorXd> cur(kFrames);
    std::vector<Eigen::Vector3d> dir_warm(kFrames), dir_cold(kFrames);
    const auto traj = sensors::HandTrajectory(rig.workspace, kFrames, 0.002, f.seed);
    std::mt19937_64 rng(f.seed);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    for (int k = 0; k < kFrames; ++k) {
      const std::size_t kk = static_cast<std::size_t>(k);
      cur[kk] = Eigen::VectorXd(rig.num_coils());
      for (int i = 0; i < rig.num_coils(); ++i) cur[kk][i] = 4.0 * unit(rng);
      array.SetTruth(traj[kk]);
      array.Read(&warm_off[kk], 0);
      array.SetTruth(traj[kk], cur[kk]);
      array.Read(&warm_on[kk], 0);
      dir_warm[kk] = traj[kk].direction;
      const MagnetPose rp = sensors::RandomWorkspacePose(rig.workspace, &rng);
      array.SetTruth(rp);
      array.Read(&cold_off[kk], 0);
      array.SetTruth(rp, cur[kk]);
      array.Read(&cold_on[kk], 0);
      dir_cold[kk] = rp.direction;
    }
    nlohmann::json results = nlohmann::json::array();
    for (const LocalizerKind kind :
         {LocalizerKind::kDipole, LocalizerKind::kMaglev, LocalizerKind::kGivenOrientation}) {
      for (const bool warm : {true, false}) {
        localize::LocalizerOptions opt;
        opt.kind = kind;
        opt.sensor = sc.spec;
        localize::LmLocalizer loc(rig, opt, kind == LocalizerKind::kDipole ? Eigen::MatrixXd() : G);
        const bool coils_on = kind != LocalizerKind::kDipole;
        const auto& frames = warm ? (coils_on ? warm_on : warm_off) : (coils_on ? cold_on : cold_off);
        const auto& dirs = warm ? dir_warm : dir_cold;
        long solves = 0, good = 0;
        double iters = 0;
        const auto t0 = std::chrono::steady_clock::now();
        const double cpu0 = ThreadCpuSeconds();
        double elapsed = 0;
        while (elapsed < f.seconds) {
          for (int k = 0; k < kFrames; ++k) {
            const std::size_t kk = static_cast<std::size_t>(k);
            if (!warm) loc.Reset();
            localize::LocalizerInput in;
            in.frame = &frames[kk];
            in.currents_A = &cur[kk];
            in.given_direction = &dirs[kk];
            const localize::PoseEstimate e = loc.Solve(in);
            ++solves;
            iters += e.iterations;
            good += (e.status == localize::EstimateStatus::kOk ||
                     e.status == localize::EstimateStatus::kColdStart);
          }
          elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        }
        const double cpu = ThreadCpuSeconds() - cpu0;
        nlohmann::json r;
        r["algo"] = localize::ToString(kind);
        r["start"] = warm ? "warm" : "cold";
        r["solves_per_second"] = solves / elapsed;
        r["solves_per_cpu_second"] = solves / cpu;
        r["cpu_share"] = cpu / elapsed;
        r["microseconds_per_solve"] = 1e6 * elapsed / solves;
        r["mean_iterations"] = iters / solves;
        r["good_fraction"] = static_cast<double>(good) / solves;
        results.push_back(r);
      }
    }
    if (f.json) {
      std::cout << nlohmann::json{{"results", results}, {"rig", rig.name}}.dump(2) << "\n";
      return;
    }
    fmt::print("bench localize: rig {}, one thread\n", rig.name);
    fmt::print("  {:<18} {:<5} {:>12} {:>14} {:>10} {:>8} {:>6} {:>6}\n", "algo", "start",
               "solves/s", "solves/cpu-s", "us/solve", "iters", "good", "cpu");
    for (const auto& r : results) {
      fmt::print("  {:<18} {:<5} {:>12.0f} {:>14.0f} {:>10.2f} {:>8.2f} {:>6.3f} {:>6.2f}\n",
                 r["algo"].get<std::string>(), r["start"].get<std::string>(),
                 r["solves_per_second"].get<double>(), r["solves_per_cpu_second"].get<double>(),
                 r["microseconds_per_solve"].get<double>(), r["mean_iterations"].get<double>(),
                 r["good_fraction"].get<double>(), r["cpu_share"].get<double>());
    }
  });
}

}  // namespace magloc::app
