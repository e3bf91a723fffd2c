#include "magloc/bus/log_checks.h"

#include <cmath>

#include <fmt/format.h>

namespace magloc::bus {

namespace {

// Microseconds to seconds without signed overflow for any two int64 times.
double Seconds(std::int64_t from_us, std::int64_t to_us) {
  return 1e-6 * (static_cast<double>(to_us) - static_cast<double>(from_us));
}

}  // namespace

std::string CheckFrameSizes(const Recording& rec, int num_axes, int num_coils) {
  std::size_t bad = 0, first = 0;
  int first_axes = 0;
  for (std::size_t k = 0; k < rec.samples.size(); ++k) {
    if (rec.samples[k].frame.num_axes() != num_axes) {
      if (bad++ == 0) {
        first = k;
        first_axes = rec.samples[k].frame.num_axes();
      }
    }
  }
  if (bad > 0) {
    return fmt::format(
        "{} of {} frames do not have the rig's {} axes ({} sensors); frame {} has {} axes "
        "(use the --rig the log was recorded with)",
        bad, rec.samples.size(), num_axes, num_axes / 3, first, first_axes);
  }
  for (std::size_t k = 0; k < rec.samples.size(); ++k) {
    const auto n = rec.samples[k].currents_A.size();
    if (n != 0 && n != num_coils) {
      return fmt::format("frame {}: {} coil currents recorded, the rig has {} coils", k, n,
                         num_coils);
    }
  }
  return "";
}

std::string CheckFrameTimes(const Recording& rec, double max_gap_s) {
  const auto& S = rec.samples;
  for (std::size_t k = 1; k < S.size(); ++k) {
    const std::int64_t a = S[k - 1].frame.utime_sample, b = S[k].frame.utime_sample;
    const double gap = Seconds(a, b);
    const double t = Seconds(S.front().frame.utime_sample, a);
    if (gap < 0.0) {
      return fmt::format("frame time goes back by {:.6g} s between frames {} and {} "
                         "(at {:.3f} s into the log)",
                         -gap, k - 1, k, t);
    }
    if (gap > max_gap_s) {
      return fmt::format("frame time jumps by {:.6g} s between frames {} and {} "
                         "(at {:.3f} s into the log; more than {:.0f} s)",
                         gap, k - 1, k, t, max_gap_s);
    }
  }
  return "";
}

NonFiniteCounts CountNonFinite(const Recording& rec) {
  NonFiniteCounts c;
  for (const sensors::RecordedSample& s : rec.samples) {
    if (s.has_truth && !(s.truth.position_m.allFinite() && s.truth.direction.allFinite())) {
      ++c.truth;
    }
    if (s.currents_A.size() > 0 && !s.currents_A.allFinite()) ++c.currents;
  }
  return c;
}

}  // namespace magloc::bus
