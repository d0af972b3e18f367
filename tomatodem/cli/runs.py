"""``tomatodem runs``: look into a run store and tidy it (list, show, gc, release, rerun-failed)."""

from __future__ import annotations

import datetime as dt
import json

import click

from ..errors import CaseError
from ..runner.store import STATUSES, RunStore, owner_alive
from ._output import emit, fail, json_option

store_option = click.option(
    "--store", "store_dir", default="runs", envvar="TOMATODEM_STORE", show_default=True,
    type=click.Path(file_okay=False), help="Run store folder (or set TOMATODEM_STORE).")


class _Group(click.Group):
    def invoke(self, ctx):
        # Under `tomatodem` main() would catch this too; CliRunner and `python -m` would not.
        try:
            return super().invoke(ctx)
        except CaseError as exc:
            fail(str(exc))


def _open(store_dir: str) -> RunStore:
    return RunStore(store_dir, create=False)


def _when(ts) -> str:
    return "" if ts is None else dt.datetime.fromtimestamp(ts, dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%SZ")


def _state(row: dict) -> str:
    if row["status"] == "running" and not owner_alive(row["owner_host"], row["owner_pid"], row["owner_start"]):
        return "stale"  # its owner died: the next campaign redoes it
    return row["status"]


@click.group(cls=_Group)
def runs():
    """Inspect and tidy a run store."""


@runs.command("list")
@store_option
@click.option("--status", type=click.Choice(STATUSES), help="Only runs with this status.")
@json_option
def list_runs(store_dir, status, as_json):
    """One line per run: id, status, solver, wall time, start, label or failure reason."""
    store = _open(store_dir)
    rows = store.rows(status)
    summary = [{"run_id": r["run_id"], "status": r["status"], "state": _state(r), "solver": r["solver"],
                "wall_s": r["wall_s"], "cpu_s": r["cpu_s"], "started_at": r["started_at"], "attempts": r["attempts"],
                "failure": r["failure"], "reason": r["reason"], "label": r["label"]} for r in rows]
    lines = [f"{'RUN ID':12}  {'STATUS':7}  {'SOLVER':8}  {'WALL_S':>8}  {'CPU_S':>8}  {'STARTED (UTC)':20}  "
             "LABEL / REASON"]
    for s in summary:
        wall, cpu = ("" if s[k] is None else f"{s[k]:.2f}" for k in ("wall_s", "cpu_s"))
        note = json.dumps(s["label"], sort_keys=True) if s["label"] else ""
        if s["reason"]:
            note = f"{note}  {s['reason']}".strip()
        lines.append(f"{s['run_id'][:12]}  {s['state']:7}  {s['solver']:8}  {wall:>8}  {cpu:>8}  "
                     f"{_when(s['started_at']):20}  {note[:100]}")
    counts = {st: sum(1 for s in summary if s["status"] == st) for st in STATUSES}
    lines.append(f"{len(summary)} runs in {store.path}: " + ", ".join(f"{n} {st}" for st, n in counts.items()))
    emit({"store": str(store.path), "counts": counts, "runs": summary}, as_json, "\n".join(lines))


@runs.command("show")
@click.argument("run_id")
@store_option
@json_option
def show(run_id, store_dir, as_json):
    """Everything recorded about one run (RUN_ID may be a unique prefix)."""
    store = _open(store_dir)
    row = store.get(store.resolve(run_id))
    folder = store.folder(row["run_id"])
    files = ({str(p.relative_to(folder)): p.stat().st_size for p in sorted(folder.rglob("*")) if p.is_file()}
             if folder.is_dir() else {})
    result = dict(row, state=_state(row), folder=str(folder), complete=store.marker(row["run_id"]) is not None,
                  files=files)
    keys = ["run_id", "state", "solver", "folder", "complete", "started_at", "finished_at", "wall_s", "cpu_s",
            "timeout_s", "exit_code", "attempts", "failure", "reason", "owner_host", "owner_pid"]
    lines = [f"{k}: {_when(result[k]) if k.endswith('_at') else result[k]}" for k in keys]
    lines.append(f"label: {json.dumps(row['label'], sort_keys=True)}")
    lines.append(f"identity: {json.dumps(row['identity'], sort_keys=True)}")
    lines.append(f"features: {json.dumps(row['features'], sort_keys=True)}")
    lines.append("files: " + ", ".join(f"{n} ({s} B)" for n, s in files.items()))
    if row["log_tail"]:
        lines.append("log tail:\n" + row["log_tail"])
    emit(result, as_json, "\n".join(lines))


@runs.command("gc")
@store_option
@click.option("--dry-run", is_flag=True, help="Say what would be removed, remove nothing.")
@json_option
def gc(store_dir, dry_run, as_json):
    """Remove failed runs (folder and index entry), orphan folders and dead runs' temp folders."""
    store = _open(store_dir)
    removed = store.gc(dry_run=dry_run)
    verb = "would remove" if dry_run else "removed"
    lines = [f"{verb} {len(removed['failed'])} failed run(s), {len(removed['orphans'])} orphan folder(s), "
             f"{len(removed['temp'])} temp folder(s): {removed['bytes'] / 1e6:.2f} MB"]
    lines += [f"  failed  {rid}" for rid in removed["failed"]]
    lines += [f"  orphan  {p}" for p in removed["orphans"]]
    lines += [f"  temp    tmp/{p}" for p in removed["temp"]]
    emit(dict(removed, store=str(store.path), dry_run=dry_run), as_json, "\n".join(lines))


@runs.command("release")
@click.argument("run_id")
@store_option
@json_option
def release(run_id, store_dir, as_json):
    """Give back the claim on a run whose owner is gone (e.g. another host that went down)."""
    store = _open(store_dir)
    row = store.release_claim(store.resolve(run_id))
    emit({"run_id": row["run_id"], "released_from": {"host": row["owner_host"], "pid": row["owner_pid"]}}, as_json,
         f"released {row['run_id'][:12]} (was claimed by pid {row['owner_pid']} on {row['owner_host']}): "
         "the next command that needs it runs it")


@runs.command("rerun-failed")
@store_option
@click.option("--failure", type=click.Choice(["crash", "timeout", "blowup", "read", "features", "worker", "launch"]),
              help="Only failed runs of this kind.")
@click.option("--timeout-s", type=click.FloatRange(1.0, 30 * 86400.0), default=None,
              help="A new timeout per run (default: each run's own); more time reruns a timed-out run.")
@click.option("--jobs", type=click.IntRange(1, 1024), default=1, show_default=True, help="Solver runs at a time.")
@click.option("--no-progress", is_flag=True)
@json_option
def rerun_failed(store_dir, failure, timeout_s, jobs, no_progress, as_json):
    """Run the store's failed runs again from the decks in their folders (a fixed solver, more memory,
    a machine that was overloaded). Features are the commands' own: the next campaign reads them."""
    from ..runner.rerun import rerun_failed as rerun

    store = _open(store_dir)
    results, skipped = rerun(store, failure, timeout_s, jobs, progress=not no_progress)
    out = {"rerun": [{"run_id": r.run_id, "status": r.status, "reason": r.reason} for r in results],
           "skipped": [{"run_id": rid, "why": why} for rid, why in skipped]}
    n_ok = sum(r.ok for r in results)
    lines = [f"reran {len(results)} failed run(s): {n_ok} done, {len(results) - n_ok} failed again; "
             f"{len(skipped)} could not be rerun"]
    lines += [f"  {r.run_id[:12]}  {r.status:6}  {r.reason or ''}" for r in results]
    lines += [f"  {rid[:12]}  skipped  {why}" for rid, why in skipped]
    emit(out, as_json, "\n".join(lines))
