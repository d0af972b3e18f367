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
    return _save(fig, ax, path, title, legend_size=8)


MARKERS = ("k*", "bs", "g^", "rD", "mv")


def plot_force_band(band: dict, path: Path, label: str, curves: dict | None = None, peaks: dict | None = None,
                    title: str = "") -> Path:
    """An ensemble of force curves as its mean and a +-1 sd band (``campaign.ensemble.band``),
    with single labelled history tables beside it and peak markers (label -> [(time, force)])."""
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    t, mean, sd = band["time_s"], band["mean"], band["sd"]
    ax.fill_between(t, mean - sd, mean + sd, color="C0", alpha=0.25, lw=0)
    ax.plot(t, mean, color="C0", lw=1.4, label=label)
    for k, (name, table) in enumerate((curves or {}).items(), start=1):
        ax.plot(table["time_s"], table["force_N"], lw=0.8, color=f"C{k}", alpha=0.8, label=f"{name} (one packing)")
    for (name, points), style in zip((peaks or {}).items(), MARKERS):
        tt, ff = zip(*points)
        ax.plot(tt, ff, style, ms=9 if style == "k*" else 6, label=name)
    return _save(fig, ax, path, title, legend_size=7)


def _save(fig, ax, path: Path, title: str, legend_size: int) -> Path:
    ax.set_xlabel("time in the physical test (s)")
    ax.set_ylabel("blade force (N)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=legend_size)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
