"""The run store: content-addressed run folders plus a SQLite index several processes share.

Layout::

    <store>/index.sqlite              one row per run id (PRIMARY KEY: never twice)
    <store>/runs/<id[:2]>/<id>/       deck files, solver output, solver.out, tomatodem-run.json
    <store>/tmp/<id>.<host>.<pid>.<start>.<rand>/   a run in progress

A run is executed in a ``tmp`` folder and renamed into ``runs`` only once the solver has
exited and the marker (``tomatodem-run.json``) is written, so a folder under ``runs`` is always
complete. The index row is claimed (status ``running`` with the owner's host, pid and process
start time) before the run starts; a process killed at any point leaves either a complete folder
(adopted on resume) or a ``running`` row whose owner is gone (redone on resume).
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import sqlite3
import time
import uuid
from contextlib import contextmanager
from pathlib import Path

from ..errors import CaseError
from .request import MARKER_NAME, RunRequest

STATUSES = ("pending", "running", "done", "failed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id      TEXT PRIMARY KEY,
    solver      TEXT NOT NULL,
    status      TEXT NOT NULL CHECK (status IN ('pending', 'running', 'done', 'failed')),
    label       TEXT NOT NULL DEFAULT '{}',
    identity    TEXT NOT NULL DEFAULT '{}',
    created_at  REAL NOT NULL,
    started_at  REAL,
    finished_at REAL,
    wall_s      REAL,
    cpu_s       REAL,
    timeout_s   REAL,
    exit_code   INTEGER,
    attempts    INTEGER NOT NULL DEFAULT 0,
    failure     TEXT,
    reason      TEXT,
    log_tail    TEXT,
    features    TEXT,
    owner_host  TEXT,
    owner_pid   INTEGER,
    owner_start TEXT
);
CREATE INDEX IF NOT EXISTS runs_status ON runs (status);
"""
# Columns added after the first release, for stores created before them.
_ADDED_COLUMNS = (("cpu_s", "REAL"),)

def _proc_start(pid: int) -> str | None:
    """Start time of process ``pid`` in clock ticks since boot; tells a live owner from a reused pid."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read().decode(errors="replace")
    except OSError:
        return None
    # The command name (field 2) may contain spaces and parentheses: split after the last ')'.
    return stat.rsplit(")", 1)[1].split()[19]


_HOST = socket.gethostname()


def this_host() -> str:
    return _HOST


def _me() -> tuple[str, int, str]:
    pid = os.getpid()
    return _HOST, pid, _proc_start(pid) or ""


def owned_by_me(row: dict) -> bool:
    """Whether a run's claim is this very process's."""
    host, pid, start = _me()
    return (row["owner_host"], row["owner_pid"], row["owner_start"]) == (host, pid, start)


def owner_alive(host: str | None, pid: int | None, start: str | None) -> bool:
    """Whether the process that claimed a run still exists.

    A process on another host cannot be checked from here and is assumed alive: taking over its
    run would run it twice.
    """
    if pid is None:
        return False
    if host != _HOST:
        return True
    return _proc_start(pid) == start


def write_json_atomic(path: Path, obj) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    with open(tmp, "w") as fh:
        json.dump(obj, fh, indent=1, sort_keys=True)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class RunStore:
    """A run store rooted at ``path`` (created unless ``create=False``)."""

    def __init__(self, path, create: bool = True):
        self.path = Path(path).resolve()
        self.runs_dir = self.path / "runs"
        self.tmp_dir = self.path / "tmp"
        self.index_path = self.path / "index.sqlite"
        if not create and not self.index_path.exists():
            raise CaseError("store", f"no run store at {self.path} (expected {self.index_path})")
        for d in (self.runs_dir, self.tmp_dir):
            d.mkdir(parents=True, exist_ok=True)
        # Autocommit mode: every write below opens its own explicit transaction.
        self._db = sqlite3.connect(self.index_path, timeout=60.0, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA busy_timeout = 60000")
        self._db.execute("PRAGMA journal_mode = WAL")
        self._db.execute("PRAGMA synchronous = NORMAL")
        self._db.executescript(_SCHEMA)
        self._migrate()

    def _migrate(self):
        """Add columns that stores created by an older version lack."""
        have = {r["name"] for r in self._db.execute("PRAGMA table_info(runs)")}
        for name, decl in _ADDED_COLUMNS:
            if name not in have:
                try:
                    self._db.execute(f"ALTER TABLE runs ADD COLUMN {name} {decl}")
                except sqlite3.OperationalError as exc:  # another process added it first
                    if "duplicate column" not in str(exc):
                        raise

    def close(self):
        self._db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @contextmanager
    def _write(self):
        """A write transaction taken up front, so two processes never both read-then-claim."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    # ---- reading -------------------------------------------------------------------------

    def folder(self, run_id: str) -> Path:
        return self.runs_dir / run_id[:2] / run_id

    def marker(self, run_id: str) -> dict | None:
        """The completion record of a finished run folder, or None if it has none."""
        try:
            return json.loads((self.folder(run_id) / MARKER_NAME).read_text())
        except (OSError, ValueError):
            return None

    def intact(self, run_id: str) -> dict | None:
        """The marker of a finished folder whose files are all there, at the sizes recorded when it
        was committed; None for a folder that is missing, unfinished or damaged (a hand deletion, a
        half-finished copy), which is then run again rather than read into a "read" failure. A
        marker older than the manifest vouches for nothing more than itself."""
        marker = self.marker(run_id)
        if marker is None:
            return None
        folder = self.folder(run_id)
        for name, size in marker.get("files", {}).items():
            try:
                if (folder / name).stat().st_size != size:
                    return None
            except OSError:
                return None
        return marker

    def get(self, run_id: str) -> dict | None:
        row = self._db.execute("SELECT * FROM runs WHERE run_id = ?", (run_id,)).fetchone()
        return _decode(row) if row else None

    def rows(self, status: str | None = None) -> list[dict]:
        if status is not None and status not in STATUSES:
            raise CaseError("status", f"expected one of {', '.join(STATUSES)}, got {status!r}")
        sql = "SELECT * FROM runs" + (" WHERE status = ?" if status else "") + " ORDER BY created_at, run_id"
        return [_decode(r) for r in self._db.execute(sql, (status,) if status else ())]

    def resolve(self, prefix: str) -> str:
        """The one run id starting with ``prefix``."""
        if not prefix or not all(c in "0123456789abcdef" for c in prefix):
            raise CaseError("run_id", f"expected a hexadecimal run id or prefix, got {prefix!r}")
        hits = [r[0] for r in self._db.execute(
            "SELECT run_id FROM runs WHERE run_id LIKE ? LIMIT 2", (prefix + "%",))]
        if not hits:
            raise CaseError("run_id", f"no run {prefix!r} in {self.path}")
        if len(hits) > 1:
            raise CaseError("run_id", f"prefix {prefix!r} matches several runs; give more characters")
        return hits[0]

    # ---- the run life cycle ----------------------------------------------------------------

    def claim(self, request: RunRequest, rerun_failed: bool = False) -> str:
        """Decide what to do with a request, atomically across processes.

        Returns ``"stored"`` (a finished folder answers it: judge that, run nothing), ``"run"``
        (this process now owns the run and must execute it), or ``"wait"`` (a live process is
        running it right now).
        """
        rid = request.run_id
        host, pid, start = _me()
        marker = self.intact(rid)
        with self._write():
            row = self._db.execute("SELECT * FROM runs WHERE run_id = ?", (rid,)).fetchone()
            if row is None:
                self._db.execute(
                    "INSERT INTO runs (run_id, solver, status, label, identity, created_at, timeout_s,"
                    " owner_host, owner_pid, owner_start) VALUES (?, ?, 'running', ?, ?, ?, ?, ?, ?, ?)",
                    (rid, request.solver, json.dumps(dict(request.label), sort_keys=True),
                     json.dumps(dict(request.identity), sort_keys=True), time.time(),
                     request.timeout_s, host, pid, start))
                return "run"
            if row["status"] == "running" and owner_alive(row["owner_host"], row["owner_pid"], row["owner_start"]):
                return "wait"
            # A complete folder answers the request -- also when its row still says running or
            # pending (the owner died after committing the folder, before recording it) -- unless
            # running again could end differently: a timeout given more time, a lost worker, a
            # solver that could not be started (it may be installed now).
            # The folder's own record decides, not the row, which a rerun's claim has rewritten.
            if marker is not None:
                if marker.get("ended") == "timeout":
                    rerun = request.timeout_s > marker.get("timeout_s", 0.0)
                else:
                    rerun = marker.get("ended") in ("worker", "launch")
                if not (rerun or (rerun_failed and row["status"] == "failed")):
                    return "stored"
            self._db.execute(
                "UPDATE runs SET status = 'running', timeout_s = ?, owner_host = ?, owner_pid = ?,"
                " owner_start = ? WHERE run_id = ?", (request.timeout_s, host, pid, start, rid))
        # What a killed owner left of this run is dead weight now.
        for entry in self.tmp_dir.glob(f"{rid}.*"):
            if _stale_temp(entry.name):
                shutil.rmtree(entry, ignore_errors=True)
        return "run"

    def release(self, run_id: str) -> None:
        """Give back a run this process claimed but did not finish (it was interrupted)."""
        host, pid, start = _me()
        with self._write():
            self._db.execute(
                "UPDATE runs SET status = 'pending', owner_host = NULL, owner_pid = NULL, owner_start = NULL"
                " WHERE run_id = ? AND status = 'running' AND owner_host = ? AND owner_pid = ?",
                (run_id, host, pid))

    def release_claim(self, run_id: str) -> dict:
        """Give back a ``running`` claim whose owner the user says is gone (another host's, which
        cannot be checked from here). A live owner on this host keeps its claim."""
        row = self.get(run_id)
        if row is None or row["status"] != "running":
            raise CaseError("run_id", f"run {run_id[:12]} is not claimed (status {row and row['status']})")
        if row["owner_host"] == _HOST and owner_alive(row["owner_host"], row["owner_pid"], row["owner_start"]):
            raise CaseError("run_id", f"run {run_id[:12]} is being run by pid {row['owner_pid']} on this host, "
                                      "which is alive: stop that process instead")
        with self._write():
            self._db.execute(
                "UPDATE runs SET status = 'pending', owner_host = NULL, owner_pid = NULL, owner_start = NULL"
                " WHERE run_id = ? AND status = 'running' AND owner_host IS ? AND owner_pid IS ?",
                (run_id, row["owner_host"], row["owner_pid"]))
        return row

    def new_workdir(self, run_id: str) -> Path:
        host, pid, start = _me()
        d = self.tmp_dir / f"{run_id}.{host}.{pid}.{start}.{uuid.uuid4().hex[:8]}"
        d.mkdir()
        return d

    def commit(self, run_id: str, workdir: Path, marker: dict) -> Path:
        """Write the marker, with the folder's manifest, into a finished work folder and move it
        into place atomically."""
        workdir = Path(workdir)
        files = {p.relative_to(workdir).as_posix(): p.stat().st_size for p in sorted(workdir.rglob("*"))
                 if p.is_file() and p.name != MARKER_NAME}
        write_json_atomic(workdir / MARKER_NAME, dict(marker, run_id=run_id, files=files))
        final = self.folder(run_id)
        final.parent.mkdir(exist_ok=True)
        trash = None
        if final.exists():
            # A rerun replaces the old folder; park it first so `final` is never half-deleted.
            trash = self.tmp_dir / f"trash.{run_id}.{uuid.uuid4().hex[:8]}"
            os.rename(final, trash)
        os.rename(workdir, final)
        if trash is not None:
            shutil.rmtree(trash, ignore_errors=True)
        return final

    def record(self, run_id: str, marker: dict, status: str, failure: str | None,
               reason: str | None, features: dict | None) -> None:
        """Write a judged run into the index (idempotent: the same inputs give the same row)."""
        if status not in ("done", "failed"):
            raise ValueError(f"status must be done or failed, got {status!r}")
        feats = None if features is None else json.dumps(features, sort_keys=True)
        now = self._db.execute("SELECT status, failure, reason, features, started_at FROM runs WHERE run_id = ?",
                               (run_id,)).fetchone()
        if now is not None and tuple(now) == (status, failure, reason, feats, marker.get("started_at")):
            return  # a store hit judged as before: no write lock for other processes to wait on
        with self._write():
            self._db.execute(
                "UPDATE runs SET status = ?, failure = ?, reason = ?, features = ?, started_at = ?,"
                " finished_at = ?, wall_s = ?, cpu_s = ?, exit_code = ?, attempts = ?, log_tail = ?"
                " WHERE run_id = ?",
                (status, failure, reason, feats, marker.get("started_at"), marker.get("finished_at"), marker.get("wall_s"), marker.get("cpu_s"),
                 marker.get("exit_code"), marker.get("attempts", 0), marker.get("log_tail"), run_id))

    # ---- housekeeping ----------------------------------------------------------------------

    def gc(self, dry_run: bool = False) -> dict:
        """Remove folders (and rows) of failed runs, orphan run folders, and dead processes' temp folders.

        A failed run's row goes with its folder, so the next campaign runs it again.
        """
        return self.gc_apply(self.gc_plan(), dry_run)

    def gc_plan(self) -> dict:
        """What ``gc`` would remove as seen now: failed rows and folders with no row."""
        failed = {r["run_id"]: r["finished_at"] for r in
                  self._db.execute("SELECT run_id, finished_at FROM runs WHERE status = 'failed'")}
        known = {r[0] for r in self._db.execute("SELECT run_id FROM runs")}
        orphans = [folder for shard in sorted(self.runs_dir.iterdir()) if shard.is_dir()
                   for folder in sorted(shard.iterdir()) if folder.name not in known]
        return {"failed": failed, "orphans": orphans, "taken_at": time.time()}

    def gc_apply(self, plan: dict, dry_run: bool = False) -> dict:
        """Remove what ``plan`` found, re-checking each item: a run claimed, rerun or committed
        since the plan was taken (another process's campaign) is kept."""
        removed = {"failed": [], "orphans": [], "temp": [], "bytes": 0}

        def drop(path: Path):
            removed["bytes"] += sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
            if not dry_run:
                shutil.rmtree(path, ignore_errors=True)

        failed = plan["failed"]
        if failed and not dry_run:
            # Rows first, in one transaction, and only those still failed as planned: a rerun
            # under way has set its row to running and keeps it.
            with self._write():
                still = [rid for rid, fin in failed.items() if self._db.execute(
                    "SELECT 1 FROM runs WHERE run_id = ? AND status = 'failed' AND finished_at IS ?",
                    (rid, fin)).fetchone()]
                self._db.executemany("DELETE FROM runs WHERE run_id = ?", [(rid,) for rid in still])
        else:
            still = list(failed)
        for rid in still:
            marker = self.marker(rid)
            # The folder the failed row described (or a damaged one without its marker: no run
            # is ever in progress under runs/), not one a new run has committed since.
            if self.folder(rid).exists() and (marker is None or marker.get("finished_at") == failed[rid]):
                drop(self.folder(rid))
            removed["failed"].append(rid)
        for folder in plan["orphans"]:
            if not folder.is_dir() or self.get(folder.name) is not None:
                continue   # gone, or claimed since the plan: a run of someone's
            marker = self.marker(folder.name)
            if marker is not None and marker.get("finished_at", 0) >= plan["taken_at"]:
                continue   # committed after the plan
            drop(folder)
            removed["orphans"].append(str(folder.relative_to(self.path)))
        for entry in sorted(self.tmp_dir.iterdir()):
            if _stale_temp(entry.name):
                drop(entry)
                removed["temp"].append(entry.name)
        return removed


def _stale_temp(name: str) -> bool:
    """Whether a ``tmp`` entry belongs to no live process (a parked old folder, or a dead owner's run)."""
    parts = name.split(".")
    if parts[0] == "trash":
        return True
    if len(parts) < 5:
        return False
    # <id>.<host>.<pid>.<start>.<rand>: hosts may contain dots, so read from both ends.
    pid = int(parts[-3]) if parts[-3].isdigit() else None
    return not owner_alive(".".join(parts[1:-3]), pid, parts[-2])


def _decode(row: sqlite3.Row) -> dict:
    out = dict(row)
    for key in ("label", "identity", "features"):
        if out.get(key) is not None:
            out[key] = json.loads(out[key])
    return out
