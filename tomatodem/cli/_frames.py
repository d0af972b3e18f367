"""The options a one-run command shares for seeing the run: ``--frames N`` (the solver writes
N particle frames during the run: ``output.frames``) and ``--vtk DIR`` (the run's frames as a
ParaView series, docs/frames.md)."""

from pathlib import Path

import click

from ..errors import CaseError
from ..frames import read_frames
from ..vtk_series import write_series


def frames_options(command):
    command = click.option("--vtk", "vtk_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
                           help="Write the run's frames as a ParaView time series (run.pvd) into this folder.")(command)
    return click.option("--frames", type=click.IntRange(0, 10000), default=None,
                        help="Particle frames the solver writes during the run (sets output.frames; 0 = none).")(command)


def with_frames(case, frames: int | None, vtk_dir: Path | None):
    """The case with ``--frames`` applied; refuses ``--vtk`` on a case that writes no frames."""
    if frames is not None:
        case = case.with_values({"output.frames": frames})
    if vtk_dir is not None and not case.output.frames:
        raise CaseError("output.frames", "--vtk needs frames: pass --frames N (N >= 1) or set output.frames")
    return case


def write_pvd(run_folder: Path, vtk_dir: Path | None) -> Path | None:
    """The run's ParaView series in ``vtk_dir`` (None: not asked for)."""
    return None if vtk_dir is None else write_series(read_frames(run_folder), vtk_dir)
