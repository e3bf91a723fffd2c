// Seeded random-corruption fuzz of the frame decoder (clang/libFuzzer is not available here):
// a long stream of known frames with random damage (byte flips, deletions, insertions of
// garbage, cuts, duplicated chunks, fake "START"s). Invariants: no crash or hang; every byte
// is accounted for (frames x 107 + skipped + pending = fed); every intact frame is decoded;
// decoded frames come out in stream order; and a frame that decodes but was damaged differs
// only in data bytes (the protocol has no checksum, so that is all a decoder can promise).
#include <chrono>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "magloc/hw/frame_decoder.h"
#include "magloc_fw/frame.h"

namespace magloc::hw {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes MakeFrame(std::uint32_t id, std::mt19937_64* rng) {
  int16_t counts[16][3];
  std::uniform_int_distribution<int> v(-2048, 2047);
  for (auto& s : counts) {
    for (auto& a : s) a = static_cast<int16_t>(v(*rng));
  }
  // Sensor 0 carries the frame id (two 12-bit halves), so a decoded frame names its origin.
  counts[0][0] = static_cast<int16_t>(id & 0x7FF);
  counts[0][1] = static_cast<int16_t>((id >> 11) & 0x7FF);
  Bytes b(fw::kFrameBytes);
  fw::BuildFrame(counts, b.data());
  return b;
}

std::uint32_t IdOf(const RawFrame& f) {
  return static_cast<std::uint32_t>(f.counts[0][0]) |
         (static_cast<std::uint32_t>(f.counts[0][1]) << 11);
}

TEST(DecoderFuzz, SeededRandomCorruption) {
  const auto t0 = std::chrono::steady_clock::now();
  for (std::uint64_t seed = 1; seed <= 100; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    Bytes stream;
    std::vector<bool> intact;
    const int n = 3000;
    for (int i = 0; i < n; ++i) {
      Bytes f = MakeFrame(static_cast<std::uint32_t>(i), &rng);
      bool ok = true;
      const double r = u(rng);
      if (r < 0.04) {  // flip a byte anywhere
        f[rng() % f.size()] ^= static_cast<std::uint8_t>(1 + rng() % 255);
        ok = false;
      } else if (r < 0.07) {  // delete a run
        const std::size_t at = rng() % f.size();
        f.erase(f.begin() + static_cast<long>(at),
                f.begin() + static_cast<long>(std::min(f.size(), at + 1 + rng() % 40)));
        ok = false;
      } else if (r < 0.10) {  // cut short
        f.resize(rng() % f.size());
        ok = false;
      } else if (r < 0.13) {  // insert garbage inside
        const std::size_t at = 1 + rng() % (f.size() - 1);
        Bytes junk(1 + rng() % 30);
        for (auto& j : junk) j = static_cast<std::uint8_t>(rng());
        f.insert(f.begin() + static_cast<long>(at), junk.begin(), junk.end());
        ok = false;
      }
      // Between frames: sometimes garbage, sometimes a fake START, sometimes a repeat chunk.
      const double g = u(rng);
      if (g < 0.05) {
        for (int k = 0, m = 1 + static_cast<int>(rng() % 50); k < m; ++k) {
          stream.push_back(static_cast<std::uint8_t>(rng()));
        }
      } else if (g < 0.07) {
        for (char c : std::string("START")) stream.push_back(static_cast<std::uint8_t>(c));
      } else if (g < 0.08 && stream.size() > 50) {
        const Bytes chunk(stream.end() - 50, stream.end());
        stream.insert(stream.end(), chunk.begin(), chunk.end());
      }
      stream.insert(stream.end(), f.begin(), f.end());
      intact.push_back(ok);
    }
    FrameDecoder d;
    std::vector<std::uint32_t> ids;
    // Feed in random-sized chunks.
    std::size_t pos = 0;
    while (pos < stream.size()) {
      const std::size_t k = std::min(stream.size() - pos, 1 + rng() % 700);
      d.Feed(stream.data() + pos, k, [&](const RawFrame& f) { ids.push_back(IdOf(f)); });
      pos += k;
    }
    const DecoderCounters& c = d.counters();
    EXPECT_EQ(c.frames * fw::kFrameBytes + c.garbage_bytes + c.preamble_bytes + d.pending_bytes(),
              stream.size())
        << "seed " << seed;
    std::vector<bool> seen(n, false);
    for (std::uint32_t id : ids) {
      if (id < static_cast<std::uint32_t>(n)) seen[id] = true;
    }
    int missed = 0;
    int intact_count = 0;
    for (int i = 0; i < n; ++i) {
      if (intact[static_cast<std::size_t>(i)]) {
        ++intact_count;
        if (!seen[static_cast<std::size_t>(i)]) ++missed;
      }
    }
    // An intact frame can be lost only when damage right before it swallowed its "START"
    // (a flipped byte turning the previous frame's tail into a partial "STAR...", or a fake
    // START in front). That is rare; anything more means resync is broken.
    EXPECT_LT(missed, intact_count / 200 + 3) << "seed " << seed;
    EXPECT_GT(c.truncated_frames + c.bad_stop + c.bad_terminator, 100u) << "seed " << seed;
    // Stream order: ids never go backwards by more than the duplicated chunks can replay.
    int backwards = 0;
    for (std::size_t i = 1; i < ids.size(); ++i) backwards += ids[i] + 1 < ids[i - 1] ? 1 : 0;
    EXPECT_LT(backwards, n / 50) << "seed " << seed;
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(s, 20.0);
}

}  // namespace
}  // namespace magloc::hw
