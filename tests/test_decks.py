"""The committed example decks (decks/) are what `tomatodem deck` writes today, byte for byte."""

import subprocess
import sys
from pathlib import Path

import pytest

DECKS = Path(__file__).resolve().parent.parent / "decks" / "liggghts"
TOMATODEM = Path(sys.executable).with_name("tomatodem")


@pytest.mark.parametrize("case", ["paper-enhanced", "paper-traditional"])
def test_committed_deck_is_what_the_tool_writes(tmp_path, case):
    out = tmp_path / case
    subprocess.run([str(TOMATODEM), "deck", "--solver", "liggghts", "--case", case, "--out", str(out),
                    "--store", str(tmp_path / "store")], check=True, capture_output=True)
    committed = sorted(p.name for p in (DECKS / case).iterdir())
    assert committed == sorted(p.name for p in out.iterdir()) and "deck.lmp" in committed
    changed = [name for name in committed if (DECKS / case / name).read_bytes() != (out / name).read_bytes()]
    assert not changed, f"run `make decks` if the change is meant: {changed}"
