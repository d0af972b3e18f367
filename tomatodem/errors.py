"""Errors a user can act on. Each names the offending field and what is allowed."""

import math
import reprlib

# A message quotes the user's value so they can find it, but a 10 MB description or a
# 400-digit number quoted whole buries the message: values are cut to SHOWN_CHARS, a whole
# message (and the field name, which may be a user's key) to MESSAGE_CHARS.
SHOWN_CHARS = 80
MESSAGE_CHARS = 2000
_FIELD_CHARS = 200
_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxstring, _SHORT.maxother, _SHORT.maxlong = 3, 40, 40, 40


def cut(text: str, limit: int) -> str:
    """``text``, or its first ``limit`` characters and how many there were."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


def shown(value) -> str:
    """A user's value quoted in a message: its repr, cut to SHOWN_CHARS."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 256:
        # repr of a huge int is slow and, past 4300 digits, refused by Python itself.
        return f"an integer of {_digits(abs(value))} digits"
    if isinstance(value, (dict, list, tuple)):
        return cut(_SHORT.repr(value), SHOWN_CHARS)  # depth- and length-limited: nesting never recurses far
    return cut(repr(value), SHOWN_CHARS)


def _digits(n: int) -> int:
    """Decimal digits of a positive int, without str() (refused past 4300 digits)."""
    d = int(math.log10(n))   # may be one off through float rounding: corrected exactly below
    if 10**d > n:
        d -= 1
    elif 10 ** (d + 1) <= n:
        d += 1
    return d + 1


class CaseError(ValueError):
    """A case value (or any user input) outside what the tool accepts.

    ``field`` is the dotted path of the value in the case (e.g. ``bonds.xylem_xylem.kn_N_m3``),
    so the message points the user at the line to fix.
    """

    def __init__(self, field: str, message: str):
        self.field = cut(str(field), _FIELD_CHARS)
        self.message = cut(str(message), MESSAGE_CHARS)
        super().__init__(f"{self.field}: {self.message}")


class SolverError(RuntimeError):
    """A solver run that did not produce a usable result (crash, blow-up, lost particles)."""
