#include "magloc/hw/sim_hmc5983.h"

#include <chrono>
#include <cmath>
#include <thread>

#include "magloc/core/units.h"
#include "magloc_fw/hmc5983.h"
#include "magloc_fw/sensor_board.h"

namespace magloc::hw {

namespace {
using fw::Register;

constexpr std::uint8_t Addr(Register r) { return static_cast<std::uint8_t>(r); }

// Output data rate of CRA bits 4:2 in Hz (continuous mode).
double ContinuousRateHz(std::uint8_t cra) {
  static const double kRates[8] = {0.75, 1.5, 3.0, 7.5, 15.0, 30.0, 75.0, 220.0};
  return kRates[(cra >> 2) & 7];
}

std::int64_t SteadyNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

std::uint32_t SimClock::Micros() {
  return static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(Now_s() * 1e6)));
}

RealTimeClock::RealTimeClock() : start_ns_(SteadyNs()) {}

double RealTimeClock::Now_s() { return 1e-9 * static_cast<double>(SteadyNs() - start_ns_); }

void RealTimeClock::DelayMicros(std::uint32_t us) {
  if (us > 0) std::this_thread::sleep_for(std::chrono::microseconds(us));
}

SimHmc5983::SimHmc5983(SimClock* clock, ChipFieldFn field, SimChipOptions options)
    : clock_(clock), field_(std::move(field)), options_(std::move(options)) {
  // Power-on defaults (datasheet): CRA 0x10, CRB 0x20, MR 0x01 (single; we report idle until
  // the first trigger), data 0, status 0.
  regs_[Addr(Register::kConfigA)] = 0x10;
  regs_[Addr(Register::kConfigB)] = 0x20;
  regs_[Addr(Register::kMode)] = fw::kModeIdle;
  regs_[Addr(Register::kIdentA)] = 'H';
  regs_[Addr(Register::kIdentB)] = '4';
  regs_[Addr(Register::kIdentC)] = '3';
}

void SimHmc5983::Select(bool selected) {
  if (selected && !selected_) {
    Update();
    byte_index_ = 0;
  }
  selected_ = selected;
}

std::uint8_t SimHmc5983::Exchange(std::uint8_t mosi) {
  if (!selected_) return 0xFF;
  if (byte_index_++ == 0) {
    reading_ = (mosi & fw::kSpiReadBit) != 0;
    auto_increment_ = (mosi & fw::kSpiAutoIncrementBit) != 0;
    pointer_ = mosi & fw::kSpiAddressMask;
    return 0x00;
  }
  const std::uint8_t address = pointer_;
  if (auto_increment_) pointer_ = static_cast<std::uint8_t>((pointer_ + 1) & fw::kSpiAddressMask);
  if (!reading_) {
    WriteRegister(address, mosi);
    return 0x00;
  }
  Update();
  const std::uint8_t value = regs_[address];
  if (address >= Addr(Register::kDataOutXMsb) && address <= Addr(Register::kDataOutYLsb)) {
    locked_ = true;
    regs_[Addr(Register::kStatus)] |= fw::kStatusLock;
    const unsigned bit = 1u << (address - Addr(Register::kDataOutXMsb));
    read_mask_ = static_cast<std::uint8_t>(read_mask_ | bit);
    if (read_mask_ == 0x3F) {
      locked_ = false;
      read_mask_ = 0;
      regs_[Addr(Register::kStatus)] &= static_cast<std::uint8_t>(~fw::kStatusLock);
      LatchPending();
    }
  }
  return value;
}

bool SimHmc5983::Drdy() {
  Update();
  return !measuring_;
}

void SimHmc5983::WriteRegister(std::uint8_t address, std::uint8_t value) {
  const double now = clock_->Now_s();
  if (address == Addr(Register::kConfigA) || address == Addr(Register::kConfigB)) {
    regs_[address] = value;
  } else if (address == Addr(Register::kMode)) {
    regs_[address] = value;
    // A mode write releases the data lock.
    locked_ = false;
    read_mask_ = 0;
    regs_[Addr(Register::kStatus)] &= static_cast<std::uint8_t>(~fw::kStatusLock);
    LatchPending();
    const std::uint8_t md = value & fw::kModeMask;
    if (md == fw::kModeSingle) {
      StartMeasurement(now);
    } else if (md == fw::kModeContinuous) {
      StartMeasurement(now);
      next_continuous_s_ = now + 1.0 / ContinuousRateHz(regs_[Addr(Register::kConfigA)]);
    } else {
      measuring_ = false;
    }
  }
  // Data, status and identification registers are read-only.
}

void SimHmc5983::StartMeasurement(double t_s) {
  measuring_ = true;
  done_at_s_ = t_s + options_.latency_s;
  regs_[Addr(Register::kStatus)] &= static_cast<std::uint8_t>(~fw::kStatusReady);
}

void SimHmc5983::Update() {
  const double now = clock_->Now_s();
  while (measuring_ && now >= done_at_s_) {
    const double t = done_at_s_;
    Complete(t);
    if ((regs_[Addr(Register::kMode)] & fw::kModeMask) == fw::kModeContinuous) {
      const double next = std::max(next_continuous_s_, t);
      next_continuous_s_ = next + 1.0 / ContinuousRateHz(regs_[Addr(Register::kConfigA)]);
      StartMeasurement(next);
      if (done_at_s_ > now) break;
    }
  }
}

void SimHmc5983::Complete(double t_s) {
  measuring_ = false;
  ++measurements_;
  const std::uint8_t cra = regs_[Addr(Register::kConfigA)];
  const std::uint8_t gain_code = regs_[Addr(Register::kConfigB)] >> fw::kCrbGainShift;
  const double lsb_per_gauss = fw::GainLsbPerGauss(gain_code);
  const Eigen::Vector3d b_gauss = field_(t_s) * kGaussPerTesla;
  const std::uint8_t bias = cra & fw::kCraBiasMask;
  // With a bias selected the chip makes a second acquisition with the strap driven and
  // reports the difference (datasheet "Self Test Operation"); either acquisition saturating
  // overflows the axis.
  Eigen::Vector3d strap = Eigen::Vector3d::Zero();
  if (bias == fw::kCraBiasPositive) strap = options_.bias_gauss;
  if (bias == fw::kCraBiasNegative) strap = -options_.bias_gauss;
  const bool biased = bias == fw::kCraBiasPositive || bias == fw::kCraBiasNegative;
  auto in_range = [](double c) { return c >= fw::kMinValidCount && c <= fw::kMaxValidCount; };
  for (int a = 0; a < 3; ++a) {
    const double external = std::round(b_gauss[a] * lsb_per_gauss);
    const double with_strap = std::round((b_gauss[a] + strap[a]) * lsb_per_gauss);
    const double c = biased ? with_strap - external : external;
    const bool ok = in_range(external) && in_range(with_strap) && in_range(c);
    last_counts_[static_cast<std::size_t>(a)] =
        ok ? static_cast<std::int16_t>(c) : fw::kOverflowCode;
  }
  // Register order X, Z, Y.
  const std::int16_t order[3] = {last_counts_[0], last_counts_[2], last_counts_[1]};
  for (int k = 0; k < 3; ++k) {
    const auto u = static_cast<std::uint16_t>(order[k]);
    pending_data_[static_cast<std::size_t>(2 * k)] = static_cast<std::uint8_t>(u >> 8);
    pending_data_[static_cast<std::size_t>(2 * k + 1)] = static_cast<std::uint8_t>(u & 0xFF);
  }
  pending_ = true;
  if (!locked_) LatchPending();
  if ((regs_[Addr(Register::kMode)] & fw::kModeMask) == fw::kModeSingle) {
    regs_[Addr(Register::kMode)] = static_cast<std::uint8_t>(
        (regs_[Addr(Register::kMode)] & ~fw::kModeMask) | fw::kModeIdle);
  }
}

void SimHmc5983::LatchPending() {
  if (!pending_) return;
  for (std::size_t k = 0; k < 6; ++k) regs_[Addr(Register::kDataOutXMsb) + k] = pending_data_[k];
  pending_ = false;
  regs_[Addr(Register::kStatus)] |= fw::kStatusReady;
}

SimSensorBus::SimSensorBus(SimClock* clock, std::function<Eigen::Vector3d(int, double)> chip_field,
                           SimChipOptions options, std::vector<int> absent) {
  cs_owner_.fill(-1);
  drdy_owner_.fill(-1);
  for (int i = 0; i < fw::kNumSensors; ++i) {
    bool fitted = true;
    for (int a : absent) fitted = fitted && a != i;
    if (fitted) {
      chips_.push_back(std::make_unique<SimHmc5983>(
          clock, [chip_field, i](double t) { return chip_field(i, t); }, options));
    } else {
      chips_.push_back(nullptr);
    }
    cs_owner_[fw::kCsPins[i]] = i;
    drdy_owner_[fw::kDrdyPins[i]] = i;
  }
}

void SimSensorBus::Transfer(const std::uint8_t* tx, std::uint8_t* rx, std::size_t n) {
  for (std::size_t k = 0; k < n; ++k) {
    std::uint8_t miso = 0xFF;  // pulled up when nobody drives it
    for (auto& chip : chips_) {
      if (chip) miso &= chip->Exchange(tx[k]);  // unselected chips return 0xFF
    }
    if (rx) rx[k] = miso;
  }
  spi_bytes_ += n;
}

void SimSensorBus::SetMode(std::uint8_t, fw::PinMode) {}

void SimSensorBus::Write(std::uint8_t pin, bool high) {
  const int i = cs_owner_[pin];
  SimHmc5983* c = i >= 0 ? chips_[static_cast<std::size_t>(i)].get() : nullptr;
  if (c) c->Select(!high);
}

bool SimSensorBus::Read(std::uint8_t pin) {
  const int i = drdy_owner_[pin];
  SimHmc5983* c = i >= 0 ? chips_[static_cast<std::size_t>(i)].get() : nullptr;
  if (c) return c->Drdy();
  return true;  // internal pull-up
}

}  // namespace magloc::hw
