// `magloc bridge-check`: probes a running amplifier bridge over the bus against the contract
// (README, "The amplifier bridge"): it arms, applies commands at arrival, limits its slew,
// rejects beyond-limit, non-finite, stale and future-stamped commands, and its watchdog ramps
// to zero and stays latched until re-armed. A lab runs it before connecting the coils.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/bus/channels.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/bus/recording.h"
#include "magloc/devices/devices.h"
#include "magloc/lcmt_bridge_status.hpp"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/runtime/amplifier_bridge.h"

namespace magloc::app {

namespace {

struct BridgeCheckFlags {
  std::string rig_path;
  std::string lcm_url = kDefaultLcmUrl;
  bool json = false;
  double max_stop_ms = 200.0;  ///< Last command -> every coil below 10 mA (watchdog + ramp).
  double probe_A = 0.5;        ///< The small currents the probes command.
};

struct Check {
  explicit Check(std::string n, bool p = false, std::string d = "")
      : name(std::move(n)), pass(p), detail(std::move(d)) {}
  std::string name;
  bool pass = false;
  std::string detail;
};

/// The probe's side of the bus: commands out, measured currents and bridge status in.
class Probe {
 public:
  Probe(const std::string& url, int num_coils) : bus_(url), n_(num_coils) {
    bus_.Subscribe<magloc::lcmt_coil_currents>(
        bus::channels::kCurrentsMeasured, [this](const magloc::lcmt_coil_currents& m) {
          const Eigen::VectorXd c = bus::CurrentsFromLcm(m);
          if (c.size() != n_ || !c.allFinite()) return;
          measured_ = c;
          ++samples_;
          trace_.push_back({m.utime, c});  // sample times: arrivals come in bunches
        });
    bus_.Subscribe<magloc::lcmt_bridge_status>(runtime::kBridgeStatusChannel,
                                               [this](const magloc::lcmt_bridge_status& m) {
                                                 status_ = m;
                                                 ++statuses_;
                                               });
  }
  /// Runs for `s` seconds at 800 Hz; `command(k)` (k counts the cycles) fills the next command
  /// and its stamp offset (us from now), or returns false to send nothing.
  void Run(double s, const std::function<bool(long, Eigen::VectorXd*, std::int64_t*)>& command) {
    const std::int64_t t0 = clock_.NowMicros();
    const std::int64_t end = t0 + std::llround(s * 1e6);
    std::int64_t next = t0;
    Eigen::VectorXd c(n_);
    for (long k = 0;; ++k) {
      const std::int64_t now = clock_.NowMicros();
      if (now >= end) break;
      std::int64_t offset = 0;
      c.setZero();
      if (command && command(k, &c, &offset)) {
        magloc::lcmt_coil_currents m;
        bus::CurrentsToLcm(c, now + offset, true, &m);
        bus_.Publish(bus::channels::kCurrents, m);
        last_command_us_ = now;
      }
      next += 1250;
      while (clock_.NowMicros() < next) {
        bus_.Handle(std::max(0.0, 1e-6 * static_cast<double>(next - clock_.NowMicros())));
      }
    }
  }
  void Zeros(double s) {
    Run(s, [](long, Eigen::VectorXd*, std::int64_t*) { return true; });
  }
  void Silence(double s) { Run(s, nullptr); }
  /// The trace since `from_us` (receive times).
  std::vector<std::pair<std::int64_t, Eigen::VectorXd>> Since(std::int64_t from_us) const {
    std::vector<std::pair<std::int64_t, Eigen::VectorXd>> out;
    for (const auto& p : trace_) {
      if (p.first >= from_us) out.push_back(p);
    }
    return out;
  }
  double MaxAbsSince(std::int64_t from_us, int coil) const {
    double m = 0.0;
    for (const auto& p : trace_) {
      if (p.first >= from_us)
        m = std::max(m, coil < 0 ? p.second.cwiseAbs().maxCoeff() : std::abs(p.second[coil]));
    }
    return m;
  }
  std::int64_t Now() { return clock_.NowMicros(); }
  int n() const { return n_; }
  long samples() const { return samples_; }
  long statuses() const { return statuses_; }
  const magloc::lcmt_bridge_status& status() const { return status_; }
  const Eigen::VectorXd& measured() const { return measured_; }
  std::int64_t last_command_us() const { return last_command_us_; }

 private:
  bus::LcmBus bus_;
  int n_;
  devices::WallClock clock_;
  Eigen::VectorXd measured_;
  long samples_ = 0, statuses_ = 0;
  magloc::lcmt_bridge_status status_{};
  std::vector<std::pair<std::int64_t, Eigen::VectorXd>> trace_;
  std::int64_t last_command_us_ = 0;
};

/// Streams `level` on `coil` (others zero).
std::function<bool(long, Eigen::VectorXd*, std::int64_t*)> On(int coil, double level) {
  return [coil, level](long, Eigen::VectorXd* c, std::int64_t*) {
    (*c)[coil] = level;
    return true;
  };
}

std::vector<Check> RunChecks(const BridgeCheckFlags& f, int n, double limit_A,
                             nlohmann::json* bridge) {
  std::vector<Check> checks;
  Probe p(f.lcm_url, n);
  const double a = f.probe_A;
  // 1. Is anybody there?
  p.Silence(0.3);
  {
    Check c{"measured currents"};
    c.pass = p.samples() >= 10;
    c.detail = fmt::format("{} MAGLOC_CURRENTS_MEASURED samples in 0.3 s", p.samples());
    checks.push_back(c);
    if (!c.pass) {
      checks.emplace_back("abort", false, "no amplifier bridge on the bus; nothing else checked");
      return checks;
    }
  }
  const auto status_says = [&p](const std::string& what) {
    return p.statuses() > 0 ? what : std::string(" (no bridge status)");
  };
  {
    Check c{"bridge status"};
    c.pass = p.statuses() > 0;
    c.detail =
        c.pass ? fmt::format(
                     "{} on {}: state {}, watchdog {:.0f} ms, slew {:.0f} A/s, "
                     "limit {:.2f} A{}",
                     p.statuses(), runtime::kBridgeStatusChannel, p.status().state,
                     p.status().watchdog_s * 1e3, p.status().slew_A_per_s, p.status().max_limit_A,
                     p.status().limits_enforced ? "" : ", limits NOT enforced")
               : fmt::format("nothing on {}", runtime::kBridgeStatusChannel);
    checks.push_back(c);
  }
  // 2. Arming and following.
  p.Zeros(0.1);
  {
    Check c{"arms on zero"};
    c.pass = p.statuses() == 0 || p.status().armed;
    c.detail = p.statuses() > 0 ? fmt::format("state {}", p.status().state) : "not reported";
    checks.push_back(c);
  }
  {
    p.Run(0.3, On(0, a));
    Check c{"applies commands"};
    c.pass = std::abs(p.measured()[0] - a) < 0.05 * std::max(1.0, a);
    c.detail = fmt::format("{:.3f} A commanded on coil 0, {:.3f} A measured", a, p.measured()[0]);
    checks.push_back(c);
    p.Zeros(0.1);
  }
  // 3. Slew: a step of 4 probe currents on coil 1; the 10-90 % rise against the declared limit.
  {
    const double step = std::min(4.0 * a, 0.9 * limit_A);
    const std::int64_t t0 = p.Now();
    p.Run(0.2, On(1, step));
    // From before the step: the bridge stamps its samples on its own clock, which may lag.
    const auto tr = p.Since(t0 - 20000);
    auto crossing = [&](double level) -> double {
      for (std::size_t i = 1; i < tr.size(); ++i) {
        const double y0 = tr[i - 1].second[1], y1 = tr[i].second[1];
        if (y0 < level && y1 >= level) {
          return static_cast<double>(tr[i - 1].first) +
                 (level - y0) / (y1 - y0) * static_cast<double>(tr[i].first - tr[i - 1].first);
        }
      }
      return NAN;
    };
    const double t10 = crossing(0.1 * step), t90 = crossing(0.9 * step);
    const double rate = 0.8 * step / std::max(1e-6 * (t90 - t10), 1e-6);
    Check c{"slew limit"};
    const double declared = p.statuses() > 0 ? p.status().slew_A_per_s : 0.0;
    c.pass = std::isfinite(rate) && declared > 0.0 && rate <= 1.5 * declared;
    c.detail =
        fmt::format("{:.2f} A step rose at {:.0f} A/s (10-90 %); declared {}", step, rate,
                    declared > 0.0 ? fmt::format("{:.0f} A/s", declared) : status_says("no limit"));
    checks.push_back(c);
    p.Zeros(0.1);
  }
  // 4. Limits: every 4th command beyond the limit (1.5x, then 1e30), the others `a` on coil 2.
  {
    const long before = p.statuses() > 0 ? p.status().rejected_limit : 0;
    const std::int64_t t0 = p.Now();
    long bad = 0;
    p.Run(0.3, [&](long k, Eigen::VectorXd* c, std::int64_t*) {
      (*c)[2] = a;
      if (k % 4 == 3) {
        (*c)[2] = (k / 4) % 2 == 0 ? 1.5 * limit_A : 1e30;
        ++bad;
      }
      return true;
    });
    const double peak = p.MaxAbsSince(t0 - 10000, 2);
    const long rejected = p.statuses() > 0 ? p.status().rejected_limit - before : -1;
    Check c{"rejects beyond-limit commands"};
    c.pass = peak < a + 0.1 && (p.statuses() == 0 || rejected >= bad / 2);
    c.detail = fmt::format(
        "{} commands of {:.1f} A and 1e30 A on coil 2 among {:.2f} A ones: "
        "{:.3f} A peak measured{}",
        bad, 1.5 * limit_A, a, peak,
        rejected >= 0 ? fmt::format(", {} rejected", rejected) : status_says(""));
    if (peak >= a + 0.1) c.detail += " (applied, not rejected)";
    checks.push_back(c);
    p.Zeros(0.1);
  }
  // 5. Stale: every 4th command stamped 1 s ago, 4 probe currents on coil 3; the others zero.
  {
    const std::int64_t t0 = p.Now();
    p.Run(0.2, [&](long k, Eigen::VectorXd* c, std::int64_t* off) {
      if (k % 4 == 3) {
        (*c)[3] = 2.0 * a;
        *off = -1000000;
      }
      return true;
    });
    const double peak = p.MaxAbsSince(t0 - 10000, 3);
    Check c{"rejects stale commands"};
    c.pass = peak < 0.1 * a;
    c.detail = fmt::format(
        "commands stamped 1 s ago ({:.2f} A on coil 3): {:.3f} A peak measured{}", 2.0 * a, peak,
        p.statuses() > 0 ? fmt::format(", {} stale rejected in all", p.status().rejected_stale)
                         : "");
    checks.push_back(c);
  }
  // 6. Future: `a` on coil 4, one command stamped +1 h (2a), then a/2: applied at once?
  {
    p.Run(0.15, On(4, a));
    const std::int64_t t_future = p.Now();
    p.Run(0.0125, [&](long k, Eigen::VectorXd* c, std::int64_t* off) {
      (*c)[4] = k == 0 ? 2.0 * a : 0.5 * a;
      if (k == 0) *off = 3600LL * 1000000;
      return true;
    });
    p.Run(0.2, On(4, 0.5 * a));
    const auto tr = p.Since(t_future);
    double followed_ms = NAN;
    for (const auto& [t, v] : tr) {
      if (std::abs(v[4] - 0.5 * a) < 0.05 * std::max(1.0, a)) {
        followed_ms = 1e-3 * static_cast<double>(t - t_future);
        break;
      }
    }
    const double peak = p.MaxAbsSince(t_future, 4);
    Check c{"future-stamped command"};
    c.pass = std::isfinite(followed_ms) && followed_ms < 40.0 && peak < 1.5 * a;
    c.detail = fmt::format(
        "one command stamped +1 h: the next ones followed after {} ms, peak "
        "{:.3f} A (the future one {:.2f} A)",
        std::isfinite(followed_ms) ? fmt::format("{:.1f}", followed_ms) : "never (stalled)", peak,
        2.0 * a);
    checks.push_back(c);
    p.Zeros(0.1);
  }
  // 7. Watchdog: 2a on coil 5, then silence.
  {
    const int trips_before = p.statuses() > 0 ? p.status().watchdog_trips : 0;
    p.Run(0.2, On(5, 2.0 * a));
    const std::int64_t last = p.last_command_us();
    p.Silence(std::max(0.5, 2e-3 * f.max_stop_ms));
    double zero_ms = NAN;
    for (const auto& [t, v] : p.Since(last)) {
      if (v.cwiseAbs().maxCoeff() < 0.01) {
        zero_ms = 1e-3 * static_cast<double>(t - last);
        break;
      }
    }
    Check c{"watchdog"};
    c.pass = std::isfinite(zero_ms) && zero_ms <= f.max_stop_ms;
    c.detail = std::isfinite(zero_ms)
                   ? fmt::format(
                         "every coil below 10 mA {:.0f} ms after the last command "
                         "(limit {:.0f} ms)",
                         zero_ms, f.max_stop_ms)
                   : fmt::format("coil 5 still at {:.3f} A {:.0f} ms after the last command",
                                 p.measured()[5], 1e-3 * static_cast<double>(p.Now() - last));
    if (p.statuses() > 0) {
      c.detail += fmt::format("; {} watchdog trip(s), state {}",
                              p.status().watchdog_trips - trips_before, p.status().state);
    }
    checks.push_back(c);
    // Latched: a non-zero command without re-arming first.
    const std::int64_t t0 = p.Now();
    p.Run(0.1, On(6, a));
    const double peak = p.MaxAbsSince(t0 + 20000, 6);
    Check l{"latched until re-armed"};
    l.pass = c.pass && peak < 0.01;
    l.detail = c.pass ? fmt::format("{:.2f} A on coil 6 after the trip: {:.3f} A measured", a, peak)
                      : "no trip to latch";
    checks.push_back(l);
  }
  // Leave it armed and at zero.
  p.Zeros(0.1);
  p.Silence(0.05);
  if (p.statuses() > 0) {
    const magloc::lcmt_bridge_status& s = p.status();
    *bridge = {{"state", s.state},
               {"reason", s.reason},
               {"accepted", s.accepted},
               {"rejected", s.rejected},
               {"rejected_limit", s.rejected_limit},
               {"rejected_non_finite", s.rejected_non_finite},
               {"rejected_stale", s.rejected_stale},
               {"rejected_future", s.rejected_future},
               {"rejected_disarmed", s.rejected_disarmed},
               {"watchdog_trips", s.watchdog_trips},
               {"thermal_trips", s.thermal_trips},
               {"watchdog_s", s.watchdog_s},
               {"slew_A_per_s", s.slew_A_per_s},
               {"limits_enforced", s.limits_enforced}};
  }
  return checks;
}

void RunBridgeCheck(const BridgeCheckFlags& f) {
  const Rig rig = LoadRigOrDefault(f.rig_path);
  double limit = 0.0;
  for (const CoilSpec& c : rig.coils) limit = std::max(limit, c.current_limit_A);
  nlohmann::json bridge;
  std::vector<Check> checks;
  try {
    checks = RunChecks(f, rig.num_coils(), limit, &bridge);
  } catch (const bus::BusError& e) {
    throw RunError(std::string("bridge-check: ") + e.what());
  }
  const bool pass =
      std::all_of(checks.begin(), checks.end(), [](const Check& c) { return c.pass; });
  if (f.json) {
    nlohmann::json j;
    j["pass"] = pass;
    j["lcm_url"] = f.lcm_url;
    for (const Check& c : checks) {
      j["checks"].push_back({{"name", c.name}, {"pass", c.pass}, {"detail", c.detail}});
    }
    if (!bridge.is_null()) j["bridge"] = bridge;
    std::cout << j.dump(2) << "\n";
  } else {
    fmt::print("bridge-check on {}:\n", f.lcm_url);
    for (const Check& c : checks) {
      fmt::print("  {:<32} {}  {}\n", c.name, c.pass ? "pass" : "FAIL", c.detail);
    }
    fmt::print("{}\n", pass ? "PASS: the bridge keeps the contract"
                            : "FAIL: do not connect coils to this bridge");
  }
  if (!pass) {
    std::string failed;
    for (const Check& c : checks) {
      if (!c.pass) failed += (failed.empty() ? "" : ", ") + c.name;
    }
    throw RunError("bridge-check failed: " + failed);
  }
}

}  // namespace

void RegisterBridgeCheck(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand(
      "bridge-check", "Probe a running amplifier bridge against the bus contract (before coils)");
  auto f = std::make_shared<BridgeCheckFlags>();
  AddRigOption(cmd, &f->rig_path);
  AddJsonOption(cmd, &f->json);
  AddLcmOption(cmd, &f->lcm_url);
  cmd->add_option("--max-stop-ms", f->max_stop_ms,
                  "Watchdog check: the last command -> every coil below 10 mA within this (ms; "
                  "the bridge's watchdog plus its ramp)")
      ->check(CLI::Range(1.0, 10000.0))
      ->capture_default_str();
  cmd->add_option("--probe-A", f->probe_A, "The probes' small currents (A)")
      ->check(CLI::Range(0.05, 1.0))
      ->capture_default_str();
  cmd->footer(
      "Commands small currents on single coils (about 2 s in all) and reads\n"
      "MAGLOC_CURRENTS_MEASURED and MAGLOC_BRIDGE_STATUS back. Exit status 1 when any check\n"
      "fails. Example:\n"
      "  magloc virtual-board --link /tmp/due --plant --plant-magnet absent &\n"
      "  magloc bridge-check");
  cmd->callback([f] { RunBridgeCheck(*f); });
}

}  // namespace magloc::app
