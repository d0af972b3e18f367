"""Pictures of the cut for the diagnosis report: the model's section under the blade at its own
first and largest peak, before and after the effects the diagnosis added (``cut_pictures``).

Frames change a deck, so each picture is one framed run on the case's first packing, stored like
any other: a rerun draws the same pictures from the store without a solver. Measurement effects
never reach a solver, so when only they were added the "after" run is the "before" run and the
report says that the stem is the same.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..cut_pictures import cut_pictures
from ..effects import physical_only
from ..experiments import experiment
from ..simulate import simulate

# About one frame per 0.1 s of the quick test: the nearest frame is at most 0.05 s from a peak.
FRAMES = 60
# The peaks drawn, (title, feature of their time): a test without them (bending) gets no pictures.
PEAKS = (("first peak", "first_peak_time_s"), ("largest force", "max_force_time_s"))


def before_after(case, diagnosed_case, store, solver: str, out: Path, jobs: int | None = None,
                 progress: bool = False, test: str = "blade_shear") -> dict | None:
    if not {key for _, key in PEAKS} <= set(experiment(test).compared):
        return None   # no framed runs: the section under the blade at its peaks is the shear's picture
    models = {"before": case} if diagnosed_case is None else {"before": case, "after": diagnosed_case}
    framed = {k: physical_only(c).with_values({"output.frames": FRAMES}) for k, c in models.items()}
    outcomes = simulate(list(framed.values()), solver, store=store, labels=[{"command": "diagnose", "frames": k}
                                                                             for k in framed],
                        jobs=jobs, progress=progress, allow_failed=True)
    Path(out).mkdir(parents=True, exist_ok=True)
    pictures = {}
    for (name, _), outcome in zip(framed.items(), outcomes):
        if not outcome.ok or not outcome.features:
            pictures[name] = {"failed": outcome.reason}
            continue
        f = outcome.features
        peaks = [(label, f.get(key)) for label, key in PEAKS]
        peaks = [(label, t) for label, t in peaks if isinstance(t, (int, float)) and math.isfinite(t)]
        if not peaks:
            pictures[name] = {"failed": "the curve has no peak to draw"}
            continue
        path = Path(out) / f"cut_{name}.png"
        info = cut_pictures(outcome, [t for _, t in peaks], path,
                            titles=[f"{name}: {label}, {t:.2f} s" for label, t in peaks])
        pictures[name] = {"path": path.name, "run_id": outcome.run_id, "pictures": info["pictures"]}
    if "after" in pictures and pictures["after"].get("run_id") == pictures["before"].get("run_id"):
        pictures["after"]["same_stem"] = True
    return {"frames": FRAMES, "seed": case.meta.seed, **pictures}
