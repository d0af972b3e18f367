"""Two-level fractional factorial screens: generators, defining relation, aliases, resolution.

A 2^(k-p) design has ``n_base = log2(runs)`` base factors at a full factorial; every other
factor is the product of some base columns (its *generator*, e.g. ``abc``; a leading ``-``
flips its sign). The paper's screen is 21 factors in 32 runs, 2^(21-16): base factors
X1..X5 = a..e and the 16 generators X6..X21 are *all* interactions of three or more base
letters, highest order first::

    X6=abcde  X7=abcd  X8=abce  X9=abde  X10=acde  X11=bcde
    X12=abc  X13=abd  X14=abe  X15=acd  X16=ace  X17=ade  X18=bcd  X19=bce  X20=bde  X21=cde

Leaving out the ten two-letter interactions keeps every generator word at length >= 4; the
defining relation still contains words of length 3 (products of two generators, e.g.
X7·X12·X4 from abcd·abc = d), so the design has resolution III, as it must: a 32-run
two-level design carries at most 16 factors at resolution IV.

Effects are represented as bit masks over factor indices (bit i = factor i). The defining
relation is the span over GF(2) of the generator words, so aliases are XORs of masks — this is
what pydoe's ``fracfact_aliasing`` would compute, but it refuses more than 20 factors.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd
import pydoe

from ..errors import CaseError

LETTERS = "abcdefghijklmnopqrstuvwxyz"


def default_generators(n_factors: int, n_runs: int) -> list[str]:
    """Generators for ``n_factors`` in ``n_runs``: base letters, then interactions by falling order.

    Highest-order interactions first keeps the generator words long; ties are broken
    lexicographically, so the choice is deterministic.
    """
    if n_runs < 2 or n_runs & (n_runs - 1):
        raise CaseError("runs", f"must be a power of two >= 2, got {n_runs}")
    n_base = n_runs.bit_length() - 1
    if n_base > len(LETTERS):
        raise CaseError("runs", f"at most 2^{len(LETTERS)}, got {n_runs}")
    if not 1 <= n_factors <= n_runs - 1:
        raise CaseError("factors", f"must be 1..{n_runs - 1} for {n_runs} runs, got {n_factors}")
    if n_factors < n_base:
        raise CaseError("runs", f"{n_factors} factors need at most 2^{n_factors} = {2**n_factors} runs (full factorial); "
                                f"{n_runs} would replicate it")
    base = list(LETTERS[:n_base])
    interactions = [
        "".join(combo)
        for order in range(n_base, 1, -1)
        for combo in itertools.combinations(base, order)
    ]
    falling = interactions[: n_factors - n_base]
    # Odd-order generators only: every defining word then has even length >= 4, resolution IV,
    # which the falling order misses for 6..8 factors in 16 runs (abcd and abc multiply to a
    # word of length 3). Taken when it resolves more; the paper's 21 in 32 keeps the falling order.
    odd = [g for g in interactions if len(g) % 2][: n_factors - n_base]
    if len(odd) == n_factors - n_base and _shortest_word(odd, base) > _shortest_word(falling, base):
        return base + odd
    return base + falling


def _shortest_word(generators: list[str], base: list[str]) -> float:
    """The resolution of base + generators: the shortest word of the defining relation (the
    GF(2) span of one word per generator, a mask over base letters and generated factors)."""
    words = [sum(1 << base.index(ch) for ch in g) | 1 << (len(base) + i) for i, g in enumerate(generators)]
    if len(words) > 16:   # 2^16 words at most; beyond, the falling order's long words are the safe choice
        return 0.0
    span = [0]
    for w in words:
        span += [x ^ w for x in span]
    return float(min((x.bit_count() for x in span[1:]), default=math.inf))


@dataclass(frozen=True)
class Effect:
    """A product of factors (a main effect, an interaction) with the sign of its alias."""

    mask: int
    sign: int = 1

    @property
    def order(self) -> int:
        return self.mask.bit_count()

    def name(self, factors: tuple[str, ...]) -> str:
        body = ":".join(f for i, f in enumerate(factors) if self.mask >> i & 1) or "I"
        return ("-" if self.sign < 0 else "") + body


@dataclass(frozen=True)
class FractionalFactorial:
    """A regular two-level design: factor names and one generator per factor (pydoe syntax)."""

    factors: tuple[str, ...]
    generators: tuple[str, ...]

    def __post_init__(self):
        if len(self.factors) != len(self.generators):
            raise CaseError("generators", f"need one per factor ({len(self.factors)}), got {len(self.generators)}")
        if len(set(self.factors)) != len(self.factors):
            raise CaseError("factors", "factor names must be unique")
        try:
            pydoe.fracfact(" ".join(self.generators))
        except ValueError as exc:
            raise CaseError("generators", str(exc)) from None

    @classmethod
    def standard(cls, n_factors: int = 21, n_runs: int = 32, names: list[str] | None = None):
        """The default design (module docstring); factors named X1..Xk unless ``names`` given."""
        gens = default_generators(n_factors, n_runs)
        names = names or [f"X{i + 1}" for i in range(n_factors)]
        if len(names) != n_factors:
            raise CaseError("factors", f"expected {n_factors} names, got {len(names)}")
        return cls(tuple(names), tuple(gens))

    @property
    def n_factors(self) -> int:
        return len(self.factors)

    @cached_property
    def matrix(self) -> np.ndarray:
        """Coded -1/+1 design in standard order, runs x factors."""
        return pydoe.fracfact(" ".join(self.generators))

    @property
    def n_runs(self) -> int:
        return self.matrix.shape[0]

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.matrix.astype(int), columns=list(self.factors))
        df.insert(0, "std_order", np.arange(1, len(df) + 1))
        return df

    def _letters(self, gen: str) -> tuple[int, str]:
        sign = -1 if gen.startswith("-") else 1
        return sign, gen.lstrip("+-").lower()

    @cached_property
    def _word_basis(self) -> list[tuple[int, int]]:
        """One defining word per generated factor: X_g * (its base letters) = +-I."""
        base_index = {}
        for i, gen in enumerate(self.generators):
            sign, letters = self._letters(gen)
            if len(letters) == 1:
                base_index[letters] = (i, sign)
        basis = []
        for i, gen in enumerate(self.generators):
            sign, letters = self._letters(gen)
            if len(letters) == 1:
                continue
            mask, word_sign = 1 << i, sign
            for letter in letters:
                j, base_sign = base_index[letter]
                mask ^= 1 << j
                word_sign *= base_sign
            basis.append((mask, word_sign))
        return basis

    @cached_property
    def defining_relation(self) -> tuple[np.ndarray, np.ndarray]:
        """All 2^p - 1 words (masks, signs) of I = word: the GF(2) span of the generator words."""
        masks = np.zeros(1, dtype=np.uint64)
        signs = np.ones(1, dtype=np.int8)
        for mask, sign in self._word_basis:
            masks = np.concatenate([masks, masks ^ np.uint64(mask)])
            signs = np.concatenate([signs, signs * np.int8(sign)])
        return masks[1:], signs[1:]

    @property
    def resolution(self) -> float:
        """Length of the shortest defining word (inf for a full factorial)."""
        masks, _ = self.defining_relation
        return math.inf if masks.size == 0 else int(np.bitwise_count(masks).min())

    def word_length_pattern(self) -> dict[int, int]:
        """How many defining words of each length (the design's aberration)."""
        lengths = np.bitwise_count(self.defining_relation[0])
        values, counts = np.unique(lengths, return_counts=True)
        return {int(v): int(c) for v, c in zip(values, counts)}

    def aliases(self, effect: Effect, max_order: int = 2) -> list[Effect]:
        """Effects confounded with ``effect`` up to interaction order ``max_order``.

        effect * word for every defining word; the sign is relative to ``effect``, so
        Effect(mask, -1) means the column of ``effect`` equals minus that product.
        """
        masks, signs = self.defining_relation
        products = masks ^ np.uint64(effect.mask)
        orders = np.bitwise_count(products)
        keep = (orders <= max_order) & (orders > 0)
        found = [Effect(int(m), int(s) * effect.sign) for m, s in zip(products[keep], signs[keep])]
        return sorted(found, key=lambda e: (e.order, _lex(e.mask)))

    def main_effect_aliases(self, max_order: int = 2) -> dict[str, list[str]]:
        """For each factor, the names of its aliases of order 2..max_order."""
        return {
            name: [a.name(self.factors) for a in self.aliases(Effect(1 << i), max_order) if a.order > 1]
            for i, name in enumerate(self.factors)
        }

    def describe(self) -> dict:
        return {
            "factors": list(self.factors),
            "runs": self.n_runs,
            "generators": {f: g for f, g in zip(self.factors, self.generators)},
            "defining_words": len(self.defining_relation[0]),
            "word_length_pattern": self.word_length_pattern(),
            "resolution": self.resolution,
        }


def _lex(mask: int) -> list[int]:
    return [i for i in range(mask.bit_length()) if mask >> i & 1]

