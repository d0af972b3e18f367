"""PNG plots: half-normal plot of screen effects, response-surface contours."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display on the machines this runs on

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402


def half_normal_quantiles(m: int) -> np.ndarray:
    """Half-normal plotting positions for m ordered |effects| (Daniel's (i - 0.5) / m rule)."""
    return stats.norm.ppf(0.5 + 0.5 * (np.arange(1, m + 1) - 0.5) / m)


def half_normal_plot(names, effects, significant, path: str | Path, title: str = "Half-normal plot") -> Path:
    """|effect| against half-normal quantiles, the significant effects labelled."""
    effects = np.abs(np.asarray(effects, dtype=float))
    order = np.argsort(effects, kind="stable")
    q = half_normal_quantiles(len(effects))
    significant = set(significant)
    fig, ax = plt.subplots(figsize=(6, 4.5), dpi=100)
    colours = ["tab:red" if names[i] in significant else "tab:blue" for i in order]
    ax.scatter(q, effects[order], c=colours, s=22)
    for qi, i in zip(q, order):
        if names[i] in significant:
            ax.annotate(names[i], (qi, effects[i]), xytext=(4, 2), textcoords="offset points", fontsize=9)
    ax.set_xlabel("half-normal quantile")
    ax.set_ylabel("|effect| (response units)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, metadata={"Software": None})  # no version/date stamp: same input, same bytes
    plt.close(fig)
    return path


def surface_plot(predict, names: tuple[str, str], fixed: dict, path: str | Path, title: str = "",
                 label: str = "response", n: int = 41) -> Path:
    """Contours of ``predict`` over two coded factors in [-1, 1]^2, others held at ``fixed``.

    ``predict`` takes a dict of coded arrays by factor name and returns the response array.
    """
    g = np.linspace(-1.0, 1.0, n)
    a, b = np.meshgrid(g, g)
    levels = {k: np.full_like(a, v) for k, v in fixed.items()}
    levels[names[0]], levels[names[1]] = a, b
    z = predict(levels)
    fig, ax = plt.subplots(figsize=(5.5, 4.5), dpi=100)
    cs = ax.contourf(a, b, z, levels=15, cmap="viridis")
    ax.contour(a, b, z, levels=15, colors="k", linewidths=0.4)
    fig.colorbar(cs, ax=ax, label=label)
    ax.set_xlabel(f"{names[0]} (coded)")
    ax.set_ylabel(f"{names[1]} (coded)")
    ax.set_title(title or f"{names[0]} x {names[1]}; others at {fixed}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    return path
