// The wide frame (magloc_fw/frame.h) against hand-built bytes from the layout table: the
// builder's offsets, the CRC's check value, the decoder's round trip, streams that mix both
// kinds with garbage and damage (every byte accounted for), and the conversion with the
// frame's own LSB. Also BoardClockMap (the board's clock on the host's) on synthetic delays.
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "magloc/hw/frame_decoder.h"
#include "magloc/hw/hardware_sensor_array.h"
#include "magloc_fw/frame.h"

namespace magloc::hw {
namespace {

using Bytes = std::vector<std::uint8_t>;

std::int32_t WideCount(int seed, int s, int a) {
  // Spans the future sensor's +-2e6 counts, both signs, and values beyond 16 bits.
  return static_cast<std::int32_t>((seed * 7919 + 1000 * s + 97 * a) % 4000001) - 2000000;
}

void PutBe(Bytes* b, std::uint32_t v, int n) {
  for (int i = n - 1; i >= 0; --i) b->push_back(static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF));
}

// CRC-16/CCITT-FALSE written out bit by bit (not the firmware's function).
std::uint16_t Crc(const Bytes& b, std::size_t n) {
  std::uint32_t crc = 0xFFFF;
  for (std::size_t i = 0; i < n; ++i) {
    for (int bit = 7; bit >= 0; --bit) {
      const bool in = ((b[i] >> bit) & 1) != 0;
      const bool top = (crc & 0x8000) != 0;
      crc = (crc << 1) & 0xFFFF;
      if (in != top) crc ^= 0x1021;
    }
  }
  return static_cast<std::uint16_t>(crc);
}

// A wide frame built by hand from the layout table.
Bytes HandWide(int seed, std::uint32_t sequence = 7, std::uint32_t end_us = 123456789) {
  Bytes b = {'W', 'I', 'D', 'E', 1, 1, 16, 0};
  PutBe(&b, sequence, 4);
  PutBe(&b, end_us, 4);
  PutBe(&b, 1000, 4);     // window_us
  PutBe(&b, 5000, 4);     // lsb_pT
  PutBe(&b, 2000000, 4);  // max_count
  for (int s = 0; s < 16; ++s) {
    for (int a = 0; a < 3; ++a) PutBe(&b, static_cast<std::uint32_t>(WideCount(seed, s, a)), 4);
  }
  PutBe(&b, Crc(b, b.size()), 2);
  for (char c : std::string("STOP\n")) b.push_back(static_cast<std::uint8_t>(c));
  b.push_back(0);
  return b;
}

Bytes HandThesis(int seed) {
  Bytes b = {'S', 'T', 'A', 'R', 'T'};
  for (int s = 0; s < 16; ++s) {
    for (int a = 0; a < 3; ++a)
      PutBe(&b, static_cast<std::uint16_t>(seed * 50 + 3 * s + a - 900), 2);
  }
  for (char c : std::string("STOP\n")) b.push_back(static_cast<std::uint8_t>(c));
  b.push_back(0);
  return b;
}

Bytes Cat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

std::vector<RawFrame> Decode(FrameDecoder* d, const Bytes& b) {
  std::vector<RawFrame> out;
  d->Feed(b.data(), b.size(), [&](const RawFrame& f) { out.push_back(f); });
  return out;
}

std::uint64_t Accounted(const FrameDecoder& d) {
  const DecoderCounters& c = d.counters();
  return c.frames * fw::kFrameBytes + c.wide_frames * fw::kWideFrameBytes + c.preamble_bytes +
         c.garbage_bytes + d.pending_bytes();
}

TEST(WideFrame, CrcCheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(fw::Crc16Ccitt(reinterpret_cast<const std::uint8_t*>(s), 9), 0x29B1);
}

TEST(WideFrame, BuilderMatchesTheLayoutTable) {
  const Bytes hand = HandWide(3, 7, 123456789);
  ASSERT_EQ(hand.size(), 228u);
  std::int32_t counts[16][3];
  for (int s = 0; s < 16; ++s) {
    for (int a = 0; a < 3; ++a) counts[s][a] = WideCount(3, s, a);
  }
  fw::WideFrameHeader h{fw::WideSensorKind::kFuture, 7, 123456789, 1000, 5000, 2000000};
  Bytes built(fw::kWideFrameBytes);
  EXPECT_EQ(fw::BuildWideFrame(h, counts, built.data()), 228u);
  EXPECT_EQ(built, hand);
}

TEST(WideFrame, ThesisBuilderUnchanged) {
  // The default path's bytes: the 107-byte frame of section 3.6.1, byte for byte.
  std::int16_t counts[16][3];
  for (int s = 0; s < 16; ++s) {
    for (int a = 0; a < 3; ++a) counts[s][a] = static_cast<std::int16_t>(2 * 50 + 3 * s + a - 900);
  }
  Bytes built(fw::kFrameBytes);
  EXPECT_EQ(fw::BuildFrame(counts, built.data()), 107u);
  EXPECT_EQ(built, HandThesis(2));
}

TEST(WideFrame, RoundTrip) {
  FrameDecoder d;
  const auto frames = Decode(&d, HandWide(5, 42, 0xFFFFFF00u));
  ASSERT_EQ(frames.size(), 1u);
  const RawFrame& f = frames[0];
  EXPECT_EQ(f.kind, FrameKind::kWide);
  EXPECT_EQ(f.sensor_kind, fw::WideSensorKind::kFuture);
  EXPECT_EQ(f.sequence, 42u);
  EXPECT_EQ(f.window_end_us, 0xFFFFFF00u);
  EXPECT_EQ(f.window_us, 1000u);
  EXPECT_EQ(f.lsb_pT, 5000u);
  EXPECT_EQ(f.max_count, 2000000);
  for (int s = 0; s < 16; ++s) {
    for (int a = 0; a < 3; ++a) EXPECT_EQ(f.counts[s][a], WideCount(5, s, a));
  }
  EXPECT_EQ(d.counters().wide_frames, 1u);
  EXPECT_EQ(d.counters().frames, 0u);
  EXPECT_EQ(d.counters().faults(), 0u);
  EXPECT_EQ(Accounted(d), 228u);
}

TEST(WideFrame, MixedKindsWithGarbageAreAllFoundAndCounted) {
  FrameDecoder d;
  const Bytes b = Cat({{'h', 'i', '\n'},
                       HandThesis(1),
                       HandWide(1),
                       {'x', 'W', 'I', 'S'},
                       HandWide(2),
                       HandThesis(2),
                       {'S', 'T', 'W', 'I', 'D'},
                       HandThesis(3),
                       HandWide(3)});
  const auto frames = Decode(&d, b);
  ASSERT_EQ(frames.size(), 6u);
  const FrameKind order[6] = {FrameKind::kThesis, FrameKind::kWide,   FrameKind::kWide,
                              FrameKind::kThesis, FrameKind::kThesis, FrameKind::kWide};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(frames[i].kind, order[i]) << i;
  EXPECT_EQ(frames[2].counts[15][2], WideCount(2, 15, 2));
  const DecoderCounters& c = d.counters();
  EXPECT_EQ(c.frames, 3u);
  EXPECT_EQ(c.wide_frames, 3u);
  EXPECT_EQ(c.preamble_bytes, 3u);
  EXPECT_EQ(c.garbage_bytes, 9u);
  EXPECT_EQ(c.truncated_frames + c.bad_stop + c.bad_terminator + c.bad_checksum, 0u);
  EXPECT_EQ(Accounted(d), b.size());
}

TEST(WideFrame, DamagedWideFramesAreRejectedByKind) {
  Bytes crc = HandWide(1);
  crc[100] ^= 0x10;  // a data byte: only the CRC can tell
  Bytes stop = HandWide(2);
  stop[223] = 'X';
  Bytes term = HandWide(3);
  term[227] = 1;
  Bytes header = HandWide(4);
  header[6] = 15;  // 15 sensors, with a CRC that matches it
  const std::uint16_t c = Crc(header, 220);
  header[220] = static_cast<std::uint8_t>(c >> 8);
  header[221] = static_cast<std::uint8_t>(c & 0xFF);
  FrameDecoder d;
  const Bytes b = Cat({HandWide(0), crc, stop, term, header, HandWide(5)});
  const auto frames = Decode(&d, b);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[1].counts[0][0], WideCount(5, 0, 0));
  const DecoderCounters& k = d.counters();
  EXPECT_EQ(k.bad_checksum, 1u);
  EXPECT_EQ(k.bad_stop, 1u);
  EXPECT_EQ(k.bad_terminator, 1u);
  EXPECT_EQ(k.bad_header, 1u);
  EXPECT_EQ(k.garbage_bytes, 4u * 228u);
  EXPECT_EQ(Accounted(d), b.size());
}

TEST(WideFrame, ThesisFramesInsideACutWideFrameAreDelivered) {
  // A wide frame cut after its marker and 20 bytes, then two thesis frames and a wide one:
  // the 228 bytes the decoder waits for hold both thesis frames whole.
  Bytes cut = HandWide(1);
  cut.resize(24);
  FrameDecoder d;
  const Bytes b = Cat({HandThesis(0), cut, HandThesis(1), HandThesis(2), HandWide(2)});
  std::vector<RawFrame> frames;
  for (std::uint8_t x : b) {
    RawFrame f;
    if (!d.Push(x, &f)) continue;
    frames.push_back(f);
    while (d.Pop(&f)) frames.push_back(f);
  }
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_EQ(frames[1].kind, FrameKind::kThesis);
  EXPECT_EQ(frames[2].kind, FrameKind::kThesis);
  EXPECT_EQ(frames[3].kind, FrameKind::kWide);
  EXPECT_EQ(d.counters().truncated_frames, 1u);
  EXPECT_EQ(d.counters().garbage_bytes, 24u);
  EXPECT_EQ(Accounted(d), b.size());
}

TEST(WideFrame, SeededDamageKeepsTheBooks) {
  // Random streams of both kinds with flips, cuts and junk: every byte accounted for, every
  // intact frame found, in order.
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    std::mt19937_64 rng(seed);
    Bytes stream;
    std::vector<int> intact;  // ids of intact frames, in order
    for (int i = 0; i < 400; ++i) {
      const bool wide = rng() % 2 == 0;
      Bytes f = wide ? HandWide(i, static_cast<std::uint32_t>(i)) : HandThesis(i % 40);
      const int r = static_cast<int>(rng() % 10);
      if (r == 0) {
        f[rng() % f.size()] ^= static_cast<std::uint8_t>(1 + rng() % 255);
      } else if (r == 1) {
        f.resize(rng() % f.size());
      } else {
        intact.push_back(wide ? i : -1);
      }
      if (rng() % 8 == 0) {
        for (int k = 0, n = static_cast<int>(rng() % 30); k < n; ++k) {
          stream.push_back(static_cast<std::uint8_t>(rng()));
        }
      }
      stream.insert(stream.end(), f.begin(), f.end());
    }
    FrameDecoder d;
    std::vector<int> got;
    std::size_t pos = 0;
    while (pos < stream.size()) {
      const std::size_t n = std::min<std::size_t>(1 + rng() % 300, stream.size() - pos);
      d.Feed(stream.data() + pos, n, [&](const RawFrame& f) {
        got.push_back(f.kind == FrameKind::kWide ? static_cast<int>(f.sequence) : -1);
      });
      pos += n;
    }
    EXPECT_EQ(Accounted(d), stream.size()) << "seed " << seed;
    // Intact wide frames are found in order (a flipped data byte cannot pass the CRC, so no
    // damaged wide frame is among them); thesis frames have no checksum and are not matched.
    std::vector<int> want_wide, got_wide;
    for (int id : intact) {
      if (id >= 0) want_wide.push_back(id);
    }
    for (int id : got) {
      if (id >= 0) got_wide.push_back(id);
    }
    EXPECT_EQ(got_wide, want_wide) << "seed " << seed;
  }
}

TEST(WideFrame, ConvertsWithItsOwnLsbAndLimit) {
  RawFrame raw;
  raw.kind = FrameKind::kWide;
  raw.lsb_pT = 5000;  // 0.05 mG
  raw.max_count = 2000000;
  raw.counts[0] = {20000, 20000, 20000};          // 1 G on each sensor axis
  raw.counts[1] = {-2000002, 2000000, -2000001};  // overflow code, highest, lowest valid
  raw.counts[2] = {2000001, 70000, 0};
  sensors::SensorFrame f;
  ConversionCounters c;
  ConvertFrame(raw, 230.0, &f, &c);  // the 230 is for thesis frames; ignored here
  EXPECT_NEAR(f.field_T[0], 1e-4, 1e-15);
  EXPECT_NEAR(f.field_T[1], -1e-4, 1e-15);
  EXPECT_NEAR(f.field_T[2], -1e-4, 1e-15);
  EXPECT_FALSE(f.valid[3]);
  EXPECT_TRUE(f.valid[4]);
  EXPECT_NEAR(f.field_T[4], -100e-4, 1e-12);
  EXPECT_TRUE(f.valid[5]);
  EXPECT_FALSE(f.valid[6]);
  EXPECT_NEAR(f.field_T[7], -3.5e-4, 1e-15);
  EXPECT_EQ(c.overflow_axes, 1u);
  EXPECT_EQ(c.out_of_range_axes, 1u);
}

TEST(BoardClockMap, FollowsTheSmallestDelayAndWraps) {
  // Board clock = host - 5 s, starting 10 ms before the uint32 wrap; delays 40 us + an
  // exponential tail; one frame every 1 ms.
  std::mt19937_64 rng(3);
  std::exponential_distribution<double> tail(1.0 / 300.0);
  BoardClockMap map;
  const std::int64_t host0 = 1'800'000'000'000'000;
  const std::uint32_t board0 = 0xFFFFFFFFu - 10000u;
  double worst_late = 0.0;
  for (int k = 0; k < 5000; ++k) {
    const std::uint32_t board = board0 + static_cast<std::uint32_t>(1000 * k);
    const std::int64_t true_host = host0 + 1000 * k;
    const std::int64_t arrival = true_host + 40 + std::llround(tail(rng));
    const std::int64_t mapped = map.Observe(board, arrival);
    EXPECT_GE(mapped, true_host) << "never before the truth: the bound is one-sided";
    if (k > 100) worst_late = std::max(worst_late, static_cast<double>(mapped - true_host));
  }
  // After the first frames the map sits within the smallest delay (40 us) plus the drift
  // allowance (100 ppm: 0.1 us a frame) accumulated between the frames that come close to it
  // (with a 300 us mean tail, about one in 30 is within 10 us of the minimum).
  EXPECT_GE(worst_late, 40.0);
  EXPECT_LT(worst_late, 40.0 + 15.0) << "mapped late by up to " << worst_late << " us";
  EXPECT_EQ(map.restarts(), 0u);
  map.Observe(5, host0 + 10'000'000);  // a board that reset
  EXPECT_EQ(map.restarts(), 1u);
}

}  // namespace
}  // namespace magloc::hw
