"""The smooth backend: robustness as a CasADi expression.

``compile_smooth(formula, signals)`` replaces every min and max of the robustness semantics
(:mod:`stlc.robustness`, the same recursion as the monitor) by a smooth operator. For values
a_1..a_m and a sharpness k > 0 (locomotion.md section 4)::

    max~(a) = (1/k) ln sum_i exp(k a_i)                     max <= max~ <= max + ln(m)/k
    min~(a) = -(1/k) ln sum_i exp(-k a_i)                   min - ln(m)/k <= min~ <= min
    maxB(a) = sum_i a_i exp(k a_i) / sum_i exp(k a_i)       min <= maxB <= max

- ``method="lse"`` (Pant, Abbas, Mangharam 2017) uses min~ and max~. Each min/max of the
  semantics is ONE flat smooth operator over all its operands (``always[a,b]`` at t is one
  min~ over the window; ``p until[a,b] q`` one max~ over t' of one min~ over {q(t'), p on
  [t, t')}), and min/max are 1-Lipschitz, so |rho~ - rho| <= the sum of ln(m)/k over the
  nested operators (along the worst path; ``iff`` adds both operands' errors).
- ``method="sound"`` (Gilpin, Kurtz, Lin 2021) uses min~ and maxB. Both lie below the exact
  operator, so after the formula is put in negation normal form rho~ <= rho: rho~ >= 0
  implies satisfaction. The formula is rewritten to negation normal form first
  (:func:`stlc.core.negation_normal_form`); ``iff`` and negated ``until`` are refused.

``true``, ``false`` and empty windows are +/-inf: they are dropped from a smooth min/max
(the identity) or make it +/-inf (absorbing), the limit of the smooth operator; infinities are
never exponentiated. Predicates may be nonlinear. ``==`` and ``!=`` use the smooth operator
on {d, -d}, and so do ``abs``, ``min`` and ``max`` inside a predicate (a square written as
``abs(x - c) <= r`` would otherwise put a kink at the optimum, where IPOPT stalls). Under
``"sound"`` these are directed by the predicate's monotonicity in them (an under-approximation
where the margin increases in the function, an over-approximation where it decreases, the
exact function where the direction is unknown, e.g. inside ``abs`` or a product of signals).

Every smooth operator is evaluated through its exact aggregate (shift m = the largest value,
s = sum exp(k (a - m)), and for maxB n = sum a exp(k (a - m))), which is overflow-free for any
k and combines exactly over a union of sets. A window is then the union of a block suffix and
a block prefix (van Herk / Gil-Werman), so ``always``/``eventually`` cost O(T) expression
nodes whatever their window length; ``until`` costs O(T * window) (the flat form has that many
terms). The shift is not smooth, but the aggregate's value does not depend on it, so the
derivatives of every order are those of the smooth operator.


The package: :mod:`~stlc.backends.smooth.operators` (the smooth extrema on vectors of SX values,
and the lifting of long reductions), :mod:`~stlc.backends.smooth.algebra` (the algebra of the
robustness recursion built on them) and :mod:`~stlc.backends.smooth.compile` (the API). Planning
with IPOPT on top of it is :mod:`stlc.synth.smooth`.
"""

from stlc.backends.smooth.compile import (
    LIFT_MIN_TERMS,
    METHODS,
    LiftedRobustness,
    Scale,
    compile_smooth,
    compile_smooth_lifted,
)

__all__ = [
    "LIFT_MIN_TERMS",
    "METHODS",
    "LiftedRobustness",
    "Scale",
    "compile_smooth",
    "compile_smooth_lifted",
]
