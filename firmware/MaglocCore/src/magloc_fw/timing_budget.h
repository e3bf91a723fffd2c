// The timing budget of the sensor-array firmware on the Arduino Due (thesis section 3.6.1:
// snapshots of all 16 chips at about 160 Hz). Numbers only; the sketch checks the clock ones
// against the real SAM core (F_CPU, the SPI library's divider), the host test
// firmware_timing_test checks the byte counts and the loop time against the code running on
// simulated chips, and firmware/README.md ("Timing budget") explains them.
//
//   SPI     MCK 84 MHz; SPISettings(8 MHz) -> divider 84e6 / (8e6 + 1) + 1 = 11 -> SCK 7.636 MHz;
//           DLYBCT(1) = 32 MCK between bytes: 1.43 us per byte on the wire.
//   Bytes   per chip and streamed frame: read burst 1 + 6, re-trigger 2 = 9; 16 chips: 144 bytes
//           in 32 transactions = 206 us of SPI wire time per frame.
//   Frame   160 Hz -> 6250 us; the chip's single measurement takes ~6000 us, which overlaps the
//           USB transfer but not the read-out: period = conversion + read-all. The 250 us left
//           cover the 206 us of wire time and the per-transaction software overhead.
//   USB     107 bytes per frame x 160 Hz = 17 120 B/s, in one SerialUSB.write per frame; the
//           Due's native CDC port moves ~850 kB/s at ~0.2 ms per write of up to 512 bytes
//           (measured by the Arduino community), so the link runs at ~2 % of capacity.
#pragma once

#include <stdint.h>

#include "magloc_fw/frame.h"

namespace magloc {
namespace fw {
namespace budget {

constexpr uint32_t kCpuHz = 84000000;         ///< SAM3X8E master clock (boards.txt f_cpu).
constexpr uint32_t kSpiRequestedHz = 8000000;  ///< HMC5983 maximum SPI clock (datasheet).
/// The SAM SPI library's SPISettings: div = F_CPU / (clock + 1) + 1; SCK = MCK / div.
constexpr uint32_t kSpiDivider = kCpuHz / (kSpiRequestedHz + 1) + 1;
constexpr uint32_t kSpiClockHz = kCpuHz / kSpiDivider;
/// SPI_CSR_DLYBCT(1) in SPISettings: 32 MCK cycles between consecutive bytes.
constexpr uint32_t kSpiInterByteCycles = 32;
/// One byte on the wire: 8 SCK periods plus the inter-byte delay (ns, rounded down).
constexpr uint32_t kSpiByteNs = static_cast<uint32_t>(
    (1000000000ull * (8u * kSpiDivider + kSpiInterByteCycles)) / kCpuHz);

constexpr uint32_t kReadBurstBytes = 1 + 6;  ///< Address byte + the six data registers.
constexpr uint32_t kTriggerBytes = 2;        ///< Mode register := single measurement.
constexpr uint32_t kBytesPerChipPerFrame = kReadBurstBytes + kTriggerBytes;
constexpr uint32_t kBytesPerFrame = kFrameSensors * kBytesPerChipPerFrame;
constexpr uint32_t kTransactionsPerFrame = 2 * kFrameSensors;
constexpr uint32_t kSpiWireUsPerFrame = kBytesPerFrame * kSpiByteNs / 1000;

constexpr uint32_t kFrameRateHz = 160;                        ///< The thesis's snapshot rate.
constexpr uint32_t kFramePeriodUs = 1000000 / kFrameRateHz;   ///< 6250
constexpr uint32_t kConversionUs = 6000;  ///< HMC5983 single measurement (datasheet, ~6 ms).
/// What the read-out of 16 chips may take for the stream to keep 160 Hz.
constexpr uint32_t kReadAllBudgetUs = kFramePeriodUs - kConversionUs;

constexpr uint32_t kUsbBytesPerSecond = static_cast<uint32_t>(kFrameBytes) * kFrameRateHz;
constexpr uint32_t kUsbCdcBytesPerSecond = 850000;  ///< Due native port, measured (approx.).
constexpr uint32_t kUsbWriteUs = 200;  ///< One SerialUSB.write of <= 512 bytes (measured).

static_assert(kSpiDivider == 11, "SPISettings(8 MHz) divides 84 MHz by 11");
static_assert(kSpiWireUsPerFrame < kReadAllBudgetUs,
              "16 chips must be read within the frame period left by the conversion");
static_assert(kUsbWriteUs < kConversionUs, "the USB write must hide behind the conversion");
static_assert(kUsbBytesPerSecond * 20 < kUsbCdcBytesPerSecond,
              "the stream must use under 5 % of the USB CDC throughput");

}  // namespace budget
}  // namespace fw
}  // namespace magloc
