"""Field rules: what one value of a case may be (a number in a range with its unit, a word of a
closed set, a flag, a line of text), each checked with a CaseError that names the field and
the allowed range. The case schema and the effects catalog both declare their fields with
these, so this module depends on nothing but the error type.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from .errors import CaseError, shown


@dataclass(frozen=True)
class Num:
    """A finite number in [lo, hi]; ``lo_open``/``hi_open`` make an end exclusive."""

    lo: float
    hi: float
    unit: str
    doc: str
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False

    def range_text(self) -> str:
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        kind = "an integer" if self.integer else "a number"
        unit = f" {self.unit}" if self.unit else ""
        fmt = (lambda v: str(int(v))) if self.integer else (lambda v: f"{v:g}")
        return f"{kind} in {left}{fmt(self.lo)}, {fmt(self.hi)}{right}{unit}"

    def valid_interval(self) -> tuple[float, float]:
        """The closed interval of allowed values: an open end moved inward by one float step."""
        lo = math.nextafter(self.lo, math.inf) if self.lo_open else self.lo
        hi = math.nextafter(self.hi, -math.inf) if self.hi_open else self.hi
        return float(lo), float(hi)

    def check(self, field: str, value):
        # bool is an int subclass in Python; `true` is never a valid number.
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CaseError(field, f"expected {self.range_text()}, got {type(value).__name__} {shown(value)}")
        if self.integer and not isinstance(value, int):
            raise CaseError(field, f"expected {self.range_text()}, got {shown(value)}")
        # An int is compared exactly (a 400-digit integer overflows a float, not the comparison).
        if isinstance(value, float) and not math.isfinite(value):
            raise CaseError(field, f"expected {self.range_text()}, got {value!r} (not finite)")
        too_low = value <= self.lo if self.lo_open else value < self.lo
        too_high = value >= self.hi if self.hi_open else value > self.hi
        if too_low or too_high:
            raise CaseError(field, f"expected {self.range_text()}, got {shown(value)}")
        return int(value) if self.integer else float(value)


@dataclass(frozen=True)
class Choice:
    """One of a closed set of words."""

    options: tuple[str, ...]
    doc: str

    def range_text(self) -> str:
        return "one of " + ", ".join(repr(o) for o in self.options)

    def check(self, field: str, value):
        if not isinstance(value, str) or value not in self.options:
            raise CaseError(field, f"expected {self.range_text()}, got {shown(value)}")
        return value


@dataclass(frozen=True)
class Flag:
    """true or false."""

    doc: str

    def range_text(self) -> str:
        return "true or false"

    def check(self, field: str, value):
        if not isinstance(value, bool):
            raise CaseError(field, f"expected true or false, got {shown(value)}")
        return value


_TEXT = re.compile(r"[ -~]{0,200}")  # printable ASCII, one line


@dataclass(frozen=True)
class Text:
    """Free single-line text, for humans only (it never reaches a deck)."""

    doc: str
    pattern: str | None = None

    def range_text(self) -> str:
        if self.pattern:
            return f"text matching {self.pattern}"
        return "printable single-line text of at most 200 characters"

    def check(self, field: str, value):
        if not isinstance(value, str) or not _TEXT.fullmatch(value):
            raise CaseError(field, f"expected {self.range_text()}, got {shown(value)}")
        if self.pattern and not re.fullmatch(self.pattern, value):
            raise CaseError(field, f"expected {self.range_text()}, got {shown(value)}")
        return value
