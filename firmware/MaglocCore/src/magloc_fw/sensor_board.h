// The 16-chip HMC5983 array of the thesis board: pin map (Table 3-3) and the single-read
// sequencing (section 3.6.1, "Operation"): order every chip into single-measurement mode, wait
// for each chip's DRDY to toggle (low, then high), read all six data registers of each.
// In streaming, each chip is re-triggered as soon as it has been read, so the next
// measurement runs while the frame goes out over USB (~160 Hz for 16 chips).
//
// A chip that fails identification ("H43") at Begin() is marked absent: it is never triggered
// and its axes are reported as the overflow code -4096, so the PC leaves them out of every fit.
#pragma once

#include <stdint.h>

#include "magloc_fw/frame.h"
#include "magloc_fw/hal.h"
#include "magloc_fw/hmc5983.h"

namespace magloc {
namespace fw {

constexpr int kNumSensors = kFrameSensors;
/// Table 3-3: chip-select and data-ready pins (Arduino Due digital IO) of sensors 0..15.
extern const uint8_t kCsPins[kNumSensors];
extern const uint8_t kDrdyPins[kNumSensors];

struct SensorBoardConfig {
  uint8_t gain_code = kDefaultGainCode;
  uint8_t config_a = kCraAverage1 | kCraRate220Hz;
  /// Longest wait for one chip's DRDY toggle before reading it anyway (and counting it).
  uint32_t ready_timeout_us = 20000;
  /// Pause between DRDY polls (0 on the Due: busy-poll; > 0 on a host to spare the CPU).
  uint32_t poll_interval_us = 0;
  /// Run the bias-strap self-test on every chip at Begin().
  bool self_test = false;
  /// Longest wait for one self-test measurement (8-sample average, two acquisitions each).
  uint32_t self_test_timeout_us = 250000;
};

class SensorBoard {
 public:
  SensorBoard(SpiBus* spi, Gpio* gpio, Clock* clock, const SensorBoardConfig& config);

  /// Sets up pins, identifies and configures every chip. Returns the number present.
  int Begin();

  bool present(int i) const { return (present_mask_ >> i) & 1u; }
  uint16_t present_mask() const { return present_mask_; }
  /// The last self-test of chip i (ran == false if none has run or the chip is absent).
  const SelfTestResult& self_test(int i) const { return self_test_[i]; }
  /// Runs the bias-strap self-test on every present chip now (command 19). Returns how many
  /// failed.
  int RunSelfTest();
  Hmc5983& chip(int i) { return chips_[i]; }
  const SensorBoardConfig& config() const { return config_; }

  /// Orders every present chip into single-measurement mode.
  void TriggerAll();
  /// Waits until every triggered chip's DRDY has toggled (or timed out). Returns the mask of
  /// chips that timed out.
  uint16_t WaitAllReady();
  /// Reads every chip (absent ones as -4096); with `retrigger`, re-triggers each chip right
  /// after reading it (streaming).
  void ReadAll(int16_t counts[kNumSensors][3], bool retrigger);
  /// One complete snapshot: trigger all, wait, read all (command 17).
  void Snapshot(int16_t counts[kNumSensors][3]);
  /// One measurement of one chip (commands 0..15). False if absent or timed out.
  bool ReadOne(int i, int16_t xyz[3]);

  uint32_t ready_timeouts() const { return ready_timeouts_; }

 private:
  SpiBus* spi_;
  Gpio* gpio_;
  Clock* clock_;
  SensorBoardConfig config_;
  Hmc5983 chips_[kNumSensors];
  SelfTestResult self_test_[kNumSensors];
  uint16_t present_mask_ = 0;
  uint16_t triggered_mask_ = 0;
  uint32_t ready_timeouts_ = 0;
};

}  // namespace fw
}  // namespace magloc
