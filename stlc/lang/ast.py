"""The syntax tree of a spec file, as the parser builds it.

One grammar covers expressions and formulas (comparisons are operators like any other), so
the tree does not yet know which is which: binding (:mod:`stlc.lang.bind`) checks that an
operand of ``and`` is a formula and an operand of ``+`` an expression, and says so with the
node's span when it is not. Every node carries its :class:`~stlc.core.Span`.
"""

from __future__ import annotations

from dataclasses import dataclass

from stlc.core import Source, Span


@dataclass(frozen=True)
class Term:
    """Base class of expression and formula nodes."""

    span: Span


# -- expressions
@dataclass(frozen=True)
class Number(Term):
    value: float


@dataclass(frozen=True)
class Name(Term):
    id: str


@dataclass(frozen=True)
class Index(Term):
    """``arr[i]`` on an array parameter."""

    name: str
    index: Term


@dataclass(frozen=True)
class Call(Term):
    """``f(args)``: a built-in function in an expression, or a template in a formula."""

    name: str
    args: tuple[Term, ...]


@dataclass(frozen=True)
class Neg(Term):
    operand: Term


@dataclass(frozen=True)
class Arith(Term):
    """``left op right`` for op in ``+ - * / ^``."""

    op: str
    left: Term
    right: Term


# -- formulas
@dataclass(frozen=True)
class Compare(Term):
    """``e0 op1 e1 op2 e2 ...`` (a chain means the conjunction of the pairs)."""

    ops: tuple[str, ...]
    operands: tuple[Term, ...]


@dataclass(frozen=True)
class Bool(Term):
    value: bool


@dataclass(frozen=True)
class NotF(Term):
    arg: Term


@dataclass(frozen=True)
class Logic(Term):
    """``a and b and ...`` / ``a or b or ...`` (op ``"and"`` or ``"or"``)."""

    op: str
    args: tuple[Term, ...]


@dataclass(frozen=True)
class Implies(Term):
    left: Term
    right: Term


@dataclass(frozen=True)
class IffF(Term):
    left: Term
    right: Term


@dataclass(frozen=True)
class XorF(Term):
    """``left xor right``, i.e. ``not (left iff right)`` (RTAMT)."""

    left: Term
    right: Term


@dataclass(frozen=True)
class Bound(Term):
    """One end of an interval: an expression and an optional unit (``s``, ``ms``, ``us``,
    ``ns``); ``expr`` None is the upper bound ``inf`` (the window runs to the signal's end)."""

    expr: Term | None
    unit: str | None


@dataclass(frozen=True)
class Interval(Term):
    lo: Bound
    hi: Bound


@dataclass(frozen=True)
class Temporal(Term):
    """``always I arg`` / ``eventually I arg``; ``interval`` None means the whole signal."""

    op: str
    interval: Interval | None
    arg: Term


@dataclass(frozen=True)
class At(Term):
    """``at[t] arg``, i.e. ``always[t, t] arg``."""

    time: Bound
    arg: Term


@dataclass(frozen=True)
class UntilF(Term):
    interval: Interval | None
    left: Term
    right: Term


@dataclass(frozen=True)
class Comprehension(Term):
    """``and i in lo..hi: body`` / ``or i in lo..hi: body`` (inclusive integer range)."""

    op: str
    var: str
    lo: Term
    hi: Term
    body: Term


# -- declarations
@dataclass(frozen=True)
class SignalDecl(Term):
    names: tuple[tuple[str, Span], ...]


@dataclass(frozen=True)
class ParamDecl(Term):
    """``param name [= default]``, ``param name: int [= default]``, ``param name[] [= [..]]``.

    ``kind`` is ``"real"``, ``"int"`` or ``"array"``; an array default is a tuple of terms.
    """

    name: str
    kind: str
    default: Term | tuple[Term, ...] | None


@dataclass(frozen=True)
class LetDecl(Term):
    name: str
    expr: Term


@dataclass(frozen=True)
class SpecDecl(Term):
    """``spec name := body`` or the template ``spec name(a, b) := body``."""

    name: str
    params: tuple[str, ...] | None
    body: Term


@dataclass(frozen=True)
class IncludeDecl(Term):
    path: str


Decl = SignalDecl | ParamDecl | LetDecl | SpecDecl | IncludeDecl


@dataclass(frozen=True)
class Module:
    """One parsed file."""

    source: Source
    decls: tuple[Decl, ...]
