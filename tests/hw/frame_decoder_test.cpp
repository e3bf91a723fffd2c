// The PC frame decoder against hand-built byte streams: good frames, every malformed kind,
// resynchronisation, and the conversion to tesla on board axes (eq. 3-3).
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "magloc/hw/frame_decoder.h"

namespace magloc::hw {
namespace {

using Bytes = std::vector<std::uint8_t>;

std::int16_t Expected(int seed, int s, int a) {
  return static_cast<std::int16_t>(seed * 100 + 10 * s + a - 500);
}

// A frame built by hand from the protocol text (not with the firmware's builder).
Bytes HandFrame(int seed) {
  Bytes b = {'S', 'T', 'A', 'R', 'T'};
  for (int s = 0; s < 16; ++s) {
    for (int a = 0; a < 3; ++a) {
      const auto v = static_cast<std::uint16_t>(Expected(seed, s, a));
      b.push_back(static_cast<std::uint8_t>(v >> 8));
      b.push_back(static_cast<std::uint8_t>(v & 0xFF));
    }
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

Bytes Text(const std::string& s) { return Bytes(s.begin(), s.end()); }

std::vector<RawFrame> Decode(FrameDecoder* d, const Bytes& b) {
  std::vector<RawFrame> out;
  d->Feed(b.data(), b.size(), [&](const RawFrame& f) { out.push_back(f); });
  return out;
}

TEST(FrameDecoder, GoodFrame) {
  const Bytes f = HandFrame(3);
  ASSERT_EQ(f.size(), 107u);
  FrameDecoder d;
  const auto frames = Decode(&d, f);
  ASSERT_EQ(frames.size(), 1u);
  for (int s = 0; s < 16; ++s) {
    for (int a = 0; a < 3; ++a) EXPECT_EQ(frames[0].counts[s][a], Expected(3, s, a));
  }
  EXPECT_EQ(d.counters().frames, 1u);
  EXPECT_EQ(d.counters().faults(), 0u);
  EXPECT_EQ(d.pending_bytes(), 0u);
}

TEST(FrameDecoder, ByteByByteAndBackToBack) {
  const Bytes b = Cat({HandFrame(1), HandFrame(2), HandFrame(3)});
  FrameDecoder d;
  std::vector<RawFrame> frames;
  for (std::uint8_t x : b) {
    RawFrame f;
    if (d.Push(x, &f)) frames.push_back(f);
  }
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[2].counts[15][2], Expected(3, 15, 2));
  EXPECT_EQ(d.counters().faults(), 0u);
}

TEST(FrameDecoder, GreetingIsPreambleNotFault) {
  FrameDecoder d;
  const Bytes b = Cat({Text("magloc sensor array\nready\nSTA"), HandFrame(1)});
  ASSERT_EQ(Decode(&d, b).size(), 1u);
  EXPECT_EQ(d.counters().preamble_bytes, 29u);
  EXPECT_EQ(d.counters().faults(), 0u);
}

TEST(FrameDecoder, GarbageBetweenFramesIsCountedExactly) {
  FrameDecoder d;
  const Bytes b = Cat({HandFrame(1), Text("xxSTARxSTx"), HandFrame(2)});
  ASSERT_EQ(Decode(&d, b).size(), 2u);
  EXPECT_EQ(d.counters().garbage_bytes, 10u);
  EXPECT_EQ(d.counters().truncated_frames, 0u);
}

TEST(FrameDecoder, TruncatedFrameThenGoodFrame) {
  FrameDecoder d;
  Bytes cut = HandFrame(1);
  cut.resize(60);
  const Bytes b = Cat({HandFrame(0), cut, HandFrame(2)});
  const auto frames = Decode(&d, b);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[1].counts[0][0], Expected(2, 0, 0));
  EXPECT_EQ(d.counters().truncated_frames, 1u);
  EXPECT_EQ(d.counters().garbage_bytes, 60u);
  EXPECT_EQ(d.counters().bad_stop + d.counters().bad_terminator, 0u);
}

TEST(FrameDecoder, BadStopMarker) {
  FrameDecoder d;
  Bytes bad = HandFrame(1);
  bad[103] = 'X';  // "STXP\n"
  const auto frames = Decode(&d, Cat({HandFrame(0), bad, HandFrame(2)}));
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(d.counters().bad_stop, 1u);
  EXPECT_EQ(d.counters().garbage_bytes, 107u);
}

TEST(FrameDecoder, MissingTerminator) {
  FrameDecoder d;
  Bytes bad = HandFrame(1);
  bad[106] = '!';
  const auto frames = Decode(&d, Cat({HandFrame(0), bad, HandFrame(2)}));
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(d.counters().bad_terminator, 1u);
}

TEST(FrameDecoder, FrameTooLongOrTooShort) {
  FrameDecoder d;
  Bytes longer = HandFrame(1);
  longer.insert(longer.begin() + 50, 0x42);  // 108 bytes: STOP lands one byte late
  Bytes shorter = HandFrame(2);
  shorter.erase(shorter.begin() + 50);  // 106 bytes: STOP one byte early
  const auto frames = Decode(&d, Cat({HandFrame(0), longer, HandFrame(3), shorter, HandFrame(4)}));
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[1].counts[0][0], Expected(3, 0, 0));
  EXPECT_EQ(frames[2].counts[0][0], Expected(4, 0, 0));
  // The long frame misplaces STOP; the short one swallows the next frame's 'S' of "START".
  const DecoderCounters& c = d.counters();
  EXPECT_GE(c.bad_stop + c.bad_terminator + c.truncated_frames, 2u);
}

TEST(FrameDecoder, StartInsideDataIsNotConfused) {
  // Counts whose bytes spell "START" inside a good frame.
  Bytes f = HandFrame(1);
  const char* s = "START";
  for (int i = 0; i < 5; ++i) f[20 + i] = static_cast<std::uint8_t>(s[i]);
  FrameDecoder d;
  const auto frames = Decode(&d, Cat({f, HandFrame(2)}));
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(d.counters().faults(), 0u);
}

TEST(FrameDecoder, ResetDropsPartialFrame) {
  FrameDecoder d;
  Bytes half = HandFrame(1);
  half.resize(50);
  Decode(&d, Cat({HandFrame(0), half}));
  EXPECT_EQ(d.pending_bytes(), 50u);
  d.Reset();
  EXPECT_EQ(d.pending_bytes(), 0u);
  ASSERT_EQ(Decode(&d, HandFrame(2)).size(), 1u);
}

TEST(ConvertFrame, Eq33GainAndOverflow) {
  RawFrame raw;
  raw.counts[0] = {230, 230, 230};     // 1 G on each sensor axis
  raw.counts[1] = {-4096, 100, 2047};  // overflow on x
  raw.counts[2] = {-2048, 3000, -2049};
  sensors::SensorFrame f;
  ConversionCounters c;
  ConvertFrame(raw, 230.0, &f, &c);
  EXPECT_EQ(f.num_sensors, 16);
  EXPECT_DOUBLE_EQ(f.field_T[0], 1e-4);    // X_board = X_sensor
  EXPECT_DOUBLE_EQ(f.field_T[1], -1e-4);   // Y_board = -Y_sensor
  EXPECT_DOUBLE_EQ(f.field_T[2], -1e-4);   // Z_board = -Z_sensor
  EXPECT_FALSE(f.valid[3]);
  EXPECT_TRUE(f.valid[4]);
  EXPECT_NEAR(f.field_T[5], -2047.0 / 230.0 * 1e-4, 1e-15);
  EXPECT_TRUE(f.valid[6]);  // -2048 is the lowest valid count
  EXPECT_FALSE(f.valid[7]);
  EXPECT_FALSE(f.valid[8]);
  EXPECT_EQ(c.overflow_axes, 1u);
  EXPECT_EQ(c.out_of_range_axes, 2u);
  EXPECT_EQ(f.num_valid(), 45);
}

}  // namespace
}  // namespace magloc::hw
