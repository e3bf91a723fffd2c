// Sanity checks of a recording before a command uses it: frame sizes against the rig, frame
// times (monotonic, no absurd jumps), finite currents and reference poses. Each returns ""
// when the recording passes, else "what is wrong" naming the first bad span (frame numbers and
// times), so the command can say "log: what is wrong" and exit 2.
#pragma once

#include <cstddef>
#include <string>

#include "magloc/bus/recording.h"

namespace magloc::bus {

/// Every frame has `num_axes` axes and every recorded current vector `num_coils` entries.
std::string CheckFrameSizes(const Recording& recording, int num_axes, int num_coils);

/// Frame sample times never go backwards and never jump forward by more than `max_gap_s`.
std::string CheckFrameTimes(const Recording& recording, double max_gap_s);

/// Counts of samples whose reference pose or currents are not finite.
struct NonFiniteCounts {
  std::size_t truth = 0;
  std::size_t currents = 0;
};
NonFiniteCounts CountNonFinite(const Recording& recording);

}  // namespace magloc::bus
