"""Deck rendering shared by the solver backends.

LIGGGHTS decks can run shell commands and YADE scripts are Python, so nothing a user
typed may reach a deck as text. Templates get numbers through the ``num`` filter, which
accepts only finite ints and floats and writes floats so they read back bit-exactly.
Names in a deck (file names, style keywords) are written in the template or chosen by
code from fixed sets, never taken from a case.
"""

from __future__ import annotations

import math
import numbers

import jinja2
import numpy as np

from .. import TEMPLATES_DIR


def num(value) -> str:
    """A finite int or float as deck text; anything else (bool, str, NaN, inf) raises."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"deck numbers must be int or float, got {type(value).__name__}: {value!r}")
    if isinstance(value, numbers.Integral):
        return str(int(value))
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"deck numbers must be finite, got {x!r}")
    return format(x, ".17g")


def num_column(values) -> list[str]:
    """``num`` of every entry of a 1-D int or float array, the same text, checked once per array:
    a bond file has ~10^5 numbers and the run store renders it for every run it looks up."""
    a = np.asarray(values)
    if a.dtype.kind in "iu":
        return [str(v) for v in a.tolist()]
    if a.dtype.kind != "f":
        raise TypeError(f"deck numbers must be int or float, got an array of {a.dtype}")
    if not np.all(np.isfinite(a)):
        raise ValueError("deck numbers must be finite, got a non-finite entry")
    return [format(v, ".17g") for v in a.tolist()]


def environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES_DIR)),
        undefined=jinja2.StrictUndefined,
        autoescape=False,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["num"] = num
    return env


def render(template: str, **context) -> str:
    """Render ``templates/<template>`` with ``context``; undefined names raise."""
    return environment().get_template(template).render(**context)
