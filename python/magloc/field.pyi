"""Field models: points (N, 3) in metres -> flux density (N, 3) in tesla."""
import numpy as np
import numpy.typing as npt

from . import Rig

def dipole(moment_vec: npt.ArrayLike, position: npt.ArrayLike,
           points: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Point dipole: moment_vec (3,) A m^2 at position (3,) m; points (N, 3) m -> (N, 3) T."""
def cylinder(rig: Rig, position: npt.ArrayLike, direction: npt.ArrayLike,
             points: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """The rig's cylinder magnet at position (3,) m along direction (3,): (N, 3) T."""
def coil(rig: Rig, index: int, current: float, points: npt.ArrayLike,
         model: str = "exact") -> npt.NDArray[np.float64]:
    """Coil `index` at `current` A, model 'exact' | 'table': (N, 3) T."""
def gain_matrix(rig: Rig, model: str = "table") -> npt.NDArray[np.float64]:
    """G (3S, C) in T/A: readings of the coils alone are G @ currents."""
def wrench_matrix(rig: Rig, position: npt.ArrayLike, direction: npt.ArrayLike,
                  model: str = "table") -> npt.NDArray[np.float64]:
    """A(pose) (6, C): force N/A (rows 0-2) and torque N m/A (rows 3-5) per coil at 1 A."""
