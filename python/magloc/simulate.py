"""The simulated sensor array and the seeded magnet paths, from magloc's C++ core.

readings(rig, positions, directions, sensor="ideal", noise=0.0, seed=1, currents=None, ...)
hand_trajectory(rig, frames, dt=0.002, seed=1) -> (positions, directions)
random_poses(rig, count, seed=1) -> (positions, directions)
"""
from ._magloc.simulate import hand_trajectory, random_poses, readings

__all__ = ["readings", "hand_trajectory", "random_poses"]
