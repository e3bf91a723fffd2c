// `magloc sensors` (read the sensor array: serial, USB, or the in-process virtual board) and
// `magloc virtual-board` (the firmware core on simulated chips, on a pty).
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "levitation_app.h"
#include "magloc/app/cli.h"
#include "magloc/app/commands.h"
#include "magloc/app/stop_signals.h"
#include "magloc/bus/lcm_bus.h"
#include "magloc/calib/calibrated_sensor_array.h"
#include "magloc/calib/calibration.h"
#include "magloc/core/units.h"
#include "magloc/hw/hardware_sensor_array.h"
#include "magloc/hw/virtual_board.h"
#include "magloc/physics/coil_field.h"

namespace magloc::app {

namespace {

double NowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Why no frame arrived, in the user's words: nothing at all, only text, or bytes that are not
// frames (and how many of each fault).
std::string NoFrameReason(const hw::HardwareSensorArray& array, double waited_s) {
  const hw::DecoderCounters& d = array.decoder_counters();
  const std::uint64_t seen = d.preamble_bytes + d.faults();
  if (seen == 0) {
    return fmt::format("nothing received from {} in {:.1f} s ({})", array.Describe(), waited_s,
                       array.status());
  }
  return fmt::format(
      "no valid frame in {:.1f} s: {} bytes received, none forming a frame ({} truncated "
      "frame(s), {} bad stop, {} bad terminator); is this the sensor board, at the right baud "
      "rate?",
      waited_s, d.preamble_bytes + d.garbage_bytes, d.truncated_frames, d.bad_stop,
      d.bad_terminator);
}

/// "3,7" -> {3, 7}; every item a sensor index 0..15 ("" -> {}).
std::vector<int> SensorIndexList(const std::string& text, const std::string& flag) {
  std::vector<int> out;
  if (text.empty()) return out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const long v = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || v < 0 || v > 15) {
      throw UsageError(fmt::format("{}: '{}' is not a sensor index 0..15", flag, item));
    }
    out.push_back(static_cast<int>(v));
  }
  if (!text.empty() && text.back() == ',') {
    throw UsageError(flag + ": '' is not a sensor index 0..15");
  }
  return out;
}

/// The virtual board's scene flags, shared by `virtual-board` and `sensors --source sim`.
struct SceneFlags {
  std::string rig_path;
  std::string magnet = "0,0,80,0,0,1";
  std::string circle;
  std::string background = "0,0,0";
  std::string absent;
  std::string faulty_bias;
  std::string currents;
  std::string magnet_model = "dipole";
  std::string sensor = "hmc5983";  ///< virtual-board --sensor
  double view_delay_ms = 0.0;      ///< virtual-board --view-delay-ms
  bool host_clock = false;         ///< virtual-board --host-clock
  int garbage_every = 0;
  int truncate_every = 0;
  std::uint64_t seed = 1;
  bool no_self_test = false;

  void Add(CLI::App* cmd) {
    AddRigOption(cmd, &rig_path);
    cmd->add_option("--magnet", magnet,
                    "Magnet pose X,Y,Z,UX,UY,UZ: position in mm (board frame), direction of the "
                    "north pole")
        ->capture_default_str();
    cmd->add_option("--circle", circle,
                    "Move the magnet on a horizontal circle around --magnet: RADIUS_MM,PERIOD_S");
    cmd->add_option("--magnet-model", magnet_model,
                    "dipole, or cylinder (the exact field of the rig's cylinder magnet)")
        ->check(CLI::IsMember({"dipole", "cylinder"}))
        ->capture_default_str();
    cmd->add_option("--currents", currents,
                    "Coil currents A0,...,A26 (A): adds their field G I at the sensors");
    cmd->add_option("--background-gauss", background, "Uniform background field BX,BY,BZ (G)")
        ->capture_default_str();
    cmd->add_option("--absent", absent, "Sensors not fitted, e.g. 3,7 (their axes read -4096)");
    cmd->add_option("--faulty-bias", faulty_bias,
                    "Sensors with a weak bias strap, e.g. 5 (30 % of the nominal self-test "
                    "response: they fail the self-test)");
    cmd->add_option("--inject-garbage", garbage_every,
                    "Insert random bytes before every Nth frame (fault injection)")
        ->check(WholeNumber(0, 1000000));
    cmd->add_option("--inject-truncate", truncate_every, "Cut every Nth frame short")
        ->check(WholeNumber(0, 1000000));
    AddSeedOption(cmd, &seed);
    cmd->add_flag("--no-self-test", no_self_test, "Skip the bias-strap self-test at start-up");
  }

  hw::MagnetScene Scene(const Rig& rig) const {
    hw::MagnetScene scene;
    const std::vector<double> m = ParseNumberList(magnet, 6, "--magnet");
    scene.pose.position_m = Eigen::Vector3d(m[0], m[1], m[2]) * kMPerMm;
    const Eigen::Vector3d u(m[3], m[4], m[5]);
    if (u.norm() < 1e-9) throw UsageError("--magnet: the direction UX,UY,UZ must not be zero");
    scene.pose.direction = u.normalized();
    scene.moment_Am2 = rig.magnet.Moment_Am2();
    if (!circle.empty()) {
      const std::vector<double> c = ParseNumberList(circle, 2, "--circle");
      if (c[0] < 0 || c[1] <= 0) throw UsageError("--circle: want RADIUS_MM >= 0, PERIOD_S > 0");
      scene.circle_radius_m = c[0] * kMPerMm;
      scene.circle_period_s = c[1];
    }
    scene.cylinder = magnet_model == "cylinder";
    if (!currents.empty()) {
      const std::vector<double> i =
          ParseNumberList(currents, static_cast<std::size_t>(rig.num_coils()), "--currents");
      Eigen::VectorXd amps(rig.num_coils());
      for (int k = 0; k < rig.num_coils(); ++k) {
        amps[k] = i[static_cast<std::size_t>(k)];
        const double limit = rig.coils[static_cast<std::size_t>(k)].current_limit_A;
        if (std::abs(amps[k]) > limit) {
          throw UsageError(fmt::format("--currents: coil {} at {} A is beyond its {} A limit", k,
                                       amps[k], limit));
        }
      }
      scene.coil_field_T = physics::GainMatrix(rig, physics::MakeCoilArray(rig)) * amps;
    }
    const std::vector<double> b = ParseNumberList(background, 3, "--background-gauss");
    scene.background_T = Eigen::Vector3d(b[0], b[1], b[2]) * kTeslaPerGauss;
    for (const SensorSite& s : rig.sensors) {
      if ((s.position_m - scene.pose.position_m).norm() < 1e-3) {
        throw UsageError("--magnet: the magnet sits on a sensor");
      }
    }
    return scene;
  }

  hw::VirtualBoardOptions Options() const {
    hw::VirtualBoardOptions o;
    o.self_test = !no_self_test;
    o.faults.garbage_every_frames = garbage_every;
    o.faults.truncate_every_frames = truncate_every;
    o.faults.seed = seed;
    o.sensor = sensor;
    o.wide.seed = seed;
    o.wide.view_delay_s = 1e-3 * view_delay_ms;
    o.wide_host_clock = host_clock;
    if (!absent.empty()) {
      std::stringstream ss(absent);
      std::string item;
      while (std::getline(ss, item, ',')) {
        char* end = nullptr;
        const long v = std::strtol(item.c_str(), &end, 10);
        if (item.empty() || *end != '\0' || v < 0 || v > 15) {
          throw UsageError("--absent: '" + item + "' is not a sensor index 0..15");
        }
        o.absent.push_back(static_cast<int>(v));
      }
    }
    o.weak_bias = SensorIndexList(faulty_bias, "--faulty-bias");
    return o;
  }
};

/// A virtual board running on its own pty in a thread (for `--source sim`).
class InProcessBoard {
 public:
  InProcessBoard(hw::BoardFieldFn field, hw::VirtualBoardOptions options)
      : board_(std::move(field), std::move(options)) {
    thread_ = std::thread([this] { board_.Run(&pty_, stop_); });
  }
  ~InProcessBoard() {
    stop_.store(true);
    thread_.join();
  }
  const std::string& path() const { return pty_.slave_path(); }

 private:
  hw::Pty pty_;
  hw::VirtualBoard board_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

nlohmann::ordered_json FaultsJson(const hw::HardwareSensorArray& array) {
  const hw::DecoderCounters& d = array.decoder_counters();
  const hw::ConversionCounters& c = array.conversion_counters();
  const hw::HardwareCounters& h = array.counters();
  nlohmann::ordered_json j;
  j["garbage_bytes"] = d.garbage_bytes;
  j["truncated_frames"] = d.truncated_frames;
  j["bad_stop"] = d.bad_stop;
  j["bad_terminator"] = d.bad_terminator;
  j["overflow_axes"] = c.overflow_axes;
  j["out_of_range_axes"] = c.out_of_range_axes;
  j["device_losses"] = h.losses;
  j["stalls"] = h.stalls;
  j["connects"] = h.connects;
  j["connect_failures"] = h.connect_failures;
  j["preamble_bytes"] = d.preamble_bytes;
  return j;
}

double Round6(double v) { return std::round(v * 1e6) / 1e6; }

nlohmann::ordered_json FrameJson(std::uint64_t n, const sensors::SensorFrame& f,
                         const hw::HardwareSensorArray& array) {
  nlohmann::ordered_json sensors = nlohmann::ordered_json::array();
  for (int s = 0; s < f.num_sensors; ++s) {
    nlohmann::ordered_json g = nlohmann::ordered_json::array();
    for (int a = 0; a < 3; ++a) {
      const int k = 3 * s + a;
      if (f.valid[static_cast<std::size_t>(k)]) {
        g.push_back(Round6(f.field_T[k] * kGaussPerTesla));
      } else {
        g.push_back(nullptr);
      }
    }
    nlohmann::ordered_json entry;
    entry["index"] = s;
    entry["field_gauss"] = g;
    sensors.push_back(entry);
  }
  nlohmann::ordered_json out;
  out["frame"] = n;
  out["utime"] = f.utime_sample;
  out["sensors"] = sensors;
  out["faults"] = FaultsJson(array);
  return out;
}

std::string Cell(const sensors::SensorFrame& f, int k) {
  if (!f.valid[static_cast<std::size_t>(k)]) return fmt::format("{:>10}", "saturated");
  return fmt::format("{:>10.4f}", f.field_T[k] * kGaussPerTesla);
}

void PrintTable(const sensors::SensorFrame& f, const std::string& title) {
  fmt::print("{}\n{:>6} {:>10} {:>10} {:>10}   (gauss, board axes)\n", title, "sensor", "x", "y",
             "z");
  for (int s = 0; s < f.num_sensors; ++s) {
    fmt::print("{:>6} {} {} {}\n", s, Cell(f, 3 * s), Cell(f, 3 * s + 1), Cell(f, 3 * s + 2));
  }
  std::fflush(stdout);
}

struct SensorsFlags {
  std::string source;
  bool once = false;
  bool stream = false;
  int sensor = -1;
  bool timing = false;
  bool self_test = false;
  bool json = false;
  long frames = 0;
  double duration_s = 0.0;
  std::string calibration;  ///< Array calibration YAML (magloc calibrate) applied to every frame.
  SceneFlags scene;
};

/// `sensors --self-test`: command 19, the firmware's bias-strap self-test of every chip. Prints
/// one row per sensor; exit status 1 (RunError) when any present chip fails.
void RunSelfTest(hw::HardwareSensorArray* array, bool json) {
  std::string error;
  if (!array->SendCommand(fw::kCommandSelfTest, &error)) throw RunError("sensors: " + error);
  std::vector<std::string> lines;
  bool started = false;
  bool done = false;
  // 16 chips x 2 measurements of up to 250 ms each on a real chip (8-sample average).
  const double deadline = NowS() + 15.0;
  while (NowS() < deadline && !StopSignals::Flag().load() && !done) {
    std::string line;
    const sensors::ReadStatus s = array->ReadLine(&line, 0.2);
    if (s == sensors::ReadStatus::kFault) throw RunError("sensors: " + array->status());
    if (s != sensors::ReadStatus::kOk) continue;
    if (!started && line.rfind("self-test: ", 0) != 0) continue;  // greeting
    started = true;
    lines.push_back(line);
    done = line.rfind("self-test done:", 0) == 0;
  }
  if (!done) {
    throw RunError(started ? "sensors: --self-test: the board stopped replying mid-test"
                           : "sensors: --self-test: no reply from the board (old firmware "
                             "without command 19, or streaming? reset it)");
  }
  struct Row {
    int index = -1;
    std::string result;  // pass, fail, absent
    int xyz[3] = {0, 0, 0};
    bool timeout = false;
  };
  std::vector<Row> rows;
  int gain = 0, lsb = 0, lo = 0, hi = 0;
  if (std::sscanf(lines[0].c_str(), "self-test: bias strap, gain %d (%d LSB/Ga), pass %d..%d", &gain,
                  &lsb, &lo, &hi) != 4) {
    throw RunError("sensors: --self-test: unexpected reply '" + lines[0] + "'");
  }
  for (std::size_t k = 1; k + 1 < lines.size(); ++k) {
    Row r;
    char word[16] = {0};
    const int n = std::sscanf(lines[k].c_str(), "self-test sensor %d: %15s x %d y %d z %d",
                              &r.index, word, &r.xyz[0], &r.xyz[1], &r.xyz[2]);
    r.result = word;
    r.timeout = lines[k].find("[drdy timeout]") != std::string::npos;
    const bool ok = (n == 2 && r.result == "absent") ||
                    (n == 5 && (r.result == "pass" || r.result == "fail"));
    if (!ok || r.index < 0 || r.index >= hw::kBoardSensors) {
      throw RunError("sensors: --self-test: unexpected reply '" + lines[k] + "'");
    }
    rows.push_back(r);
  }
  int failed = 0;
  std::vector<int> absent;
  for (const Row& r : rows) {
    if (r.result == "fail") ++failed;
    if (r.result == "absent") absent.push_back(r.index);
  }
  const int passed = static_cast<int>(rows.size()) - failed - static_cast<int>(absent.size());
  if (json) {
    nlohmann::ordered_json j;
    j["gain_code"] = gain;
    j["lsb_per_gauss"] = lsb;
    j["limits_lsb"] = {lo, hi};
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const Row& r : rows) {
      nlohmann::ordered_json e;
      e["index"] = r.index;
      e["result"] = r.result;
      if (r.result != "absent") {
        e["response_lsb"] = {r.xyz[0], r.xyz[1], r.xyz[2]};
        e["drdy_timeout"] = r.timeout;
      }
      list.push_back(e);
    }
    j["sensors"] = list;
    j["passed"] = passed;
    j["failed"] = failed;
    j["absent"] = absent;
    fmt::print("{}\n", j.dump());
  } else {
    fmt::print("bias-strap self-test at gain {} ({} LSB/Ga): pass = every axis in {}..{} LSB "
               "(datasheet; nominal x/y 1.16 Ga, z 1.08 Ga)\n{:>6}  {:<6} {:>6} {:>6} {:>6}  "
               "(LSB, sensor axes)\n",
               gain, lsb, lo, hi, "sensor", "result", "x", "y", "z");
    for (const Row& r : rows) {
      if (r.result == "absent") {
        fmt::print("{:>6}  {:<6}\n", r.index, "absent");
        continue;
      }
      fmt::print("{:>6}  {:<6} {:>6} {:>6} {:>6}{}\n", r.index,
                 r.result == "pass" ? "pass" : "FAIL", r.xyz[0], r.xyz[1], r.xyz[2],
                 r.timeout ? "  (drdy timeout)" : "");
    }
    std::string names;
    for (int a : absent) names += (names.empty() ? "" : ", ") + std::to_string(a);
    fmt::print("self-test: {} pass, {} fail, {} absent{}\n", passed, failed, absent.size(),
               absent.empty() ? "" : " (" + names + ")");
  }
  std::fflush(stdout);
  if (failed > 0) {
    throw RunError(fmt::format("sensors: --self-test: {} of {} sensors failed", failed,
                               rows.size() - absent.size()));
  }
}

void RunSensors(const SensorsFlags& flags) {
  const int modes = (flags.once ? 1 : 0) + (flags.stream ? 1 : 0) + (flags.sensor >= 0 ? 1 : 0) +
                    (flags.timing ? 1 : 0) + (flags.self_test ? 1 : 0);
  if (modes > 1) {
    throw UsageError("sensors: choose one of --once, --stream, --sensor, --timing, --self-test");
  }
  const bool stream = flags.stream;
  std::unique_ptr<InProcessBoard> sim;
  std::unique_ptr<hw::Transport> transport;
  if (flags.source == "sim") {
    const Rig rig = LoadRigOrDefault(flags.scene.rig_path);
    sim = std::make_unique<InProcessBoard>(
        hw::MakeMagnetSceneField(rig, flags.scene.Scene(rig)), flags.scene.Options());
    transport = hw::MakeSerialTransport(sim->path());
  } else {
    std::string error;
    transport = hw::MakeTransport(flags.source, &error);
    if (!transport) throw UsageError("sensors: --source: " + error);
  }
  hw::HardwareArrayOptions options;
  options.stream = stream;
  hw::HardwareSensorArray array(std::move(transport), options);
  std::string error;
  if (!array.Connect(&error)) throw RunError("sensors: " + error);
  StopSignals signals;

  if (flags.self_test) {
    RunSelfTest(&array, flags.json);
    return;
  }
  if (flags.sensor >= 0 || flags.timing) {
    const int command = flags.timing ? fw::kCommandTimingTest : flags.sensor;
    if (!array.SendCommand(command, &error)) throw RunError("sensors: " + error);
    const std::string want = flags.timing ? "timing test" : fmt::format("sensor {}:", flags.sensor);
    std::vector<std::string> lines;
    bool started = false;
    const double deadline = NowS() + (flags.timing ? 10.0 : 3.0);
    while (NowS() < deadline && !StopSignals::Flag().load()) {
      std::string line;
      const sensors::ReadStatus s = array.ReadLine(&line, 0.2);
      if (s == sensors::ReadStatus::kFault) throw RunError("sensors: " + array.status());
      if (s != sensors::ReadStatus::kOk) continue;
      if (!started && line.rfind(want, 0) != 0) continue;  // greeting, earlier replies
      started = true;
      lines.push_back(line);
      if (!flags.timing || line == "timing test done") break;
    }
    if (lines.empty() || (flags.timing && lines.back() != "timing test done")) {
      throw RunError("sensors: no reply from the board (is it streaming? reset it)");
    }
    if (flags.timing) {
      double rate = 0.0;
      for (const std::string& l : lines) {
        const auto eq = l.find(" = ");
        if (l.rfind("pipelined snapshots:", 0) == 0 && eq != std::string::npos) {
          rate = std::atof(l.c_str() + eq + 3);
        }
      }
      if (flags.json) {
        fmt::print("{}\n", nlohmann::json({{"rate_hz", rate}, {"lines", lines}}).dump());
      } else {
        for (const std::string& l : lines) fmt::print("{}\n", l);
      }
      return;
    }
    int x = 0, y = 0, z = 0;
    if (std::sscanf(lines[0].c_str(), "sensor %*d: x %d y %d z %d", &x, &y, &z) != 3) {
      throw RunError("sensors: " + lines[0]);
    }
    hw::RawFrame raw;
    raw.counts[static_cast<std::size_t>(flags.sensor)] = {static_cast<std::int16_t>(x),
                                                          static_cast<std::int16_t>(y),
                                                          static_cast<std::int16_t>(z)};
    double g[3];
    bool v[3];
    hw::RawToBoardGauss(raw, flags.sensor, options.lsb_per_gauss, g, v);
    if (flags.json) {
      nlohmann::json field = nlohmann::json::array();
      for (int a = 0; a < 3; ++a) {
        field.push_back(v[a] ? nlohmann::json(Round6(g[a])) : nlohmann::json());
      }
      fmt::print("{}\n", nlohmann::json({{"index", flags.sensor},
                                         {"counts_sensor_axes", {x, y, z}},
                                         {"field_gauss", field}})
                             .dump());
    } else {
      fmt::print("{}\nboard axes (gauss): x {} y {} z {}\n", lines[0],
                 v[0] ? fmt::format("{:.4f}", g[0]) : "saturated",
                 v[1] ? fmt::format("{:.4f}", g[1]) : "saturated",
                 v[2] ? fmt::format("{:.4f}", g[2]) : "saturated");
    }
    return;
  }

  std::unique_ptr<calib::ArrayCalibration> cal;
  if (!flags.calibration.empty()) {
    try {
      cal = std::make_unique<calib::ArrayCalibration>(calib::LoadCalibration(flags.calibration));
    } catch (const std::exception& e) {
      throw UsageError(std::string("--calibration: ") + e.what());
    }
    if (cal->num_sensors() != array.num_sensors()) {
      throw UsageError(fmt::format("--calibration: {}: has {} sensors, the board has {}",
                                   flags.calibration, cal->num_sensors(), array.num_sensors()));
    }
  }
  // Every frame is read through the calibration wrapper (identity without --calibration).
  calib::CalibratedSensorArray calibrated(
      &array, cal ? calib::FrameCalibration(*cal) : calib::FrameCalibration());
  if (!stream) {  // --once (the default): command 17
    if (!array.SendCommand(fw::kCommandSnapshot, &error)) throw RunError("sensors: " + error);
    sensors::SensorFrame frame;
    const double start = NowS(), deadline = start + 3.0;
    sensors::ReadStatus s = sensors::ReadStatus::kTimeout;
    while (NowS() < deadline && !StopSignals::Flag().load()) {
      s = calibrated.Read(&frame, 0.2);
      if (s != sensors::ReadStatus::kTimeout) break;
    }
    if (s != sensors::ReadStatus::kOk) {
      throw RunError("sensors: no snapshot: " +
                     (s == sensors::ReadStatus::kFault ? array.status() + "; " : std::string()) +
                     NoFrameReason(array, NowS() - start));
    }
    if (flags.json) {
      fmt::print("{}\n", FrameJson(0, frame, array).dump());
    } else {
      PrintTable(frame, "snapshot from " + array.Describe());
    }
    return;
  }

  // --stream: command 18, until --frames/--duration/SIGINT. A source that never sends a valid
  // frame (wrong device, garbage, wrong baud rate) is given up after a few reconnects.
  constexpr std::uint64_t kGiveUpLosses = 3;
  constexpr double kGiveUpAfter_s = 60.0;  // once frames have flowed: no frame for this long
  const double t0 = NowS();
  double last_ok_s = t0;
  double last_table = 0.0;
  std::uint64_t n = 0;
  std::string last_status;
  sensors::SensorFrame frame;
  while (!StopSignals::Flag().load()) {
    if (flags.frames > 0 && static_cast<long>(n) >= flags.frames) break;
    if (flags.duration_s > 0 && NowS() - t0 >= flags.duration_s) break;
    const sensors::ReadStatus s = calibrated.Read(&frame, 0.25);
    if (s == sensors::ReadStatus::kFault) {
      if (n == 0 && array.counters().losses >= kGiveUpLosses) {
        throw RunError(fmt::format("sensors: gave up after {} reconnects: {}",
                                   array.counters().losses, NoFrameReason(array, NowS() - t0)));
      }
      if (n > 0 && NowS() - last_ok_s > kGiveUpAfter_s) {
        throw RunError(fmt::format("sensors: gave up: no frame for {:.0f} s after {} frames ({})",
                                   NowS() - last_ok_s, n, array.status()));
      }
      if (array.status() != last_status) {
        fmt::print(stderr, "magloc sensors: {}\n", array.status());
        last_status = array.status();
      }
      continue;
    }
    if (s != sensors::ReadStatus::kOk) continue;
    last_ok_s = NowS();
    if (!last_status.empty()) {
      fmt::print(stderr, "magloc sensors: streaming again\n");
      last_status.clear();
    }
    if (flags.json) {
      const std::string line = FrameJson(n, frame, array).dump();
      std::fwrite(line.data(), 1, line.size(), stdout);
      std::fputc('\n', stdout);
      std::fflush(stdout);
    } else if (NowS() - last_table >= 0.5) {
      last_table = NowS();
      const double el = last_table - t0;
      PrintTable(frame, fmt::format("frame {}  ({:.1f} Hz average)", n,
                                    el > 0 ? static_cast<double>(n + 1) / el : 0.0));
    }
    ++n;
  }
  const double elapsed = NowS() - t0;
  fmt::print(stderr, "magloc sensors: {} frames in {:.2f} s ({:.1f} Hz); {}\n", n, elapsed,
             elapsed > 0 ? static_cast<double>(n) / elapsed : 0.0, array.Describe());
}

}  // namespace

void RegisterSensors(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand(
      "sensors", "Read the 16-sensor HMC5983 array (serial, USB, or the simulated board)");
  auto flags = std::make_shared<SensorsFlags>();
  cmd->add_option("--source", flags->source,
                  "serial:PATH (a tty such as /dev/ttyACM0, or a virtual board's link), usb, "
                  "usb:BUS.ADDR (libusb, Due native port 2341:003e), or sim (an in-process "
                  "virtual board)")
      ->required();
  cmd->add_flag("--once", flags->once, "One snapshot (command 17); the default");
  cmd->add_flag("--stream", flags->stream, "Continuous snapshots (command 18), ~160 Hz");
  cmd->add_option("--sensor", flags->sensor, "Read one sensor (command 0..15)")
      ->check(WholeNumber(0, 15));
  cmd->add_flag("--timing", flags->timing, "Run the board's timing test (command 16)");
  cmd->add_flag("--self-test", flags->self_test,
                "Run the bias-strap self-test of every chip (command 19): pass/fail and the "
                "response per axis against the datasheet limits; exit 1 if any chip fails");
  cmd->add_option("--calibration", flags->calibration,
                  "Apply this array calibration (from magloc calibrate) to every frame");
  AddJsonOption(cmd, &flags->json);
  cmd->add_option("--frames", flags->frames, "Stop streaming after N frames")
      ->check(WholeNumber(1, 1000000000000LL));
  cmd->add_option("--duration", flags->duration_s, "Stop streaming after S seconds")
      ->check(PositiveNumber(7 * 86400.0));
  flags->scene.Add(cmd);
  cmd->footer(
      "Frames are shown in gauss on board axes (eq. 3-3); a saturated axis (-4096) is null in "
      "JSON.\nWith --stream --json: one object per line,\n"
      "  {\"frame\": N, \"utime\": T, \"sensors\": [{\"index\": i, \"field_gauss\": [x, y, z]}, "
      "...], \"faults\": {...}}\nThe scene flags (--magnet, --circle, ...) apply to --source sim.\n"
      "Example:\n  magloc virtual-board --link /tmp/due &\n"
      "  magloc sensors --source serial:/tmp/due --stream --json --frames 160\n"
      "  magloc sensors --source usb --once");
  cmd->callback([flags] { RunSensors(*flags); });
}

void RegisterVirtualBoard(CLI::App& root) {
  CLI::App* cmd = root.add_subcommand(
      "virtual-board",
      "Emulate the Arduino Due sensor board on a pty: the firmware core on 16 simulated HMC5983");
  auto link = std::make_shared<std::string>();
  auto scene = std::make_shared<SceneFlags>();
  cmd->add_option("--link", *link, "Make PATH a symlink to the pty (removed on exit)")->required();
  scene->Add(cmd);
  cmd->add_option("--sensor", scene->sensor,
                  "hmc5983 (the thesis board: 107-byte frames at ~160 Hz) or future (a wide-frame "
                  "board of section 6.1's sensor: 228-byte frames at 1 kHz)")
      ->check(CLI::IsMember({"hmc5983", "future"}))
      ->capture_default_str();
  cmd->add_option("--view-delay-ms", scene->view_delay_ms,
                  "--sensor future: the sensors read the field this long ago (ms; with --plant "
                  "and --host-clock, from the plant's history)")
      ->check(CLI::Range(0.0, 20.0))
      ->capture_default_str();
  cmd->add_flag("--host-clock", scene->host_clock,
                "--sensor future: the board's clock is the host's CLOCK_REALTIME (levitate "
                "--board-clock-is-host)");
  auto plant = std::make_shared<PlantBoardFlags>();
  cmd->add_flag("--plant", plant->enabled,
                "Run the simulated rig behind the board: coil currents from MAGLOC_CURRENTS, the "
                "magnet integrated over the real coils, the chips fed its field; publishes "
                "MAGLOC_CURRENTS_MEASURED, MAGLOC_POSE_OPTOTRAK, MAGLOC_TRUTH (the scene flags "
                "--magnet/--circle/--currents do not apply)");
  AddLcmOption(cmd, &plant->lcm_url)->description("With --plant: LCM provider URL");
  AddSetpointPathOption(cmd, &plant->path, {"hold", "circle"},
                        "With --plant: the magnet starts at the start of this path (hold|circle, "
                        "as given to `magloc levitate`)")
      ->capture_default_str();
  AddHeightOption(cmd, &plant->height_mm,
                  "With --plant: path height above the coil tops (mm, as `magloc levitate`)")
      ->capture_default_str();
  AddCoilModelErrorOption(
      cmd, &plant->coil_model_error,
      "With --plant: how the real coils differ from the model (none|realistic|FRACTION)")
      ->capture_default_str();
  cmd->add_option("--measured-rate-hz", plant->measured_rate_hz,
                  "With --plant: MAGLOC_CURRENTS_MEASURED rate (Hz; at most one per plant step)")
      ->check(CLI::Range(10.0, 1e5))
      ->capture_default_str();
  cmd->add_option("--plant-magnet", plant->magnet,
                  "With --plant: free (rests in its launch fixture until the first command, then "
                  "flies), held (stays in the fixture whatever the coils do: coil-test --run "
                  "with) or absent (no field, no Optotrak pose: coil-test --run without)")
      ->check(CLI::IsMember({"free", "held", "absent"}))
      ->capture_default_str();
  cmd->add_option("--latency-ms", plant->latency_ms,
                  "With --plant: command -> current applied at the amplifiers (ms)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--watchdog-ms", plant->watchdog_ms,
                  "With --plant: the amplifier bridge's watchdog: no valid MAGLOC_CURRENTS this "
                  "long -> ramp to zero, latched until a command of all zeros re-arms it (ms)")
      ->check(CLI::Range(1.0, 10000.0))
      ->capture_default_str();
  cmd->add_option("--slew-A-per-s", plant->slew_A_per_s,
                  "With --plant: the bridge's slew limit (A/s; 0: none)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--max-command-age-ms", plant->max_age_ms,
                  "With --plant: a command stamped longer ago than this on arrival is stale "
                  "(rejected)")
      ->check(CLI::Range(0.1, 10000.0))
      ->capture_default_str();
  cmd->add_option("--thermal-rms-A", plant->thermal_rms_A,
                  "With --plant: per-coil I^2 t limit, as a continuous rms current over "
                  "--thermal-tau-s (beyond: trip)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--total-rms-A2", plant->total_rms_A2,
                  "With --plant: limit of the sum over the coils of the filtered I^2 (A^2)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--thermal-tau-s", plant->thermal_tau_s,
                  "With --plant: time constant of the I^2 t filter (s)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  // Hidden: bridges that break the contract, for bridge-check's negative tests.
  cmd->add_flag("--unsafe-no-watchdog", plant->unsafe_no_watchdog,
                "Test only: the bridge has no command watchdog")
      ->group("");
  cmd->add_flag("--unsafe-no-clamp", plant->unsafe_no_clamp,
                "Test only: the bridge applies beyond-limit commands")
      ->group("");
  cmd->footer(
      "Runs until SIGINT/SIGTERM. A host closing the port counts as an unplug (the next host "
      "is greeted again).\nExample:\n  magloc virtual-board --link /tmp/due --magnet 10,0,80,0,0,1 "
      "--circle 15,4\n  magloc sensors --source serial:/tmp/due --stream --json");
  cmd->callback([link, scene, plant] {
    const Rig rig = LoadRigOrDefault(scene->rig_path);
    if (plant->enabled) {
      StopSignals signals;
      fmt::print(stderr, "magloc virtual-board: the simulated plant behind {} on {}; Ctrl-C to "
                 "stop\n", *link, plant->lcm_url);
      PlantBoardResult r;
      try {
        r = RunPlantBoard(rig, *plant, scene->Options(), scene->seed, *link, StopSignals::Flag());
      } catch (const bus::BusError& e) {
        throw RunError(std::string("virtual-board: ") + e.what());
      } catch (const std::runtime_error& e) {
        throw RunError(std::string("virtual-board: ") + e.what());
      }
      fmt::print(stderr,
                 "magloc virtual-board: stopped after {} frames, {} current commands "
                 "({} rejected), {} watchdog and {} thermal trips, {} plant steps, worst lag "
                 "{:.1f} ms, {} resyncs ({:.1f} ms skipped){}\n",
                 r.frames, r.commands, r.bad_commands, r.watchdog_trips, r.thermal_trips, r.steps,
                 r.worst_lag_s * 1e3, r.slips, r.slipped_s * 1e3,
                 r.realtime ? ", SCHED_FIFO" : "; warning: " + r.warning);
      fmt::print(stderr,
                 "magloc virtual-board: I^2 t peaks: one coil {:.2f} A rms, all coils "
                 "{:.1f} A^2 (limits {:.2f} A, {:.1f} A^2); coils {} ({:.1f} mA) {:.0f} ms after "
                 "the stop\n",
                 r.peak_coil_rms_A, r.peak_total_A2, plant->thermal_rms_A, plant->total_rms_A2,
                 r.zero_confirmed ? "at zero" : "NOT at zero", r.zero_max_A * 1e3,
                 r.zero_took_s * 1e3);
      if (!r.zero_confirmed) throw RunError("virtual-board: the coils did not reach zero");
      return;
    }
    const hw::MagnetScene s = scene->Scene(rig);
    hw::VirtualBoard board(hw::MakeMagnetSceneField(rig, s), scene->Options());
    hw::Pty pty;
    try {
      hw::CreateLink(pty.slave_path(), *link);
    } catch (const std::exception& e) {
      throw RunError(std::string("virtual-board: ") + e.what());
    }
    StopSignals signals;
    fmt::print(stderr,
               "magloc virtual-board: {} -> {}; magnet at ({:.1f}, {:.1f}, {:.1f}) mm; Ctrl-C "
               "to stop\n",
               *link, pty.slave_path(), s.pose.position_m.x() * kMmPerM,
               s.pose.position_m.y() * kMmPerM, s.pose.position_m.z() * kMmPerM);
    board.Run(&pty, StopSignals::Flag());
    hw::RemoveLink(pty.slave_path(), *link);
    fmt::print(stderr, "magloc virtual-board: stopped after {} frames; {} removed\n",
               board.frames_sent(), *link);
  });
}

}  // namespace magloc::app
