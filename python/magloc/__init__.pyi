"""Type stubs of magloc (SI units: metres, tesla, amperes; arrays are float64 numpy arrays)."""
from typing import Any, Dict, Optional, Union

import numpy as np
import numpy.typing as npt

from . import field as field
from . import sim as sim
from . import simulate as simulate

ArrayLike = npt.ArrayLike
F64 = npt.NDArray[np.float64]

__version__: str

class Rig:
    """Sensor array, coil array, magnet and workspace (board frame, SI)."""
    @staticmethod
    def load(path: Optional[str] = None) -> "Rig":
        """Loads a rig YAML file; None loads models/default_rig.yaml. ValueError if malformed."""
    @property
    def name(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def num_sensors(self) -> int: ...
    @property
    def num_coils(self) -> int: ...
    @property
    def sensor_positions(self) -> F64:
        """(S, 3) sensor positions, m."""
    @property
    def sensor_axes(self) -> F64:
        """(S, 3, 3) sensor axes (reading a of sensor s = field . sensor_axes[s, a])."""
    @property
    def coil_centres(self) -> F64:
        """(C, 3) coil winding centres, m."""
    @property
    def coil_axes(self) -> F64:
        """(C, 3) coil axes, unit."""
    @property
    def magnet_moment(self) -> float:
        """Magnet dipole moment magnitude, A m^2."""
    def to_dict(self) -> Dict[str, Any]:
        """Everything as numbers and arrays; keys carry their SI unit (positions_m, ...)."""

class Localizer:
    """Levenberg-Marquardt magnet localizer (C++), frames solved in order, GIL released."""
    def __init__(self, rig: Rig, algo: str = "dipole", sensor: str = "ideal",
                 weighting: str = "noise", fit_background: bool = False,
                 coil_model: Union[None, str, ArrayLike] = None, noise: float = 0.0) -> None:
        """algo: 'dipole' | 'maglev' | 'given-orientation'; sensor: 'hmc5983' | 'future' |
        'ideal'; weighting: 'noise' | 'none'; coil_model: None (physical G), 'table' | 'exact',
        a saved coil-model path, or a (3S, C) gain matrix in T/A; noise: percentError fraction
        the weights assume."""
    def localize(self, B: ArrayLike, currents: Optional[ArrayLike] = None,
                 direction: Optional[ArrayLike] = None, warm: bool = True) -> Dict[str, np.ndarray]:
        """B: (N, S, 3) or (N, 3S) tesla, NaN = missing/saturated axis; currents: (N, C) A;
        direction: (N, 3). Returns position (N, 3) m, direction (N, 3), status (N,) str,
        reason (N,) str, iterations (N,) int32, cost (N,), covariance (N, 5, 5) [m^2, rad^2],
        background (N, 3) T (when fit_background). ValueError for bad input."""
    def reset(self) -> None:
        """Forget the warm-start state."""
    @property
    def algo(self) -> str: ...
    @property
    def rig(self) -> Rig: ...

class Recording:
    """An LCM log read into arrays, one row per sensor frame."""
    @staticmethod
    def open(path: str) -> "Recording":
        """Reads a whole log (a truncated one up to where it stops). OSError if unreadable."""
    path: str
    source: str
    frame_channel: str
    truth_channel: str
    report: Dict[str, Any]
    utime: npt.NDArray[np.int64]
    """(N,) log time of each frame event, microseconds."""
    utime_sample: npt.NDArray[np.int64]
    """(N,) sample time of each frame, microseconds."""
    sequence: npt.NDArray[np.int64]
    frames: F64
    """(N, S, 3) readings, tesla, NaN where invalid."""
    currents: Optional[F64]
    """(N, C) coil currents in force, A (NaN before the first), or None."""
    truth: Optional[Dict[str, np.ndarray]]
    """position (N, 3) m, direction (N, 3), valid (N,) bool; or None."""
    poses: Dict[str, Dict[str, np.ndarray]]
    """{channel: utime_sample, position, direction, status, iterations, cost}."""
    def __len__(self) -> int: ...
