"""Field models (points (N, 3) in metres -> flux density (N, 3) in tesla), from magloc's C++ core.

dipole(moment_vec, position, points)             point dipole (eq. 3-5)
cylinder(rig, position, direction, points)       the rig's magnet (exact uniform cylinder)
coil(rig, index, current, points, model="exact") one coil of the rig (exact or the shipped table)
gain_matrix(rig, model="table")                  G (3S, C), T/A
wrench_matrix(rig, position, direction, model)   A(pose) (6, C): force N/A, torque N m/A
"""
from ._magloc.field import coil, cylinder, dipole, gain_matrix, wrench_matrix

__all__ = ["dipole", "cylinder", "coil", "gain_matrix", "wrench_matrix"]
