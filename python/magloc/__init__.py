"""magloc from Python: magnetic localization of a permanent magnet, on numpy arrays.

SI units throughout (metres, tesla, amperes, seconds), float64 arrays. Everything computed here
runs in magloc's C++ core (the extension module ``magloc._magloc``): the rig model, the field
models, the Levenberg-Marquardt localizers, the simulated sensor array and LCM recordings.

    import magloc
    rig = magloc.Rig.load()                       # the default rig
    B = magloc.simulate.readings(rig, positions, directions, sensor="future", seed=1)
    est = magloc.Localizer(rig, algo="dipole", sensor="future").localize(B)
    est["position"]                               # (N, 3) metres
"""
import os as _os

_here = _os.path.dirname(_os.path.abspath(__file__))
# An installed wheel carries the rig and coil-table models inside the package.
if _os.path.isdir(_os.path.join(_here, "models")) and not _os.environ.get("MAGLOC_MODELS_DIR"):
    _os.environ["MAGLOC_MODELS_DIR"] = _os.path.join(_here, "models")

from ._magloc import Localizer, Recording, Rig  # noqa: E402
from . import field, sim, simulate  # noqa: E402

__all__ = ["Rig", "Localizer", "Recording", "field", "sim", "simulate"]
__version__ = "0.1.0"
