"""How every command reports: a human table by default, one JSON document with --json."""

import json
import sys

import click

from ..jsonsafe import plain

json_option = click.option("--json", "as_json", is_flag=True, help="Print one JSON document instead of text.")


def with_options(options: list):
    """One decorator applying a list of click options in their order (options shared by a group's
    commands)."""
    def apply(f):
        for option in reversed(options):
            f = option(f)
        return f
    return apply


def emit(result: dict, as_json: bool, text: str | None = None) -> None:
    """Print ``result`` as JSON, or ``text`` (falling back to key: value lines)."""
    if as_json:
        click.echo(json.dumps(plain(result), indent=2, sort_keys=False))
        return
    if text is None:
        text = "\n".join(f"{k}: {v}" for k, v in result.items())
    click.echo(text)


def fail(message: str, code: int = 2):
    """Exit with a user-facing error; code 2 means bad input (click's convention)."""
    click.echo(f"error: {message}", err=True)
    sys.exit(code)
