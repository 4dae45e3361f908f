"""The encodings of a disjunction: how its indicator g is split among its k children.

Exactly one child indicator equals g and the others are 0 (sum g_i = g):

- :class:`StandardEncoding`: the g_i are k binaries;
- :class:`ReducedEncoding` (Kurtz & Lin 2022): the g_i are continuous and (1 - g, g_1, .., g_k)
  is a logarithmic SOS1 (Vielma & Nemhauser 2011) with L = ceil(log2(k + 1)) binaries w and
  codes code(i) = i: for every bit l, ``sum_{i: bit l of i = 1} g_i <= w_l`` and
  ``sum_{i >= 1: bit l of i = 0} g_i <= g - w_l``.
"""

from __future__ import annotations

import numpy as np

from stlc.backends.mip.emit import Emitter, Equality, Indicator


def _g_terms(g: Indicator | None) -> tuple[list[tuple[int, float]], float]:
    """The terms and right-hand side of ``... = g``: ``... - g = 0``, or ``... = 1`` for the
    root's constant indicator."""
    return ([], 1.0) if g is None else ([(g.col, -1.0)], 0.0)


class StandardEncoding:
    """One binary per child."""

    def select(self, emitter: Emitter, g: Indicator | None, kids: list[int]) -> list[int]:
        g_terms, rhs = _g_terms(g)
        cols = emitter.new_binaries(len(kids))
        aux = g_terms if g is not None and not g.binary else []
        bins = [(c, 1.0) for c in cols] + (g_terms if g is not None and g.binary else [])
        emitter.eqs.append(Equality(aux, bins, rhs))
        for c, b in zip(kids, cols, strict=True):
            emitter.guard(c, Indicator(True, b))
        return cols

    def assign(
        self, columns: list[int], chosen: int, value: float, aux: np.ndarray, bins: np.ndarray
    ) -> None:
        bins[columns] = 0.0
        bins[columns[chosen]] = value

    @staticmethod
    def binaries(columns: list[int]) -> list[int]:
        """The binary columns among what :meth:`select` returned."""
        return columns


class ReducedEncoding:
    """Continuous child indicators in a logarithmic SOS1: ceil(log2(k + 1)) binaries."""

    def select(
        self, emitter: Emitter, g: Indicator | None, kids: list[int]
    ) -> tuple[list[int], list[int]]:
        k = len(kids)
        g_terms, rhs = _g_terms(g)
        lam = [emitter.new_aux(0.0, 1.0) for _ in kids]
        n_w = k.bit_length()  # ceil(log2(k + 1))
        w = emitter.new_binaries(n_w)
        aux = [(c, 1.0) for c in lam]
        bins: list[tuple[int, float]] = []
        (aux if g is None or not g.binary else bins).extend(g_terms)
        emitter.eqs.append(Equality(aux, bins, rhs))
        for bit in range(n_w):
            ones = [(lam[i - 1], 1.0) for i in range(1, k + 1) if (i >> bit) & 1]
            zeros = [(lam[i - 1], 1.0) for i in range(1, k + 1) if not (i >> bit) & 1]
            emitter.row(ones, [(w[bit], -1.0)], [], 0.0)
            # sum zeros <= g - w  <=>  sum zeros + w - g <= 0
            emitter.row(zeros, [(w[bit], 1.0)], [], rhs, g, -1.0)
        for c, col in zip(kids, lam, strict=True):
            emitter.guard(c, Indicator(False, col))
        return lam, w

    def assign(
        self,
        columns: tuple[list[int], list[int]],
        chosen: int,
        value: float,
        aux: np.ndarray,
        bins: np.ndarray,
    ) -> None:
        lam, w = columns
        aux[lam] = 0.0
        aux[lam[chosen]] = value
        code = chosen + 1  # code(i) = i for the children i = 1..k
        bins[w] = [value * ((code >> bit) & 1) for bit in range(len(w))]

    @staticmethod
    def binaries(columns: tuple[list[int], list[int]]) -> list[int]:
        """The binary columns among what :meth:`select` returned."""
        return columns[1]


#: The encodings by name; the first is the default (measured: docs/mip.md).
STRATEGIES = {"standard": StandardEncoding, "reduced": ReducedEncoding}
ENCODINGS = tuple(STRATEGIES)
