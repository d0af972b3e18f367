"""Dask clusters for the runner: a LocalCluster on this machine, or workers started as SLURM or
PBS batch jobs through dask-jobqueue.

The runner's Dask backend sends each run's deck to a worker and gets the run folder back as
bytes, so batch workers need no filesystem shared with the store: the store, its resume and
its index stay on the machine that runs the campaign.

Every value here ends up in a shell script that the batch system runs, so each one is checked
against a strict pattern (``check_options``) instead of being quoted: a queue name, a memory
size or a walltime has no business holding a space, a quote or a newline.

By default the scheduler and the workers listen on the loopback interface only (``interface
= "lo"``) and no dashboard is served: nothing listens on a network until the user names the
interface the compute nodes reach the submitting host on (``--interface ib0``).
"""

from __future__ import annotations

import re
import sys
import tomllib
from contextlib import contextmanager
from dataclasses import dataclass, fields, replace
from pathlib import Path

from ..errors import CaseError

KINDS = ("slurm", "pbs")

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.@+-]{0,63}")
_MEMORY = re.compile(r"[0-9]{1,6}(\.[0-9]{1,3})? ?(B|[kKMGT]i?B)")
_WALLTIME = re.compile(r"[0-9]{1,4}:[0-5][0-9]:[0-5][0-9]")
_PATH = re.compile(r"/[A-Za-z0-9_./+-]{1,255}")
_ADDRESS = re.compile(r"([0-9.]{7,15}|localhost)?:[0-9]{1,5}")


@dataclass(frozen=True)
class ClusterOptions:
    """One batch job = ``cores`` single-threaded workers (one solver run per core) with
    ``memory`` between them, for at most ``walltime``; ``jobs`` such jobs are submitted."""

    kind: str = "slurm"
    queue: str | None = None       # partition (SLURM) or queue (PBS); None: the site's default
    account: str | None = None     # the account charged (-A); None: the user's default
    cores: int = 1
    memory: str = "4GB"
    walltime: str = "04:00:00"
    jobs: int = 1
    interface: str = "lo"          # network interface of the scheduler and the workers
    python: str | None = None      # interpreter on the compute nodes; None: this one
    dashboard: str | None = None   # scheduler dashboard address ("127.0.0.1:8787"); None: off


_ALLOWED = {
    "queue": (_NAME, "a name of letters, digits and _.@+- (at most 64)"),
    "account": (_NAME, "a name of letters, digits and _.@+- (at most 64)"),
    "memory": (_MEMORY, "a size such as 4GB or 500 MiB"),
    "walltime": (_WALLTIME, "HH:MM:SS"),
    "interface": (_NAME, "a network interface name such as lo, eth0 or ib0"),
    "python": (_PATH, "an absolute path of letters, digits and _./+-"),
    "dashboard": (_ADDRESS, "HOST:PORT with an IPv4 host or localhost, or :PORT for every interface"),
}


def check_options(options: ClusterOptions) -> ClusterOptions:
    """``options`` with ``python`` filled in, or a CaseError naming the first bad field."""
    if options.kind not in KINDS:
        raise CaseError("cluster.kind", f"expected one of {', '.join(KINDS)}, got {_cut(options.kind)}")
    for name, lo, hi in (("cores", 1, 1024), ("jobs", 1, 10000)):
        value = getattr(options, name)
        if not (isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi):
            raise CaseError(f"cluster.{name}", f"expected an integer in {lo}..{hi}, got {_cut(value)}")
    if options.python is None:
        options = replace(options, python=sys.executable)
    for name, (pattern, what) in _ALLOWED.items():
        value = getattr(options, name)
        if value is None:
            continue
        if not (isinstance(value, str) and pattern.fullmatch(value)):
            raise CaseError(f"cluster.{name}", f"expected {what}, got {_cut(value)}")
    return options


def _cut(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + f"... ({len(text)} characters)"


def load_options(path: Path | None = None, **given) -> ClusterOptions:
    """Options from the ``[cluster]`` table of a TOML file (if any), overridden by the ``given``
    values that are not None, checked."""
    values = {}
    if path is not None:
        try:
            table = tomllib.loads(Path(path).read_text()).get("cluster")
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise CaseError("cluster-config", f"cannot read {path}: {exc}") from None
        if not isinstance(table, dict):
            raise CaseError("cluster-config", f"{path} has no [cluster] table")
        known = {f.name for f in fields(ClusterOptions)}
        unknown = sorted(set(table) - known)
        if unknown:
            raise CaseError(f"cluster.{unknown[0]}", f"unknown key; expected one of {', '.join(sorted(known))}")
        values.update(table)
    values.update({k: v for k, v in given.items() if v is not None})
    return check_options(ClusterOptions(**values))


def _cluster_class(kind: str):
    from dask_jobqueue import PBSCluster, SLURMCluster

    return {"slurm": SLURMCluster, "pbs": PBSCluster}[kind]


def cluster_kwargs(options: ClusterOptions) -> dict:
    """The dask-jobqueue keyword arguments for ``options`` (already checked)."""
    kwargs = dict(cores=options.cores, processes=options.cores, memory=options.memory,
                  walltime=options.walltime, queue=options.queue, python=options.python,
                  interface=options.interface, job_name="tomatodem",
                  scheduler_options={"dashboard_address": options.dashboard})
    if options.account is not None:
        kwargs["account"] = options.account
    return kwargs


def batch_cluster(options: ClusterOptions, job_cls=None):
    """A started dask-jobqueue cluster (scheduler up, no job submitted yet).

    ``job_cls`` replaces the batch system's job class: dask-jobqueue's ``LocalJob`` runs the
    same worker command as a local process instead of submitting it (how the library tests its
    clusters, and how tomatodem's tests do).
    """
    options = check_options(options)
    cls = _cluster_class(options.kind)
    return cls(**cluster_kwargs(options)) if job_cls is None else cls(job_cls=job_cls, **cluster_kwargs(options))


def job_script(options: ClusterOptions) -> str:
    """The batch script one job would run (for ``--dry-run``); nothing is submitted."""
    with batch_cluster(options) as cluster:
        return cluster.job_script()


@contextmanager
def open_cluster(kind: str | None, jobs: int | None, options: ClusterOptions | None = None,
                 dashboard: str | None = None):
    """The scheduler address for ``run_all`` while the block runs, or None for the local pool.

    ``kind`` None: no Dask; "local": a LocalCluster of ``jobs`` workers on 127.0.0.1; "slurm" /
    "pbs": ``options.jobs`` batch jobs (``options.kind`` is set from ``kind``).
    """
    if kind is None:
        yield None
        return
    if kind == "local":
        from .dask_backend import local_cluster

        if dashboard is not None:
            check_options(ClusterOptions(dashboard=dashboard))
        with local_cluster(jobs or 1, dashboard=dashboard) as cluster:
            yield cluster.scheduler_address
        return
    options = check_options(replace(options or ClusterOptions(), kind=kind))
    with batch_cluster(options) as cluster:
        cluster.scale(jobs=options.jobs)
        yield cluster.scheduler_address
