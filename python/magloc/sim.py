"""Simulated levitation runs, on the library of ``magloc sim levitate``.

levitate(rig, *, seed=1, **options) -> dict: the report ``magloc sim levitate --lockstep
--json`` prints for the same options (the CLI's flags with '_' for '-').
"""
from ._magloc.sim import levitate

__all__ = ["levitate"]
