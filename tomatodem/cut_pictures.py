"""Pictures of the cut: the stem's cross-section under the blade at chosen times, drawn from a
stored run's frames (output.frames), so the same run folder always gives the same picture and no
solver runs for it.

The blade is a plate normal to the stem axis (x) centred on x = 0; the section shows the
particles whose spheres reach into the blade's slab, seen along x (y across, z up), coloured by
layer, with the bonds broken by then inside the slab marked at their midpoints and the blade's
outline where it is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .frames import RunFrames, read_frames

_LAYER_COLOURS = ("#8c6d31", "#2ca25f", "#3182bd", "#756bb1")


def _folder(source) -> Path:
    """A run folder from an Outcome or a RunResult (both have ``.folder``) or a path."""
    return Path(getattr(source, "folder", source))


def nearest_frame(frames: RunFrames, time_s: float) -> int:
    return int(np.argmin(np.abs(frames.time_s - time_s)))


def section(frames: RunFrames, f: int) -> dict:
    """What the picture of frame ``f`` shows, as arrays: the particles in the blade's slab
    (indices), the broken bonds whose midpoint is in it (indices), and the slab's half width."""
    blade = frames.blade[f]
    half = float(np.abs(blade[..., 0]).max())      # the blade's half thickness along x
    pos = frames.positions[f]
    inside = np.flatnonzero(np.abs(pos[:, 0]) <= half + frames.radii)
    broken = np.flatnonzero(~frames.intact(f))
    mid = pos[frames.bonds[broken]].mean(axis=1)
    return {"particles": inside, "broken": broken[np.abs(mid[:, 0]) <= half], "half_width_m": half,
            "step": int(frames.steps[f]), "time_s": float(frames.time_s[f])}


def cut_pictures(source, times, path, titles=None) -> dict:
    """Draw the section at each of ``times`` (test time, s; the nearest frame is used) side by
    side into the PNG ``path``. ``source``: an Outcome, a RunResult or a run folder whose case
    had output.frames > 0. Returns what was drawn (per picture: frame step and time, particle
    and broken-bond counts) for the report's text."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    frames = read_frames(_folder(source))
    times = list(times)
    fig, axes = plt.subplots(1, len(times), figsize=(4.2 * len(times), 4.4), squeeze=False)
    drawn = []
    for k, (ax, t) in enumerate(zip(axes[0], times)):
        f = nearest_frame(frames, t)
        s = section(frames, f)
        pos = frames.positions[f]
        idx = s["particles"]
        colours = [_LAYER_COLOURS[int(frames.layer[i]) % len(_LAYER_COLOURS)] for i in idx]
        ax.add_collection(PatchCollection([Circle((pos[i, 1], pos[i, 2]), frames.radii[i]) for i in idx],
                                          facecolor=colours, edgecolor="none", alpha=0.8))
        mid = pos[frames.bonds[s["broken"]]].mean(axis=1)
        ax.plot(mid[:, 1], mid[:, 2], "x", color="#d62728", ms=3, mew=0.8, label="broken bond")
        blade = frames.blade[f].reshape(-1, 3)
        ax.fill_between([blade[:, 1].min(), blade[:, 1].max()], blade[:, 2].min(), blade[:, 2].max(),
                        color="0.6", alpha=0.35, lw=0, label="blade")
        lo, hi = frames.positions[0].min(axis=0), frames.positions[0].max(axis=0)
        margin = 2 * float(frames.radii.max())
        ax.set_xlim(lo[1] - margin, hi[1] + margin)
        ax.set_ylim(lo[2] - margin, hi[2] + margin)
        ax.set_aspect("equal")
        ax.set_xlabel("y (m)")
        ax.set_ylabel("z (m)")
        title = titles[k] if titles else f"t = {s['time_s']:.3g} s"
        ax.set_title(f"{title}\n{len(idx)} particles, {len(s['broken'])} broken bonds in the slab", fontsize=9)
        drawn.append({"time_s": s["time_s"], "step": s["step"], "particles": int(len(idx)),
                      "broken_bonds": int(len(s["broken"]))})
    handles = [plt.Line2D([], [], ls="", marker="o", color=_LAYER_COLOURS[i % len(_LAYER_COLOURS)], label=name)
               for i, name in enumerate(frames.layer_names)]
    fig.legend(handles=handles + axes[0][0].get_legend_handles_labels()[0], loc="lower center",
               ncol=len(handles) + 2, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # No timestamp or version in the file: the same run gives the same bytes.
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)
    return {"path": str(path), "pictures": drawn}
