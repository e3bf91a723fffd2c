"""Simulated levitation runs (the library of `magloc sim levitate`)."""
from typing import Any, Dict

from . import Rig

def levitate(rig: Rig, *, seed: int = 1, **options: Any) -> Dict[str, Any]:
    """A lockstep levitation run; the report `magloc sim levitate --lockstep --json` prints for
    the same options (the CLI's flags with '_' for '-')."""
