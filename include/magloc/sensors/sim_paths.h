// Magnet paths for simulated experiments (deterministic, seeded).
//
// - RandomWorkspacePose: position uniform in the workspace volume (a vertical cylinder of
//   radius xy_radius between z_min and z_max), direction uniform on the unit sphere. Frames are
//   independent: this is the cold-start stress test.
// - HandTrajectory: a smooth, hand-motion-like path standing in for the thesis's recording
//   (10,000 Optotrak points at 2 ms of a magnet moved by hand, section 4.1.2): per axis a sum
//   of three sinusoids of 0.1-0.7 Hz with seeded amplitudes and phases, around the workspace
//   centre, xy within 45 mm of the axis and z within the workspace; the direction tilts up to
//   ~40 deg from +z (or -z, chosen by the seed) and swings slowly.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "magloc/core/pose.h"
#include "magloc/core/rig.h"

namespace magloc::sensors {

MagnetPose RandomWorkspacePose(const Workspace& workspace, std::mt19937_64* rng);

std::vector<MagnetPose> HandTrajectory(const Workspace& workspace, int num_points, double dt_s,
                                       std::uint64_t seed);

}  // namespace magloc::sensors
