"""Force curves as pictures: what a user looks at first."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_force_curves(curves: dict, path: Path, title: str = "", peaks: dict | None = None) -> Path:
    """Force against physical test time for each labelled history table; ``peaks`` maps a
    label to [(time_s, force_N), ...] markers (e.g. the measured Fig. 9 peaks)."""
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for label, table in curves.items():
        ax.plot(table["time_s"], table["force_N"], lw=1.0, label=label)
    for label, points in (peaks or {}).items():
        t, f = zip(*points)
        ax.plot(t, f, "k*", ms=10, label=label)
    ax.set_xlabel("time in the physical test (s)")
    ax.set_ylabel("blade force (N)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
