#include "magloc/hw/virtual_board.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <thread>

#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"

namespace magloc::hw {

// ---------------------------------------------------------------------------------------------
// Pty

Pty::Pty() {
  master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (master_ < 0) throw std::runtime_error(std::string("posix_openpt: ") + std::strerror(errno));
  char name[PATH_MAX];
  if (::grantpt(master_) != 0 || ::unlockpt(master_) != 0 ||
      ::ptsname_r(master_, name, sizeof name) != 0) {
    const std::string why = std::strerror(errno);
    ::close(master_);
    throw std::runtime_error("cannot set up pty: " + why);
  }
  slave_path_ = name;
  // Raw mode on the slave side, so nothing the board sends is echoed, translated or
  // line-buffered. The settings live with the pty pair, so they persist after this close.
  const int s = ::open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (s >= 0) {
    termios tio{};
    if (::tcgetattr(s, &tio) == 0) {
      ::cfmakeraw(&tio);
      ::tcsetattr(s, TCSANOW, &tio);
    }
    ::close(s);
  }
  ::fcntl(master_, F_SETFL, ::fcntl(master_, F_GETFL) | O_NONBLOCK);
}

Pty::~Pty() {
  if (master_ >= 0) ::close(master_);
}

bool Pty::SlaveOpen() const {
  pollfd p{master_, POLLIN, 0};
  if (::poll(&p, 1, 0) < 0) return false;
  return (p.revents & POLLHUP) == 0;
}

// ---------------------------------------------------------------------------------------------
// The firmware's serial port over the pty master.

class VirtualBoard::PtyPort final : public fw::SerialPort {
 public:
  PtyPort(Pty* pty, const FaultInjection& faults) : pty_(pty), faults_(faults), rng_(faults.seed) {}

  bool Connected() override {
    const bool c = pty_->SlaveOpen();
    if (!c && was_connected_) ::tcflush(pty_->master_fd(), TCIOFLUSH);  // like an unplug
    was_connected_ = c;
    return c;
  }

  int ReadByte() override {
    if (pos_ >= len_) {
      const ssize_t n = ::read(pty_->master_fd(), in_, sizeof in_);
      if (n <= 0) return -1;
      pos_ = 0;
      len_ = static_cast<std::size_t>(n);
    }
    return in_[pos_++];
  }

  std::size_t Write(const std::uint8_t* data, std::size_t n) override {
    const bool frame =
        (n == fw::kFrameBytes && data[0] == 'S') || (n == fw::kWideFrameBytes && data[0] == 'W');
    if (frame) {
      ++frames_;
      if (faults_.garbage_every_frames > 0 && frames_ % faults_.garbage_every_frames == 0) {
        std::uint8_t junk[20];
        const std::size_t k = 1 + rng_() % sizeof junk;
        for (std::size_t i = 0; i < k; ++i) junk[i] = static_cast<std::uint8_t>(rng_());
        Put(junk, k);
      }
      if (faults_.truncate_every_frames > 0 && frames_ % faults_.truncate_every_frames == 0) {
        Put(data, 1 + rng_() % (n - 1));
        return n;
      }
    }
    return Put(data, n);
  }

 private:
  // Writes within 50 ms or drops the rest (a host that does not read, as with USB).
  std::size_t Put(const std::uint8_t* data, std::size_t n) {
    std::size_t done = 0;
    for (int tries = 0; done < n && tries < 5; ++tries) {
      const ssize_t w = ::write(pty_->master_fd(), data + done, n - done);
      if (w > 0) {
        done += static_cast<std::size_t>(w);
        continue;
      }
      if (w < 0 && errno != EAGAIN && errno != EINTR) break;
      pollfd p{pty_->master_fd(), POLLOUT, 0};
      ::poll(&p, 1, 10);
    }
    return done;
  }

  Pty* pty_;
  FaultInjection faults_;
  std::mt19937_64 rng_;
  bool was_connected_ = false;
  std::uint8_t in_[64];
  std::size_t pos_ = 0;
  std::size_t len_ = 0;
  std::uint64_t frames_ = 0;
};

// ---------------------------------------------------------------------------------------------
// VirtualBoard

VirtualBoard::VirtualBoard(BoardFieldFn field, VirtualBoardOptions options)
    : field_(std::move(field)), options_(std::move(options)) {
  BoardFieldFn f = field_;
  bus_ = std::make_unique<SimSensorBus>(
      &clock_, [f](int s, double t) { return BoardToChip(f(s, t)); }, options_.chip,
      options_.absent);
  for (int i : options_.weak_bias) {
    SimHmc5983* chip = i >= 0 && i < fw::kNumSensors ? bus_->chip(i) : nullptr;
    if (chip) chip->set_bias_gauss(kWeakBiasFraction * options_.chip.bias_gauss);
  }
  if (options_.sensor != "hmc5983") {
    if (options_.sensor != "future") {
      throw std::invalid_argument("virtual board: sensor '" + options_.sensor +
                                  "' (known: hmc5983, future)");
    }
    options_.wide.spec = sensors::SensorSpecByName(options_.sensor);
    if (options_.wide_host_clock) {
      const double realtime_s =
          1e-6 * static_cast<double>(std::chrono::duration_cast<std::chrono::microseconds>(
                                         std::chrono::system_clock::now().time_since_epoch())
                                         .count());
      options_.wide.time_offset_s = realtime_s - clock_.Now_s();
    }
    wide_ = std::make_unique<SimWideSensors>(&clock_, f, options_.wide);
  }
}

VirtualBoard::~VirtualBoard() = default;

void VirtualBoard::Run(Pty* pty, const std::atomic<bool>& stop) {
  PtyPort port(pty, options_.faults);
  fw::Hal hal{bus_.get(), bus_.get(), &clock_, &port};
  fw::FirmwareConfig config;
  config.board.poll_interval_us = options_.poll_interval_us;
  config.board.self_test = options_.self_test;
  config.check_connection_while_streaming = true;
  config.connection_check_interval_us = 2000;  // notice a host leaving before the next opens
  fw::Firmware firmware(hal, config, wide_.get());
  // The firmware polls DRDY with short sleeps; the default 50 us timer slack would stretch
  // every one of them (and the frame period with them).
  ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
  firmware.Setup();
  while (!stop.load()) {
    firmware.Poll();
    frames_sent_.store(firmware.frames_sent());
  }
}

// ---------------------------------------------------------------------------------------------
// Scene

MagnetPose MagnetScene::PoseAt(double t_s) const {
  MagnetPose p = pose;
  if (circle_radius_m > 0.0 && circle_period_s > 0.0) {
    const double w = 2.0 * kPi * t_s / circle_period_s;
    p.position_m += circle_radius_m * Eigen::Vector3d(std::cos(w), std::sin(w), 0.0);
  }
  return p;
}

BoardFieldFn MakeMagnetSceneField(const Rig& rig, const MagnetScene& scene) {
  std::vector<SensorSite> sites = rig.sensors;
  const MagnetSpec magnet = rig.magnet;
  if (scene.coil_field_T.size() != 0 && scene.coil_field_T.size() != 3 * rig.num_sensors()) {
    throw std::invalid_argument("MakeMagnetSceneField: coil_field_T must have 3 x sensors rows");
  }
  return [sites, scene, magnet](int s, double t_s) -> Eigen::Vector3d {
    if (s < 0 || s >= static_cast<int>(sites.size())) return Eigen::Vector3d::Zero();
    const SensorSite& site = sites[static_cast<std::size_t>(s)];
    MagnetPose p = scene.PoseAt(t_s);
    p.direction.normalize();
    const Eigen::Vector3d b_magnet =
        scene.cylinder ? physics::CylinderMagnetField(magnet, p, site.position_m)
                       : physics::DipoleField(scene.moment_Am2 * p.direction, p.position_m,
                                              site.position_m);
    Eigen::Vector3d b = site.axes * (b_magnet + scene.background_T);
    if (scene.coil_field_T.size() != 0) b += scene.coil_field_T.segment<3>(3 * s);
    return b;
  };
}

// ---------------------------------------------------------------------------------------------
// Links

void CreateLink(const std::string& target, const std::string& link) {
  struct stat st {};
  if (::lstat(link.c_str(), &st) == 0) {
    if (!S_ISLNK(st.st_mode)) {
      throw std::runtime_error(link + " exists and is not a symlink; refusing to replace it");
    }
    ::unlink(link.c_str());
  }
  if (::symlink(target.c_str(), link.c_str()) != 0) {
    throw std::runtime_error("cannot create link " + link + ": " + std::strerror(errno));
  }
}

void RemoveLink(const std::string& target, const std::string& link) {
  char buf[PATH_MAX];
  const ssize_t n = ::readlink(link.c_str(), buf, sizeof buf - 1);
  if (n <= 0) return;
  buf[n] = '\0';
  if (target == buf) ::unlink(link.c_str());
}

}  // namespace magloc::hw
