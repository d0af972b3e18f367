"""One campaign at a time in a campaign folder.

A campaign reads its own CSVs back between steps (the ascent reads the screen's), so a second
one writing the same folder would mix two campaigns' results. The lock is an ``flock`` on a file
in the folder: the kernel drops it when the holding process ends however it ends, so a killed
campaign never leaves a stale lock to clear by hand.
"""

from __future__ import annotations

import fcntl
import os
import time
from contextlib import contextmanager
from pathlib import Path

from ..errors import CaseError

LOCK_NAME = ".campaign.lock"
_HELD: set[Path] = set()   # folders this process holds (the CLI takes the lock, then Campaign.run again)


@contextmanager
def campaign_lock(folder: Path):
    """Hold ``folder`` (created if need be) for this process; a CaseError (exit 2) if another
    process holds it. Re-entrant within a process."""
    key = Path(folder).resolve()
    if key in _HELD:
        yield
        return
    key.mkdir(parents=True, exist_ok=True)
    fd = os.open(key / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            raise CaseError("folder", f"{folder} is in use by another campaign ({holder}); wait for it to "
                                      "finish or give another --folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} since {time.strftime('%Y-%m-%d %H:%M:%S')}".encode(), 0)
        _HELD.add(key)
        try:
            yield
        finally:
            _HELD.discard(key)
    finally:
        os.close(fd)   # closing the descriptor releases the lock
