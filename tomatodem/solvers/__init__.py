"""Solver backends by name. Each backend package exposes ``TEMPLATE`` and ``PROFILE``."""

import importlib

SOLVERS = ("liggghts", "yade")


def backend(name: str):
    """(template, profile) of a solver backend."""
    if name not in SOLVERS:
        from ..errors import CaseError

        raise CaseError("solver", f"expected one of {', '.join(SOLVERS)}, got {name!r}")
    mod = importlib.import_module(f".{name}", __name__)
    return mod.TEMPLATE, mod.PROFILE
