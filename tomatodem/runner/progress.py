"""One progress line for a batch of runs: done, failed, running, remaining, ETA.

On a terminal the line is rewritten in place; into a file or pipe (CI logs, ``nohup``) a plain
line is written only when a count changes, so a log stays readable.
"""

from __future__ import annotations

import sys
import time


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    def __init__(self, total: int, stream=None, enabled: bool = True):
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self._t0 = time.monotonic()
        self._last = None
        self._width = 0

    def line(self, done: int, failed: int, running: int, stored: int, ran: int, now: float | None = None) -> str:
        """``ran``: runs executed (not answered from the store) so far; the ETA is their rate."""
        remaining = self.total - done - failed - running
        elapsed = (now if now is not None else time.monotonic()) - self._t0
        left = remaining + running
        if left == 0:
            eta = "0:00"
        elif ran:
            eta = _clock(elapsed / ran * left)
        else:
            eta = "?"
        from_store = f" ({stored} from store)" if stored else ""
        return (f"runs: {done}/{self.total} done{from_store}, {failed} failed, {running} running, "
                f"{remaining} remaining, ETA {eta}")

    def update(self, done: int, failed: int, running: int, stored: int, ran: int) -> None:
        if not self.enabled:
            return
        key = (done, failed, running)
        text = self.line(done, failed, running, stored, ran)
        if self.tty:
            pad = max(0, self._width - len(text))
            self.stream.write("\r" + text + " " * pad)
            self._width = len(text)
        elif key != self._last:
            self.stream.write(text + "\n")
        self._last = key
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
