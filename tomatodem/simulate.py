"""The one path from cases to their results: ``simulate``.

case -> specimen (packed once per geometry and seed, ``PackingCache``) -> physical effects
(``effects.apply_physical``, here and nowhere else) -> the solver's deck as bytes
(``deck_request``) -> the run store (``runner.run_all``: stored runs answer, missing ones run)
-> an ``Outcome`` per case: its run, history, features and breaks.

Every command and study that needs a solver's answer calls ``simulate``; ``tomatodem deck``
writes ``deck_request``'s files, so the deck a user inspects is the deck a run runs. A DEM
result is a realisation of its packing: ``ensemble`` gives one case per packing seed.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Sequence

from .effects import apply_physical
from .errors import CaseError
from .experiments import experiment
from .runner.core import RunResult, run_all
from .runner.request import RunRequest
from .solvers import backend
from .specimen import Specimen, build_specimen, packing_key

# Generous: a quick run takes a minute, a paper-fidelity run about an hour on one core.
DEFAULT_TIMEOUT_S = 6 * 3600.0


def default_store() -> Path:
    return Path(os.environ.get("TOMATODEM_STORE", "runs"))


class PackingCache:
    """Specimens kept in the specimen file format (docs/specimen.md) under
    ``<store>/specimens/<packing_key>.npz``; every case with the same geometry and seed takes
    its bond parameters from the stored specimen instead of packing again."""

    def __init__(self, store: Path):
        self.folder = Path(store) / "specimens"

    def specimen(self, case) -> Specimen:
        path = self.folder / f"{packing_key(case)}.npz"
        if path.exists():
            return Specimen.load(path).with_bond_parameters(case)
        specimen = build_specimen(case)
        self.folder.mkdir(parents=True, exist_ok=True)
        # Written aside and renamed: a reader in another process never sees half a file.
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
        try:
            specimen.save(tmp)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return specimen


def full_length(case):
    """The case on the whole stem (paper fidelity) instead of its preset's segment."""
    return case.with_values({"fidelity.preset": "paper"})


def ensemble(case, seeds: Iterable[int]) -> list:
    """One case per packing seed: the same model on other realisations of its packing."""
    return [case.with_values({"meta.seed": int(s)}) for s in seeds]


def deck_request(case, solver: str, specimen: Specimen, *, test: str = "blade_shear", label: dict | None = None,
                 bonded: bool = True, timeout_s: float = DEFAULT_TIMEOUT_S) -> RunRequest:
    """The run of ``test`` on ``specimen`` with ``solver``: its deck files as bytes."""
    return _request(case, solver, specimen, test=test, label=label, bonded=bonded, timeout_s=timeout_s)[0]


def _request(case, solver: str, specimen: Specimen, *, test: str, label: dict | None, bonded: bool,
             timeout_s: float) -> tuple[RunRequest, Specimen]:
    """The run's request and the specimen its deck holds."""
    kind = experiment(test)
    # Physical effects ([effects.*]) change the case and specimen here, before either solver's
    # deck is written, so both solvers get them; measurement effects never reach a deck.
    case, specimen = apply_physical(case, specimen)
    template, profile = backend(solver)
    with tempfile.TemporaryDirectory(prefix="tomatodem-deck-") as tmp:
        names = template.write(case, specimen, Path(tmp), bonded=bonded, test=test)
        return RunRequest.from_directory(Path(tmp), names, template, profile, label=dict(label or {}),
                                         timeout_s=timeout_s, limits=kind.blowup_limits(case)), specimen


@dataclass(frozen=True, eq=False)
class Outcome:
    """One case's result: ``run`` (the store's verdict), and read from its folder on demand,
    ``history`` and ``breaks``. ``run`` is None for a case the case rules refused once its
    physical effects were applied (``reason`` says why)."""

    case: Any
    solver: str
    specimen: Specimen | None   # the deck's (after physical effects), the packing's if they were refused; None: unpacked
    run: RunResult | None
    refusal: str | None = None

    @property
    def ok(self) -> bool:
        return self.run is not None and self.run.ok

    @property
    def run_id(self) -> str | None:
        return self.run.run_id if self.run else None

    @property
    def from_store(self) -> bool:
        return bool(self.run and self.run.from_store)

    @property
    def reason(self) -> str | None:
        return self.refusal if self.run is None else self.run.reason

    @property
    def features(self) -> dict | None:
        return self.run.features if self.ok else None

    @property
    def folder(self) -> Path | None:
        return self.run.folder if self.run else None

    @cached_property
    def history(self):
        if not self.ok:
            raise CaseError("run", f"no history: the run failed ({self.reason})")
        return backend(self.solver)[0].read(self.run.folder)

    @cached_property
    def breaks(self):
        """Bond breaks as (step, type 0-based, criterion), the same for every solver."""
        if not self.ok:
            raise CaseError("run", f"no breaks: the run failed ({self.reason})")
        return backend(self.solver)[0].break_events(self.run.folder)


def simulate(cases: Sequence, solver: str | Sequence[str], *, store: Path | str | None = None, test: str = "blade_shear",
             labels: Sequence[dict] | None = None, bonded: bool = True, jobs: int | None = None,
             backend_name: str = "local", scheduler: Any = None, progress: bool = True,
             allow_failed: bool = False) -> list[Outcome]:
    """The ``test`` of every case on ``solver`` (one name, or one per case), in order, through the
    run store (all runs in one ``run_all`` call, so they run side by side). With ``allow_failed`` a failed run, or a
    case the case rules refuse once its physical effects are applied, is an Outcome that is
    not ``ok``; otherwise either raises."""
    store = Path(store) if store is not None else default_store()
    cases = list(cases)
    labels = list(labels) if labels is not None else [{} for _ in cases]
    solvers = [solver] * len(cases) if isinstance(solver, str) else list(solver)
    for name, given in (("labels", labels), ("solver", solvers)):
        if len(given) != len(cases):
            raise CaseError(name, f"expected one per case ({len(cases)}), got {len(given)}")
    kind = experiment(test)
    cache = PackingCache(store)
    specimens, requests, refused = [], [], {}
    for k, (case, name, label) in enumerate(zip(cases, solvers, labels)):
        specimen = None
        try:
            specimen = cache.specimen(case)
            request, specimen = _request(case, name, specimen, test=test, bonded=bonded,
                                         label={"case": case.meta.name, **label}, timeout_s=DEFAULT_TIMEOUT_S)
            requests.append(request)
        except CaseError as exc:
            if not allow_failed:
                raise
            refused[k] = f"refused: {exc}"
        specimens.append(specimen)
    results = iter(run_all(store, requests, jobs=jobs, backend=backend_name, scheduler=scheduler,
                           features=kind.features, progress=progress, allow_failed=allow_failed))
    return [Outcome(case, name, specimen, None, refused[k]) if k in refused
            else Outcome(case, name, specimen, next(results))
            for k, (case, name, specimen) in enumerate(zip(cases, solvers, specimens))]


__all__ = ["DEFAULT_TIMEOUT_S", "Outcome", "PackingCache", "deck_request", "default_store", "ensemble",
           "full_length", "simulate"]
