"""A measured file is checked in full before any solver runs: each bad kind exits 2 naming the
column, the row and what is allowed, and the run store stays empty (nothing was started)."""

import subprocess
import sys
from pathlib import Path

import pytest

TINY_CASE = Path(__file__).resolve().parent.parent / "reference" / "measured" / "tiny-case.toml"
# The tiny case: 6 mm stroke at 2 mm/s, so the model's times run 0..3 s.


def tomatodem(*args):
    return subprocess.run([sys.executable, "-c", "from tomatodem.cli import main; main()", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def curve(times, forces, header="time_s,force_N"):
    return header + "\n" + "".join(f"{t},{f}\n" for t, f in zip(times, forces))


GOOD_T = [f"{0.1 * k:.1f}" for k in range(25)]
GOOD_F = [f"{0.5 + 0.01 * k:.2f}" for k in range(25)]


def with_cell(values, row, text):
    """``values`` with data row ``row`` (0-based) replaced by ``text``."""
    return values[:row] + [text] + values[row + 1:]


CASES = {
    # kind: (file content, words the message must carry: field, row, allowed range)
    "text cell in a curve": (curve(GOOD_T, with_cell(GOOD_F, 2, "abc")),
                             ["column force_N", "row 4", "[-1e+06, 1e+06] N", "'abc'"]),
    "NUL byte in a curve": (curve(GOOD_T, with_cell(GOOD_F, 5, "1\x002")), ["row 7", "NUL"]),
    "NaN force": (curve(GOOD_T, with_cell(GOOD_F, 3, "nan")), ["column force_N", "row 5", "finite number"]),
    "a force of 1e308": (curve(GOOD_T, with_cell(GOOD_F, 0, "1e308")), ["column force_N", "row 2", "1e+06"]),
    "negative time": (curve(with_cell(GOOD_T, 0, "-0.5"), GOOD_F), ["column time_s", "row 2", "[0, 1e+06] s"]),
    "huge time": (curve(with_cell(GOOD_T, 24, "1e12"), GOOD_F), ["column time_s", "row 26", "[0, 1e+06] s"]),
    "time standing still": (curve(with_cell(GOOD_T, 7, "0.6"), GOOD_F), ["column time_s", "row 9", "strictly increasing"]),
    "duplicate column": ("time_s,force_N,force_N\n" + "".join(f"{t},{f},{f}\n" for t, f in zip(GOOD_T, GOOD_F)),
                         ["column force_N", "appears twice"]),
    "a ragged row": (curve(GOOD_T, GOOD_F).replace("0.3,0.53\n", "0.3,0.53,7\n"), ["row 5", "3 cells", "2 columns"]),
    "curve after the stroke": (curve([f"{100 + k}" for k in range(25)], GOOD_F),
                               ["column time_s", "0 samples within", "[0, 3] s"]),
    "not UTF-8": ("time_s,force_N\n0,1\n".encode() + b"\xff\xfe,1\n", ["row 3", "UTF-8"]),
    "text in a peaks file": ("peak,force_N,time_s\nfirst,1.0,1.0\nsecond,big,2.0\n",
                             ["column force_N", "row 3", "[0, 1e+06] N", "'big'"]),
    "NaN peak": ("peak,force_N,time_s\nfirst,nan,1.0\nsecond,2.0,2.0\n", ["column force_N", "row 2", "finite"]),
    "a peak missing": ("peak,force_N,time_s\nfirst,1.0,1.0\n", ["column peak", "no 'second' row"]),
    "a peak twice": ("peak,force_N,time_s\nfirst,1.0,1.0\nsecond,2.0,2.0\nfirst,1.5,1.5\n",
                     ["column peak", "row 4", "each peak once"]),
    "a peak beyond the stroke": ("peak,force_N,time_s\nfirst,1.0,1.0\nsecond,2.0,3.5\n",
                                 ["column time_s", "second peak at 3.5 s", "[0, 3] s"]),
    "first peak above the largest": ("peak,force_N,time_s\nfirst,3.0,1.0\nsecond,2.0,2.0\n",
                                     ["column force_N", "row 2", "largest"]),
}


@pytest.mark.parametrize("kind", list(CASES))
def test_a_bad_measured_file_is_refused_before_any_solver_runs(tmp_path, kind):
    content, words = CASES[kind]
    path = tmp_path / "m.csv"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    res = tomatodem("diagnose", "--case", TINY_CASE, "--measured", path, "--store", tmp_path / "store",
                    "--out", tmp_path / "out", "--jobs", 1)
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("error: measured m.csv"), res.stderr
    assert "Traceback" not in res.stderr
    for w in words:
        assert w in res.stderr, (w, res.stderr)
    assert not (tmp_path / "store").exists() and not (tmp_path / "out").exists()


def test_a_good_file_passes_the_check_without_a_run(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text(curve(GOOD_T, GOOD_F))
    res = tomatodem("diagnose", "--case", TINY_CASE, "--measured", path, "--store", tmp_path / "store", "--check")
    assert res.returncode == 0 and "25 samples" in res.stdout and "ok" in res.stdout, res.stderr
    assert not (tmp_path / "store").exists()


def test_a_long_bad_cell_is_cut_in_the_message(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text(curve(GOOD_T, with_cell(GOOD_F, 1, "x" * 100_000)))
    res = tomatodem("diagnose", "--case", TINY_CASE, "--measured", path, "--store", tmp_path / "store", "--check")
    assert res.returncode == 2 and "row 3" in res.stderr and len(res.stderr) < 400, res.stderr[:400]
