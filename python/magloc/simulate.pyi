"""The simulated sensor array and seeded magnet paths."""
from typing import Optional, Tuple

import numpy as np
import numpy.typing as npt

from . import Rig

def readings(rig: Rig, positions: npt.ArrayLike, directions: npt.ArrayLike,
             sensor: str = "ideal", noise: float = 0.0, seed: int = 1,
             currents: Optional[npt.ArrayLike] = None, truth: str = "cylinder",
             background: Optional[npt.ArrayLike] = None) -> npt.NDArray[np.float64]:
    """(N, S, 3) readings in tesla for poses (N, 3) m / (N, 3); NaN where an axis saturated.
    sensor 'hmc5983' | 'future' | 'ideal'; noise: percentError fraction; currents (N, C) A;
    truth 'cylinder' | 'dipole'; background (3,) T."""
def hand_trajectory(rig: Rig, frames: int, dt: float = 0.002,
                    seed: int = 1) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """A smooth hand-like path, dt seconds apart: (positions (N, 3) m, directions (N, 3))."""
def random_poses(rig: Rig, count: int,
                 seed: int = 1) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Independent workspace poses: (positions (N, 3) m, directions (N, 3))."""
