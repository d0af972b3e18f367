"""Running one deck folder as a solver process, and a local pool running N of them at a time.

``run_deck`` is the only place a solver process is started; the Dask backend calls it on the
worker, so both backends share the environment, timeout, retry and log handling.
"""

from __future__ import annotations

import ctypes
import os
import select
import shutil
import signal
import socket
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from .request import OUTPUT_NAME

# Thread-count knobs of the numeric libraries a solver may link. N runs in parallel on N cores
# must each stay on one core unless asked otherwise, or they oversubscribe the machine.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "GOTO_NUM_THREADS")

# An MPI singleton (LIGGGHTS run without mpirun) would otherwise fork an `orted` daemon into a
# session of its own: out of reach of the timeout's process-group kill, it lingers in the run
# folder after a killed run, and it costs ~0.2 s of start-up per run. Isolated, there is one
# process per run and nothing else.
_SOLO_MPI = {"OMPI_MCA_ess_singleton_isolated": "1"}

_LOG_LINES = 25
_LOG_CHARS = 6000
# How often a running solver's cancel flag and deadline are checked. Its exit is noticed at
# once (a pidfd), so this does not delay the next run.
_CHECK_S = 0.2

try:
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux: no parent-death signal, orphans may outlive us
    _prctl = None
_PR_SET_PDEATHSIG = 1


def _child_setup(parent_pid: int):
    """In the forked child before exec: die with the runner.

    The solver gets its own process group (so a timeout kills everything it started), which also
    detaches it from the terminal's SIGINT; the parent-death signal makes a SIGKILLed campaign
    take its solver processes with it instead of leaving them burning cores. (preexec_fn in a
    threaded process is safe here: the child only calls prctl and getppid before exec.)
    """
    if _prctl is not None:
        _prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() != parent_pid:  # the runner died before prctl took effect
            os._exit(1)


def solver_env(profile, threads: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update({k: str(threads) for k in _THREAD_VARS})
    env.update(_SOLO_MPI)
    env.update(profile.env(threads))
    return env


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _tail(path: Path) -> str:
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - _LOG_CHARS))
            lines = fh.read().decode(errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join(lines[-_LOG_LINES:])


def log_tail(directory: Path, deck_names) -> str:
    """The end of the captured output and of every log file the solver wrote.

    Solvers keep their own logs (LIGGGHTS with ``-screen none`` reports an ERROR only in its log
    file), so the captured stdout/stderr alone often says nothing.
    """
    parts = []
    logs = sorted(p for p in directory.iterdir()
                  if p.is_file() and p.name not in deck_names and p.name != OUTPUT_NAME
                  and "log" in p.name.lower())
    for path in [directory / OUTPUT_NAME, *logs]:
        text = _tail(path)
        if text.strip():
            parts.append(f"==> {path.name} <==\n{text}")
    return "\n".join(parts)[-_LOG_CHARS:]


def _error_line(tail: str) -> str:
    lines = [ln.strip() for ln in tail.splitlines() if ln.strip() and not ln.startswith("==>")]
    for ln in reversed(lines):
        if "error" in ln.lower():
            return ln
    return lines[-1] if lines else "no output"


def _write_deck(files: dict[str, bytes], directory: Path) -> None:
    for name, data in files.items():
        path = directory / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def _clear(directory: Path) -> None:
    for entry in directory.iterdir():
        if entry.is_dir():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def _reap(proc: subprocess.Popen, block: bool) -> float | None:
    """Reap the solver if it has exited; return its CPU seconds (from wait4), else None.

    wait4 instead of Popen.wait, because its rusage is the only record of the CPU time the run
    got: wall time over CPU time shows how contended the machine was.
    """
    pid, status, usage = os.wait4(proc.pid, 0 if block else os.WNOHANG)
    if pid == 0:
        return None
    proc.returncode = os.waitstatus_to_exitcode(status)
    return usage.ru_utime + usage.ru_stime


def _launch_once(profile, directory: Path, env: dict, timeout_s: float, cancel) -> tuple[int | None, str, float]:
    """One solver process: (exit code or None, how it ended: exited/timeout/cancelled, CPU seconds)."""
    argv = [str(a) for a in profile.argv(directory)]
    with open(directory / OUTPUT_NAME, "wb") as out:
        proc = subprocess.Popen(argv, cwd=directory, env=env, stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=lambda parent=os.getpid(): _child_setup(parent))
    deadline = time.monotonic() + timeout_s
    exited = select.poll()
    pidfd = os.pidfd_open(proc.pid)
    exited.register(pidfd, select.POLLIN)
    try:
        while True:
            cpu = _reap(proc, block=False)
            if cpu is not None:
                return proc.returncode, "exited", cpu
            left = deadline - time.monotonic()
            how = "cancelled" if cancel.is_set() else "timeout" if left <= 0 else None
            if how:
                _kill_group(proc)
                return None, how, _reap(proc, block=True)
            exited.poll(1000 * min(_CHECK_S, left))
    finally:
        os.close(pidfd)
        # Whatever the solver forked must not outlive the run either.
        _kill_group(proc)


def run_deck(files: dict[str, bytes], profile, directory: Path, timeout_s: float, threads: int = 1,
             cancel: threading.Event | None = None) -> dict:
    """Write the deck into ``directory`` and run it there; return the outcome record (the marker).

    A crash (non-zero exit or a fatal signal) is retried once from a clean folder, because
    a solver killed by the machine (OOM, a node going down) is worth one more try and a real
    deck error costs only a second failure. A timeout is not retried; ``timeout_s`` bounds
    both attempts together. A solver that cannot be started at all (missing executable) ends
    as ``"launch"``.
    """
    directory = Path(directory)
    cancel = cancel or threading.Event()
    env = solver_env(profile, threads)
    started = time.time()
    t0 = time.monotonic()
    attempts, first_error, cpu_s = 0, None, 0.0
    while True:
        _clear(directory)
        _write_deck(files, directory)
        attempts += 1
        try:
            code, how, cpu = _launch_once(profile, directory, env, timeout_s - (time.monotonic() - t0), cancel)
        except OSError as exc:
            code, how, cpu = None, "launch", 0.0
            first_error = f"could not start {profile.argv(directory)[0]}: {exc}"
            break
        cpu_s += cpu
        if how == "exited" and code != 0 and attempts == 1 and not cancel.is_set():
            first_error = f"exit code {code}: {_error_line(log_tail(directory, files))}"
            continue
        break
    wall = time.monotonic() - t0
    tail = log_tail(directory, files)
    marker = {
        "exit_code": code,
        "ended": how,
        "attempts": attempts,
        "started_at": started,
        "finished_at": started + wall,
        "wall_s": wall,
        "cpu_s": cpu_s,
        "timeout_s": timeout_s,
        "threads": threads,
        "host": socket.gethostname(),
        "runner_pid": os.getpid(),   # the process that ran it: the campaign, or a Dask worker
        "workdir": str(directory),
        "argv": [str(a) for a in profile.argv(directory)],
        "log_tail": tail,
        "error": None if code == 0 else first_error if how == "launch" else _error_line(tail),
    }
    if first_error and how != "launch":
        marker["first_error"] = first_error
    return marker


class LocalExecutor:
    """``jobs`` solver processes at a time on this machine, each in its store work folder."""

    def __init__(self, jobs: int):
        self.slots = jobs
        self._pool = ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="tomatodem-run")
        self._cancel = threading.Event()

    def submit(self, request, workdir: Path):
        return self._pool.submit(run_deck, request.files, request.profile, workdir,
                                 request.timeout_s, request.threads, self._cancel)

    @staticmethod
    def collect(handle, workdir: Path) -> dict:
        return handle.result()

    def cancel_all(self) -> None:
        self._cancel.set()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
