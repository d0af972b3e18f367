"""The README is a manual: every command it shows exists with the options it shows, the tour's
cheap commands run for real, the paths it names exist, and it stays short and free of history
(dated and superseded figures belong in docs/journal.md)."""

from __future__ import annotations

import json
import re
import shlex
import tomllib
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from tomatodem.cli import cli

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()

FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.M | re.S)
SPAN = re.compile(r"`([^`\n]+)`")

# Commands of the tour that answer in seconds without a solver: run for real.
CHEAP = {("case", "list"), ("case", "show"), ("case", "validate"), ("case", "schema"),
         ("specimen", "build"), ("doe", "screen"), ("doe", "bbd"), ("rsm", "fit"), ("rsm", "solve")}

# History and dates: the README says what is, docs/journal.md how it came to be.
DATED = re.compile(r"\b\d{4}-\d{2}-\d{2}\b|\b(January|February|March|April|May|June|July|August|"
                   r"September|October|November|December) \d{4}\b")
HISTORICAL = re.compile(r"\b(before the|earlier|used to|was|were|previous(ly)?|formerly|superseded|"
                        r"no longer|until now|so far|at first|has been|have been)\b", re.I)

# Top-level folders a README path may start with (build/, runs/ and campaigns/ are made by
# commands, not committed).
REPO_DIRS = ("docs/", "tomatodem/", "tests/", "reference/", "benchmarks/", "templates/", "decks/",
             "studies/", "liggghts-fix/")


def _prose() -> str:
    return FENCE.sub("", README)


def _section(title: str) -> str:
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", README, re.M | re.S)
    assert match, f"README has no section '## {title}'"
    return match.group(1)


def _shown_commands() -> list[str]:
    """Every `tomatodem ...` line of a code block, every inline `tomatodem ...` span, and the
    first column of the commands table (shown there without the leading `tomatodem`)."""
    shown = [line.strip() for block in FENCE.findall(README) for line in block.splitlines()
             if line.strip().startswith("tomatodem ")]
    shown += [s for s in SPAN.findall(_prose()) if s.startswith("tomatodem ")]
    for row in _section("The commands").splitlines():
        cells = row.split(" | ")
        if row.startswith("| `") and len(cells) >= 2:
            shown += ["tomatodem " + s for s in SPAN.findall(cells[0].lstrip("| "))]
    return [s.replace("\\|", "|") for s in shown]


def _resolve(words: list[str]) -> list[tuple[list[str], click.Command]]:
    """The command paths a shown command names ('doe screen|anova' names two) and their click
    commands; a path that does not exist fails here."""
    paths = [([], cli)]
    for word in words:
        if not isinstance(paths[0][1], click.Group):
            break
        nxt = []
        for path, group in paths:
            for name in word.split("|"):
                command = group.get_command(click.Context(group), name)
                assert command is not None, f"README shows `tomatodem {' '.join(path + [name])}`: no such command"
                nxt.append((path + [name], command))
        paths = nxt
    assert paths[0][0], "README shows a bare `tomatodem`"
    return paths


def _options(command: click.Command) -> set[str]:
    return {opt for p in command.params for opt in (*p.opts, *p.secondary_opts)} | {"--help"}


SHOWN = _shown_commands()


def test_readme_shows_commands():
    assert len(SHOWN) >= 20, SHOWN


@pytest.mark.parametrize("shown", SHOWN)
def test_every_shown_command_exists_with_its_options(shown):
    words = shown.split()[1:]
    for path, command in _resolve(words):
        result = CliRunner().invoke(cli, [*path, "--help"], prog_name="tomatodem")
        assert result.exit_code == 0, result.output
        assert f"Usage: tomatodem {' '.join(path)}" in result.output
        if not isinstance(command, click.Group):
            unknown = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", shown)) - _options(command)
            assert not unknown, f"`{shown}`: tomatodem {' '.join(path)} has no {sorted(unknown)}"


def test_every_command_is_shown():
    """A command added to the CLI is a command the manual has to show."""
    shown = {tuple(path) for s in SHOWN for path, _ in _resolve(s.split()[1:])}
    for name in cli.list_commands(click.Context(cli)):
        command = cli.get_command(click.Context(cli), name)
        subs = command.list_commands(click.Context(command)) if isinstance(command, click.Group) else []
        for path in [(name, sub) for sub in subs] or [(name,)]:
            assert path in shown, f"README does not show `tomatodem {' '.join(path)}`"


def _run(line: str, cwd: Path) -> tuple[str, Path | None]:
    """Run one shown command in-process in ``cwd``; repository paths are taken from the clone.
    ``> FILE`` writes the output there, as the shell would."""
    words = shlex.split(line)[1:]
    target = None
    if ">" in words:
        at = words.index(">")
        words, target = words[:at], cwd / words[at + 1]
    args = [str(ROOT / w) if (ROOT / w).exists() and "/" in w else w for w in words]
    result = CliRunner().invoke(cli, args, catch_exceptions=False)
    assert result.exit_code == 0, f"`{line}` exited {result.exit_code}:\n{result.output}"
    assert result.output.strip(), f"`{line}` printed nothing"
    if target is not None:
        target.write_text(result.output)
    return result.output, target


PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*(\.[a-z]+)?$|\.\.\.|[|\[\]]")


def _runnable(shown: str) -> bool:
    """A shown command a user can paste: no alternatives, optional parts or NAME placeholders."""
    return not any(PLACEHOLDER.search(word) for word in shown.split()[1:])


CHEAP_SHOWN = [s for s in dict.fromkeys(SHOWN) if tuple(s.split()[1:3]) in CHEAP and _runnable(s)]


def test_the_tour_has_cheap_commands():
    assert len(CHEAP_SHOWN) >= 6, CHEAP_SHOWN


@pytest.mark.parametrize("line", CHEAP_SHOWN)
def test_cheap_shown_command_runs(line, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    output, written = _run(line, tmp_path)
    if written is not None and line.split()[1:3] == ["case", "show"]:
        tomllib.loads(written.read_text())
        _run(f"tomatodem case validate {written}", tmp_path)
    for word in shlex.split(line):
        if word.endswith(".npz"):
            assert (tmp_path / word).stat().st_size > 0


def test_built_in_cases_are_the_ones_listed():
    listed = re.findall(r"^- `([a-z0-9.-]+)`:", _section("Case files"), re.M)
    result = CliRunner().invoke(cli, ["case", "list", "--json"])
    assert result.exit_code == 0, result.output
    assert sorted(listed) == sorted(json.loads(result.output)["builtin"]), (listed, result.output)


def test_specimen_figure_is_what_the_command_builds():
    row = next(r for r in _section("What it measures").splitlines() if "specimen build" in r)
    particles, bonds = (int(n.replace(",", "")) for n in re.findall(r"([\d,]+) (?:particles|bonds) \(paper", row))
    command = SPAN.findall(row)[-1]
    result = CliRunner().invoke(cli, [*command.split()[1:], "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert (report["particles_total"], report["bonds_total"]) == (particles, bonds)


def test_named_paths_exist():
    spans = SPAN.findall(_prose()) + re.findall(r"\]\(([^)]+)\)", README)
    paths = {w.rstrip(".,)") for s in spans for w in s.split() if w.startswith(REPO_DIRS) and "<" not in w}
    assert paths
    missing = sorted(p for p in paths if not (ROOT / p).exists())
    assert not missing, f"README names paths that do not exist: {missing}"


def test_named_make_targets_exist():
    phony = re.search(r"^\.PHONY:(.*)$", (ROOT / "Makefile").read_text(), re.M).group(1).split()
    spans = SPAN.findall(_prose()) + [line for block in FENCE.findall(README) for line in block.splitlines()]
    shown = {m.group(1) for s in spans for m in [re.match(r"\s*make ([a-z]+)\b", s)] if m}
    assert {"setup", "test", "calibrate"} <= shown
    assert shown <= set(phony), shown - set(phony)


def test_named_tests_exist():
    for name in re.findall(r"pytest (tests/\S+?\.py)", README):
        assert (ROOT / name).is_file(), name


def test_readme_is_short():
    assert len(README.splitlines()) <= 260


def test_readme_has_no_dated_or_historical_remarks():
    dated = [line for line in README.splitlines() if DATED.search(line)]
    assert not dated, dated
    historical = [(m.group(0), line) for line in README.splitlines() for m in [HISTORICAL.search(line)] if m]
    assert not historical, historical


def test_historical_word_check_can_fail():
    assert HISTORICAL.search("the peak was 28.93 N before the Hilbert order")
    assert DATED.search("re-run on 2026-12-17")
    assert not HISTORICAL.search("error before and after")


def test_nothing_points_outside_the_repository():
    """The repository's own documents say what it is: no design notes or machine paths outside it."""
    outside = re.compile(r"\.\./shared|DESIGN\.md|/work/")
    files = [p for pattern in ("*.md", "*.py", "*.toml", "*.j2")
             for p in ROOT.rglob(pattern) if not {".venv", "build", "runs"} & set(p.relative_to(ROOT).parts)]
    hits = [f"{p.relative_to(ROOT)}:{n}" for p in files if p != Path(__file__)
            for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1) if outside.search(line)]
    assert not hits, hits
