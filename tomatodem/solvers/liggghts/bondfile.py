"""The bond file read by ``fix tomatodem/bond``: one line per bond, pairs by atom ID.

Format (v1)::

    # tomatodem bonds v1
    # id1 id2 type kn_N_m3 ks_N_m3 sigma_max_Pa tau_max_Pa rb_m
    <M>
    1 2 3 2e8 1.3e8 4e7 3.2e7 3.25e-4

The fix refuses anything else; this writer checks the same rules first so a bad array
is reported against its field instead of as a solver error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import CaseError
from ..render import num, num_column

MAGIC = "# tomatodem bonds v1"
COLUMNS = ("id1", "id2", "type", "kn_N_m3", "ks_N_m3", "sigma_max_Pa", "tau_max_Pa", "rb_m")
MAX_BOND_TYPES = 8  # FixBondTomatodem::MAX_TYPES


def write_bond_file(path: Path, id1, id2, bond_type, kn_N_m3, ks_N_m3, sigma_max_Pa, tau_max_Pa, rb_m) -> int:
    """Write the bonds (equal-length 1-D arrays, one entry per bond); return the count."""
    ints = {"id1": id1, "id2": id2, "type": bond_type}
    reals = {"kn_N_m3": kn_N_m3, "ks_N_m3": ks_N_m3, "sigma_max_Pa": sigma_max_Pa,
             "tau_max_Pa": tau_max_Pa, "rb_m": rb_m}
    cols = {}
    for name, values in ints.items():
        a = np.asarray(values)
        if a.ndim != 1 or not np.issubdtype(a.dtype, np.integer):
            raise CaseError(f"bonds.{name}", "expected a 1-D integer array")
        cols[name] = a.astype(np.int64)
    for name, values in reals.items():
        a = np.asarray(values, dtype=float)
        if a.ndim != 1 or not np.all(np.isfinite(a)) or not np.all(a > 0):
            raise CaseError(f"bonds.{name}", "expected a 1-D array of finite values > 0")
        cols[name] = a
    n = len(cols["id1"])
    if n == 0 or any(len(c) != n for c in cols.values()):
        raise CaseError("bonds", "expected at least one bond and equal-length columns")
    if np.any(cols["id1"] < 1) or np.any(cols["id2"] < 1) or np.any(cols["id1"] == cols["id2"]):
        raise CaseError("bonds.id1", "atom IDs must be >= 1 and differ within a bond")
    if np.any(cols["type"] < 1) or np.any(cols["type"] > MAX_BOND_TYPES):
        raise CaseError("bonds.type", f"bond types must be 1..{MAX_BOND_TYPES}")
    pairs = np.sort(np.stack([cols["id1"], cols["id2"]], axis=1), axis=1)
    if len(np.unique(pairs, axis=0)) != n:
        raise CaseError("bonds", "a pair of atoms is bonded twice")

    lines = [MAGIC, "# " + " ".join(COLUMNS), num(n)]
    lines += map(" ".join, zip(*(num_column(cols[c]) for c in COLUMNS)))
    Path(path).write_text("\n".join(lines) + "\n")
    return n
