"""Pass 2 of the MIP encoder: indicator rows, top-down over the instance DAG of pass 1.

Every instance reached carries indicators g in [0, 1] meaning "g = 1 implies rho <= the
instance's value" (the root: the constant 1, written None). A conjunction hands its indicator to
its children; a disjunction asks its encoding (:mod:`.encodings`) to split it among the
children; an instance with several parents merges theirs (g >= each); a leaf becomes one big-M
row per indicator, ``b - m <= M (1 - g)`` with b the scope's bound (rho, or an exact value).
The rows are kept as sparse term lists for :func:`stlc.backends.mip.compile.assemble`.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import numpy as np

from stlc.backends.mip.expand import INF, LEAF, MAX, MIN, ConstLeaf, Expansion, PredLeaf

#: Terms of a row: (column, coefficient) pairs.
Terms = list[tuple[int, float]]


class Indicator(NamedTuple):
    """An indicator variable: a binary or a continuous auxiliary column (a tuple: guards are
    deduplicated by value)."""

    binary: bool
    col: int


class Row(NamedTuple):
    """``aux + bins + ys <= rhs`` (ys: terms over the stacked signal samples)."""

    aux: Terms
    bins: Terms
    ys: Terms
    rhs: float


class Equality(NamedTuple):
    """``aux + bins == rhs``."""

    aux: Terms
    bins: Terms
    rhs: float


class Encoding(Protocol):
    """How a disjunction's indicator g is split among its children (:mod:`.encodings`):
    ``select`` emits the rows and returns its columns, ``assign`` sets them for a MIP start
    in which child ``chosen`` carries the indicator's value ``value`` (0 or 1), ``binaries``
    names the binary columns among them."""

    def select(self, emitter: Emitter, g: Indicator | None, kids: list[int]) -> Any: ...

    def assign(
        self, columns: Any, chosen: int, value: float, aux: np.ndarray, bins: np.ndarray
    ) -> None: ...

    def binaries(self, columns: Any) -> list[int]: ...


class Merge(NamedTuple):
    """An instance's own indicator ``col`` >= each of its parents' ``parents``."""

    col: int
    parents: list


class Choice(NamedTuple):
    """A disjunction instance with indicator ``g`` split among ``kids`` by the encoding
    (``columns``: what its ``select`` returned)."""

    instance: int
    g: Indicator | None
    kids: list[int]
    columns: Any


#: The guards of a disjunction flattened into its parent (immutable: nothing is added).
_CONSUMED: tuple = ()


class Emitter:
    """Pass 2 (see the module docstring) over an :class:`~.expand.Expansion`."""

    def __init__(self, expansion: Expansion, encoding: Encoding, big_m: float | None) -> None:
        self.x = expansion
        self.encoding = encoding
        self.big_m = big_m
        self.aux_lb: list[float] = [-INF]  # column 0: rho
        self.aux_ub: list[float] = [INF]
        self.n_bin = 0
        self.rows: list[Row] = []
        self.eqs: list[Equality] = []
        self.max_m = 0.0
        self.guards: list = []
        self.exact_cols: dict[int, int] = {}
        self.root = -1
        #: The merges and choices in emission order (replayed for a MIP start, .start).
        self.ops: list[Merge | Choice] = []

    def emit(self, root: int) -> None:
        instances = self.x.instances
        guards: list = [[] for _ in instances]
        self.guards = guards
        self.x.scopes[0].root = root
        self.root = root
        instances[root].indeg += 1
        guards[root].append(None)
        # rho <= sup rho: valid (rho never exceeds the robustness), and it gives the LP
        # relaxation the bound that the big-M rows alone leave loose.
        self.aux_ub[0] = instances[root].hi
        for i in range(len(instances) - 1, -1, -1):
            gl = guards[i]
            if not gl or gl is _CONSUMED:
                continue
            inst = instances[i]
            if inst.kind == LEAF:
                self._emit_leaf(i, [None] if None in gl else list(dict.fromkeys(gl)))
                continue
            g = self._merge(gl)
            if inst.kind == MIN:
                for c in inst.data:
                    guards[c].append(g)
            else:
                kids = self._flatten(i)
                self.ops.append(Choice(i, g, kids, self.encoding.select(self, g, kids)))

    # ------------------------------------------------------------ for the encodings
    def new_aux(self, lb: float, ub: float) -> int:
        """A new continuous auxiliary column in [lb, ub]."""
        self.aux_lb.append(lb)
        self.aux_ub.append(ub)
        return len(self.aux_lb) - 1

    def new_binaries(self, n: int) -> list[int]:
        """``n`` new binary columns."""
        cols = list(range(self.n_bin, self.n_bin + n))
        self.n_bin += n
        return cols

    def row(
        self,
        aux: Terms,
        bins: Terms,
        ys: Terms,
        rhs: float,
        g: Indicator | None = None,
        coef: float = 0.0,
    ) -> None:
        """aux + bins + ys + coef * g <= rhs (g an indicator or None)."""
        if g is not None and coef != 0.0:
            (bins if g.binary else aux).append((g.col, coef))
        self.rows.append(Row(aux, bins, ys, rhs))

    def guard(self, instance: int, g: Indicator) -> None:
        """Give ``instance`` the indicator ``g``."""
        self.guards[instance].append(g)

    # ------------------------------------------------------------------ internals
    def _merge(self, gl: list) -> Indicator | None:
        """One indicator for an instance required by several parents: g >= each parent's."""
        if None in gl:
            return None
        distinct = list(dict.fromkeys(gl))
        if len(distinct) == 1:
            return distinct[0]
        z = self.new_aux(0.0, 1.0)
        for g in distinct:
            self.row([(z, -1.0)], [], [], 0.0, g, 1.0)
        self.ops.append(Merge(z, distinct))
        return Indicator(False, z)

    def _exact_col(self, e: int) -> int:
        """The column of exact value ``e`` (both of its instances then hold with g = 1)."""
        col = self.exact_cols.get(e)
        if col is None:
            col = self.exact_cols[e] = self.new_aux(-INF, INF)
            up, down = self.x.exact[e]
            self.guards[up].append(None)
            self.guards[down].append(None)
        return col

    def _emit_leaf(self, i: int, gl: list) -> None:
        x = self.x
        inst = x.instances[i]
        scope = x.scopes[inst.scope]
        if scope.bound is None:
            b_col, b_sign = 0, 1.0
        else:
            b_col, b_sign = self._exact_col(scope.bound[0]), scope.bound[1]
        sup_b = x.instances[scope.root].hi
        big_m = self.big_m if self.big_m is not None else max(0.0, sup_b - inst.lo)
        if big_m > self.max_m:
            self.max_m = big_m
        leaf = inst.data
        ys: Terms = []
        aux: Terms = [(b_col, b_sign)]
        if isinstance(leaf, PredLeaf):
            m, t, sign, T = x.margins[leaf.node], leaf.t, leaf.sign, x.T
            ys = [(p * T + t, -sign * c[t]) for p, c in zip(m.sig, m.coef, strict=True)]
            const = sign * m.const[t]
        elif isinstance(leaf, ConstLeaf):
            const = leaf.value
        else:  # IffLeaf
            sign = leaf.sign
            aux += [(self._exact_col(leaf.left), -sign), (self._exact_col(leaf.right), sign)]
            const = 0.0
        # b - m <= M (1 - g)  <=>  b - m + M g <= M
        rows = self.rows
        for g in gl:
            if g is None:
                rows.append(Row(aux, [], ys, const))
            elif not g.binary:
                rows.append(Row([*aux, (g.col, big_m)], [], ys, const + big_m))
            else:
                rows.append(Row(aux, [(g.col, big_m)], ys, const + big_m))

    def _flatten(self, i: int) -> list[int]:
        """Children of disjunction i, with single-parent child disjunctions inlined."""
        instances = self.x.instances
        out: list[int] = []
        seen: set[int] = set()
        stack = list(reversed(instances[i].data))
        while stack:
            c = stack.pop()
            child = instances[c]
            if child.kind == MAX and child.indeg == 1:
                self.guards[c] = _CONSUMED
                stack.extend(reversed(child.data))
            elif c not in seen:
                seen.add(c)
                out.append(c)
        return out
