"""The real ``tomatodem`` entry point (``tomatodem.cli.main``: its exit codes and messages), run
in this process so that the many invocations of the hardening and fuzz tests stay fast."""

from __future__ import annotations

import contextlib
import io
import json
import sys


def tomatodem(*args: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``tomatodem ARGS``; any exception other than the exit
    propagates, so a traceback fails the calling test."""
    from tomatodem.cli import main

    out, err = io.StringIO(), io.StringIO()
    argv = sys.argv
    sys.argv = ["tomatodem", *map(str, args)]
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            main()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.argv = argv
    return code, out.getvalue(), err.getvalue()


def tomatodem_json(*args) -> dict:
    """The JSON document of a ``tomatodem ... --json`` that must succeed."""
    code, out, err = tomatodem(*args)
    assert code == 0, err or out
    return json.loads(out)

