#include "magloc_fw/sensor_board.h"

namespace magloc {
namespace fw {

const uint8_t kCsPins[kNumSensors] = {22, 26, 30, 34, 23, 27, 31, 35,
                                      39, 43, 47, 51, 38, 42, 46, 50};
const uint8_t kDrdyPins[kNumSensors] = {24, 28, 32, 36, 25, 29, 33, 37,
                                        41, 45, 49, 53, 40, 44, 48, 52};

SensorBoard::SensorBoard(SpiBus* spi, Gpio* gpio, Clock* clock, const SensorBoardConfig& config)
    : spi_(spi), gpio_(gpio), clock_(clock), config_(config) {
  for (int i = 0; i < kNumSensors; ++i) chips_[i] = Hmc5983(spi_, gpio_, kCsPins[i], kDrdyPins[i]);
}

int SensorBoard::Begin() {
  // All chip selects high first, so no chip listens while another is addressed.
  for (int i = 0; i < kNumSensors; ++i) chips_[i].Begin();
  present_mask_ = 0;
  triggered_mask_ = 0;
  int n = 0;
  for (int i = 0; i < kNumSensors; ++i) {
    self_test_[i] = SelfTestResult();
    if (!chips_[i].Identify()) continue;
    chips_[i].Configure(config_.config_a, config_.gain_code);
    present_mask_ = static_cast<uint16_t>(present_mask_ | (1u << i));
    ++n;
  }
  if (config_.self_test) RunSelfTest();
  return n;
}

int SensorBoard::RunSelfTest() {
  int failed = 0;
  for (int i = 0; i < kNumSensors; ++i) {
    self_test_[i] = SelfTestResult();
    if (!present(i)) continue;
    self_test_[i] = chips_[i].SelfTest(clock_, config_.self_test_timeout_us);
    if (!self_test_[i].passed) ++failed;
  }
  triggered_mask_ = 0;
  return failed;
}

void SensorBoard::TriggerAll() {
  for (int i = 0; i < kNumSensors; ++i) {
    if (!present(i)) continue;
    chips_[i].TriggerSingle();
  }
  triggered_mask_ = present_mask_;
}

uint16_t SensorBoard::WaitAllReady() {
  // A chip is ready once its DRDY has been seen low and then high since it was triggered.
  uint16_t seen_low = 0;
  uint16_t ready = static_cast<uint16_t>(~triggered_mask_);
  const uint32_t t0 = clock_->Micros();
  for (;;) {
    for (int i = 0; i < kNumSensors; ++i) {
      const uint16_t bit = static_cast<uint16_t>(1u << i);
      if (ready & bit) continue;
      if (!chips_[i].DrdyHigh()) {
        seen_low = static_cast<uint16_t>(seen_low | bit);
      } else if (seen_low & bit) {
        ready = static_cast<uint16_t>(ready | bit);
      }
    }
    if (ready == 0xFFFF) break;
    if (static_cast<uint32_t>(clock_->Micros() - t0) > config_.ready_timeout_us) break;
    if (config_.poll_interval_us > 0) clock_->DelayMicros(config_.poll_interval_us);
  }
  const uint16_t timed_out = static_cast<uint16_t>(~ready);
  for (int i = 0; i < kNumSensors; ++i) {
    if (timed_out & (1u << i)) ++ready_timeouts_;
  }
  triggered_mask_ = 0;
  return timed_out;
}

void SensorBoard::ReadAll(int16_t counts[kNumSensors][3], bool retrigger) {
  for (int i = 0; i < kNumSensors; ++i) {
    if (!present(i)) {
      counts[i][0] = counts[i][1] = counts[i][2] = kOverflowCode;
      continue;
    }
    chips_[i].ReadCounts(counts[i]);
    if (retrigger) chips_[i].TriggerSingle();
  }
  if (retrigger) triggered_mask_ = present_mask_;
}

void SensorBoard::Snapshot(int16_t counts[kNumSensors][3]) {
  TriggerAll();
  WaitAllReady();
  ReadAll(counts, false);
}

bool SensorBoard::ReadOne(int i, int16_t xyz[3]) {
  if (i < 0 || i >= kNumSensors || !present(i)) {
    xyz[0] = xyz[1] = xyz[2] = kOverflowCode;
    return false;
  }
  return chips_[i].MeasureBlocking(clock_, config_.ready_timeout_us, xyz);
}

}  // namespace fw
}  // namespace magloc
