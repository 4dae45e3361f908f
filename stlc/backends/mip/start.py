"""MIP starts: the values of the encoding's own variables at given signal values.

A solver given a feasible point with a known objective (a *MIP start*) can prune from the first
node on. For signal values y the encoding has such a point: every instance's value at y
(bottom-up over the instance DAG of :mod:`.expand`: a leaf's margin, the min or max of the
children), rho = the root's value, and the indicators top-down as pass 2 (:mod:`.emit`) laid
them out: a conjunction's children share its indicator, a disjunction gives its indicator to
the child of largest value (:meth:`Encoding.assign`), a merged indicator is the largest of its
parents'. Along every indicator equal to 1 the instances' values are >= rho, so the big-M rows
hold; those with indicator 0 hold when y is within the signal bounds that M was derived from.
rho is the robustness of the encoded formula at y: the exact one for linear predicates, the
linearised one for predicates compiled with ``linearize_at``.
"""

from __future__ import annotations

import numpy as np

from stlc.backends.mip.emit import Choice, Emitter, Indicator
from stlc.backends.mip.expand import LEAF, MIN, ConstLeaf, PredLeaf


def instance_values(emitter: Emitter, y: np.ndarray) -> np.ndarray:
    """The value of every instance at the stacked signal values ``y`` (n_signals, T)."""
    x = emitter.x
    margins = {
        nid: np.asarray(m.const) + sum(
            (np.asarray(c) * y[p] for p, c in zip(m.sig, m.coef, strict=True)),
            start=np.zeros(x.T),
        )
        for nid, m in x.margins.items()
    }
    values = np.empty(len(x.instances))
    for i, inst in enumerate(x.instances):  # children before parents
        if inst.kind == LEAF:
            leaf = inst.data
            if isinstance(leaf, PredLeaf):
                values[i] = leaf.sign * margins[leaf.node][leaf.t]
            elif isinstance(leaf, ConstLeaf):
                values[i] = leaf.value
            else:  # IffLeaf: sign * (v_left - v_right), the exact values of the operands
                up = x.exact
                values[i] = leaf.sign * (values[up[leaf.left].up] - values[up[leaf.right].up])
        else:
            kids = values[inst.data]
            values[i] = kids.min() if inst.kind == MIN else kids.max()
    return values


def assignment(emitter: Emitter, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(auxiliary values, binary values) of the MIP start at ``y`` (module docstring); the
    auxiliary column 0 is rho."""
    values = instance_values(emitter, y)
    aux = np.zeros(len(emitter.aux_lb))
    bins = np.zeros(emitter.n_bin)
    aux[0] = values[emitter.root]
    for e, col in emitter.exact_cols.items():
        aux[col] = values[emitter.x.exact[e].up]

    def value(g: Indicator | None) -> float:
        if g is None:
            return 1.0
        return float(bins[g.col] if g.binary else aux[g.col])

    for op in emitter.ops:  # in emission order: parents' indicators are set first
        if isinstance(op, Choice):
            chosen = int(np.argmax(values[op.kids]))
            emitter.encoding.assign(op.columns, chosen, value(op.g), aux, bins)
        else:
            aux[op.col] = max(value(g) for g in op.parents)
    return aux, bins
