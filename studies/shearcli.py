"""Shared by the issue-19 studies: one blade-shear run through the stable CLI, and the
statistics of a set of packings. Not a study itself.

Each run writes its case as TOML, calls ``tomatodem shear --solver liggghts --case FILE --json
--store STORE --no-progress`` (the run store answers a repeated case at once) and reads the
solver's CPU and wall time from the run folder's ``tomatodem-run.json``.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from tomatodem.case import Case, load_case

FIG9 = {"first_peak_force_N": 20.8, "first_peak_time_s": 2.63, "max_force_N": 28.9, "max_force_time_s": 3.93}
OPTIMUM = Path(__file__).resolve().parent.parent / "docs/examples/quick-campaign-liggghts/optimised.toml"
CLI = Path(sys.executable).with_name("tomatodem")


def case_with(base: Case, values: dict) -> Case:
    """``base`` with dotted fields set; ``effects.NAME.PARAM`` adds the effect's section, which
    ``Case.with_values`` (existing paths only) cannot."""
    doc = tomllib.loads(base.to_toml())
    plain = {}
    for field, value in values.items():
        if field.startswith("effects."):
            _, name, param = field.split(".")
            doc.setdefault("effects", {}).setdefault(name, {})[param] = value
        else:
            plain[field] = value
    return Case(doc).with_values(plain)


def run_shear(case: Case, store: Path, casedir: Path, full_length: bool = False) -> dict:
    """The shear features of ``case`` on LIGGGHTS, with the run's CPU and wall seconds."""
    casedir.mkdir(parents=True, exist_ok=True)
    path = casedir / f"{case.digest[:16]}.toml"
    path.write_text(case.to_toml(), encoding="utf-8")
    argv = [str(CLI), "shear", "--solver", "liggghts", "--case", str(path), "--json",
            "--store", str(store), "--no-progress", "--out", str(casedir / f"out-{case.digest[:16]}")]
    if full_length:
        argv.append("--full-length")
    start = time.monotonic()
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"tomatodem shear failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
    out = json.loads(done.stdout)
    meta = json.loads((Path(out["run_folder"]) / "tomatodem-run.json").read_text())
    return {**out["features"], "particles": out["particles"], "bonds": out["bonds"],
            "run_id": out["run_id"], "run_folder": out["run_folder"], "from_store": out["from_store"],
            "cpu_s": meta["cpu_s"], "wall_s": meta["wall_s"], "cli_wall_s": time.monotonic() - start}


def summary(values) -> dict:
    """mean, sd (n-1), CV, standard error and the packings for a standard error of 2 % of the mean."""
    v = [float(x) for x in values]
    n = len(v)
    mean = sum(v) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (n - 1)) if n > 1 else float("nan")
    cv = sd / mean
    return {"n": n, "mean": mean, "sd": sd, "cv": cv, "se": sd / math.sqrt(n),
            "n_for_se_2pct": math.ceil((cv / 0.02) ** 2) if n > 1 else float("nan")}


def optimum() -> Case:
    return load_case(OPTIMUM)
