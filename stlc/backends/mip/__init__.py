"""The MIP backend: a bound formula to a mixed-integer linear program in cvxpy.

``compile_mip(formula, signals)`` returns the robustness at t = 0 as a cvxpy variable ``rho``
and linear constraints over the signal expressions and auxiliary variables such that

- (soundness)  rho <= rho(phi, y, 0) at every feasible point, whatever M;
- (exactness)  max over the auxiliary variables of rho = rho(phi, y, 0) for M large enough.

So a problem that maximises rho (or constrains rho >= r) gets the exact robustness; a problem
that minimises it does not (negate the formula instead).

**The encoding** (lean robustness-based big-M; see docs/mip.md and locomotion.md section 5).
An *instance* is a subformula at a sample t in a polarity (+: rho(psi, t), -: -rho(psi, t);
negations are pushed to the predicates). Every instance carries an indicator g in [0, 1]
meaning "g = 1 implies rho <= the instance's value"; the root has g = 1.

- predicate with margin m(y_t) (lhs - rhs or rhs - lhs): ``rho - m(y_t) <= M (1 - g)``;
- conjunction (and, always; or and eventually in polarity -): the children carry the parent's
  indicator g — no variable, no binary;
- disjunction of k children (or, eventually, until's choice of time): indicators g_1..g_k with
  sum g_i = g, split by the encoding (:mod:`~stlc.backends.mip.encodings`): ``"standard"``,
  k binaries; ``"reduced"`` (Kurtz & Lin 2022), a logarithmic SOS1 with ceil(log2(k + 1));
- ``p iff q`` = -|rho(p) - rho(q)| needs exact operand values: each operand gets a variable v
  with the encodings of "v <= rho(p)" and "-v <= rho(not p)" (both with g = 1), so v = rho(p),
  and iff becomes the leaves v_p - v_q and v_q - v_p;
- ``p until[a,b] q`` at t = min(min_{s in [t, t+a)} p(s), U_{b-a}(t + a)) with the recurrence
  U_k(s) = max(q(s), min(p(s), U_{k-1}(s + 1))), U_0(s) = q(s) (windows cut at the end):
  linear in the window, and the U_k(s) are shared between times;
- +/-inf (true, false, empty windows) is propagated statically and never reaches the program.

Identical instances (same subformula, time, polarity) are encoded once; an instance with
several parents gets its own indicator g >= each parent's. A disjunction whose child is a
disjunction with no other parent is flattened (eventually[0,3](p or q) is one 8-way choice).

**Big-M** per predicate row: M = sup(rho) - inf(m(y_t)), both by interval arithmetic over the
signal bounds (declared, or the values of constant signals; missing bounds default to
+/-:data:`DEFAULT_SIGNAL_BOUND` with a :class:`BigMWarning`). A bound that is too small never
makes rho exceed the robustness; it silently cuts solutions (rho below the true maximum).

The package: :mod:`~stlc.backends.mip.expand` (pass 1: the instance DAG, static values,
intervals), :mod:`~stlc.backends.mip.emit` (pass 2: the indicator rows),
:mod:`~stlc.backends.mip.encodings` (the two ways to split a disjunction) and
:mod:`~stlc.backends.mip.compile` (the API and the assembly into cvxpy). Planning with it is
:mod:`stlc.synth.mip`.
"""

from stlc.backends.mip.compile import (
    DEFAULT_SIGNAL_BOUND,
    BigMWarning,
    MipEncoding,
    MipStart,
    compile_mip,
)
from stlc.backends.mip.encodings import ENCODINGS

__all__ = [
    "DEFAULT_SIGNAL_BOUND",
    "ENCODINGS",
    "BigMWarning",
    "MipEncoding",
    "MipStart",
    "compile_mip",
]
