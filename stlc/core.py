"""The core formula IR: what binding produces and what every backend visits.

A bound spec is a tree of a handful of node types. Expressions (the arithmetic inside
predicates) are :class:`Num`, :class:`Signal` and :class:`Apply`; formulas are :class:`Pred`,
:class:`Const`, :class:`Not`, :class:`And`, :class:`Or`, :class:`Iff`, :class:`Always`,
:class:`Eventually` and :class:`Until`. Everything else in the language (implies, at, templates,
comprehensions, lets, params, includes, units) is gone by the time a formula reaches this form.

Invariants established by binding (and relied on by the backends):

- ``And``/``Or`` have at least two children and no child of the same type (they are flattened);
- every ``Apply`` has at least one argument that is not a ``Num`` (constants are folded);
- temporal bounds are in time units (seconds when dt is in seconds): ``0 <= a <= b``, and
  ``b is None`` (``[a, inf]``: the window runs to the end of the signal).

Nodes are frozen dataclasses; equality and hashing ignore the source ``span`` so that two
formulas are equal exactly when they have the same structure and constants. ``str`` of a node
is its canonical spec text (:func:`formula_text`, :func:`expr_text`), which parses back to an
equal node.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from stlc.errors import DataError, SpecError


@dataclass(frozen=True)
class Source:
    """The text of one spec file, kept so that errors can show the offending line."""

    filename: str
    text: str = field(repr=False)

    def line(self, lineno: int) -> str:
        lines = self.text.splitlines()
        return lines[lineno - 1] if 0 < lineno <= len(lines) else ""


@dataclass(frozen=True)
class Span:
    """A place in a spec file (1-based line and column)."""

    source: Source
    line: int
    col: int

    @property
    def filename(self) -> str:
        return self.source.filename

    def __str__(self) -> str:
        return f"{self.source.filename}:{self.line}:{self.col}"

    def __repr__(self) -> str:
        return f"Span({self})"


def spec_error(message: str, span: Span | None) -> SpecError:
    """A :class:`SpecError` located at ``span`` (formulas built by hand have no span)."""
    if span is None:
        return SpecError(message, "<formula>", 1, 1)
    return SpecError(message, span.filename, span.line, span.col, span.source.line(span.line))


# ---------------------------------------------------------------------------- expressions

#: Function symbols of :class:`Apply` with their arity. Infix operators use their symbol,
#: unary minus is ``"neg"``. ``log(a, b)`` is the logarithm of ``a`` to base ``b``.
FUNCTIONS: dict[str, int] = {
    "+": 2, "-": 2, "*": 2, "/": 2, "^": 2, "neg": 1,
    "abs": 1, "sqrt": 1, "exp": 1, "ln": 1, "log": 2, "pow": 2,
    "sin": 1, "cos": 1, "tan": 1, "tanh": 1, "min": 2, "max": 2,
}  # fmt: skip


class Expr:
    """Base class of expression nodes."""

    __slots__ = ()

    def __str__(self) -> str:
        return expr_text(self)


@dataclass(frozen=True)
class Num(Expr):
    value: float
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Signal(Expr):
    name: str
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Apply(Expr):
    fn: str
    args: tuple[Expr, ...]
    span: Span | None = field(default=None, compare=False, repr=False)


def signals_of(expr: Expr) -> set[str]:
    """Names of the signals an expression reads."""
    if isinstance(expr, Signal):
        return {expr.name}
    if isinstance(expr, Apply):
        out: set[str] = set()
        for a in expr.args:
            out |= signals_of(a)
        return out
    return set()


def eval_expr(expr: Expr, env: Mapping[str, Any], fns: Mapping[str, Callable[..., Any]]) -> Any:
    """Evaluate ``expr`` with signals taken from ``env`` and function symbols from ``fns``.

    The same routine serves numpy arrays (the monitor) and CasADi symbols (the smooth
    backend): only the table of functions differs (see :data:`NUMPY_FUNCTIONS`).
    """
    if isinstance(expr, Num):
        return expr.value
    if isinstance(expr, Signal):
        return env[expr.name]
    if isinstance(expr, Apply):
        return fns[expr.fn](*(eval_expr(a, env, fns) for a in expr.args))
    raise TypeError(f"not an expression node: {expr!r}")


def _numpy_functions() -> dict[str, Callable[..., Any]]:
    import numpy as np

    return {
        "+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide, "^": np.power,
        "neg": np.negative, "abs": np.abs, "sqrt": np.sqrt, "exp": np.exp, "ln": np.log,
        "log": lambda a, b: np.log(a) / np.log(b), "pow": np.power,
        "sin": np.sin, "cos": np.cos, "tan": np.tan, "tanh": np.tanh,
        "min": np.minimum, "max": np.maximum,
    }  # fmt: skip


#: The numpy table for :func:`eval_expr` (float scalars or arrays).
NUMPY_FUNCTIONS: dict[str, Callable[..., Any]] = _numpy_functions()


def affine_form(expr: Expr) -> tuple[dict[str, float], float] | None:
    """``expr`` as ``sum(c[s] * s) + c0`` if it is affine in the signals, else ``None``.

    Used by backends that need linear predicates (the MIP encoding).
    """
    if isinstance(expr, Num):
        return {}, expr.value
    if isinstance(expr, Signal):
        return {expr.name: 1.0}, 0.0
    if not isinstance(expr, Apply):
        return None
    forms = [affine_form(a) for a in expr.args]
    if any(f is None for f in forms):
        return None
    if expr.fn == "neg":
        (c, k), = forms  # type: ignore[misc]
        return {s: -v for s, v in c.items()}, -k
    if expr.fn in ("+", "-"):
        (c1, k1), (c2, k2) = forms  # type: ignore[misc]
        sign = 1.0 if expr.fn == "+" else -1.0
        out = dict(c1)
        for s, v in c2.items():
            out[s] = out.get(s, 0.0) + sign * v
        return out, k1 + sign * k2
    if expr.fn == "*":
        (c1, k1), (c2, k2) = forms  # type: ignore[misc]
        if c1 and c2:
            return None
        if not c1:
            c1, k1, c2, k2 = c2, k2, c1, k1
        return {s: v * k2 for s, v in c1.items()}, k1 * k2
    if expr.fn == "/":
        (c1, k1), (c2, k2) = forms  # type: ignore[misc]
        if c2 or k2 == 0.0:
            return None
        return {s: v / k2 for s, v in c1.items()}, k1 / k2
    return None


# ------------------------------------------------------------------------------- formulas

#: Comparison operators of :class:`Pred`.
COMPARISONS = (">=", ">", "<=", "<", "==", "!=")


class Node:
    """Base class of core formula nodes."""

    __slots__ = ()

    def __str__(self) -> str:
        return formula_text(self)


@dataclass(frozen=True)
class Pred(Node):
    """``lhs op rhs``; robustness per language.md (``>=``: lhs - rhs, ``<=``: rhs - lhs, ...)."""

    lhs: Expr
    op: str
    rhs: Expr
    span: Span | None = field(default=None, compare=False, repr=False)

    @property
    def margin(self) -> Expr:
        """The expression whose sign decides the predicate: lhs - rhs or rhs - lhs.

        For ``==`` and ``!=`` this is lhs - rhs, whose absolute value gives the robustness.
        """
        if self.op in ("<=", "<"):
            return Apply("-", (self.rhs, self.lhs))
        return Apply("-", (self.lhs, self.rhs))


@dataclass(frozen=True)
class Const(Node):
    """``true`` (robustness +inf) or ``false`` (-inf)."""

    value: bool
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Not(Node):
    arg: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class And(Node):
    args: tuple[Node, ...]
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Or(Node):
    args: tuple[Node, ...]
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Iff(Node):
    """``left iff right``: robustness -abs(rho(left) - rho(right)) (RTAMT)."""

    left: Node
    right: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Always(Node):
    """``always[a, b] arg``; ``b is None`` means to the end of the signal."""

    a: float
    b: float | None
    arg: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Eventually(Node):
    a: float
    b: float | None
    arg: Node
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Until(Node):
    """``left until[a, b] right`` with RTAMT's discrete convention (see language.md)."""

    a: float
    b: float | None
    left: Node
    right: Node
    span: Span | None = field(default=None, compare=False, repr=False)


Temporal = Always | Eventually | Until


def and_of(args: list[Node] | tuple[Node, ...], span: Span | None = None) -> Node:
    """The conjunction of ``args``, flattened (empty: true; one child: the child)."""
    flat = tuple(c for a in args for c in (a.args if isinstance(a, And) else (a,)))
    if not flat:
        return Const(True, span)
    return flat[0] if len(flat) == 1 else And(flat, span)


def or_of(args: list[Node] | tuple[Node, ...], span: Span | None = None) -> Node:
    """The disjunction of ``args``, flattened (empty: false; one child: the child)."""
    flat = tuple(c for a in args for c in (a.args if isinstance(a, Or) else (a,)))
    if not flat:
        return Const(False, span)
    return flat[0] if len(flat) == 1 else Or(flat, span)


def children(node: Node) -> tuple[Node, ...]:
    """The direct subformulas of a node."""
    if isinstance(node, Not | Always | Eventually):
        return (node.arg,)
    if isinstance(node, And | Or):
        return node.args
    if isinstance(node, Iff | Until):
        return (node.left, node.right)
    return ()


def predicates(node: Node) -> list[Pred]:
    """All predicate nodes, in order of appearance."""
    if isinstance(node, Pred):
        return [node]
    return [p for c in children(node) for p in predicates(c)]


def formula_signals(node: Node) -> set[str]:
    """Names of the signals a formula reads."""
    out: set[str] = set()
    for p in predicates(node):
        out |= signals_of(p.lhs) | signals_of(p.rhs)
    return out


def signals_needed(node: Node, given: Mapping[str, Any], context: str,
                   used: set[str] | None = None) -> list[str]:  # fmt: skip
    """The signals a formula reads, sorted; a DataError naming any that ``given`` lacks
    (``context`` says for what, e.g. "spec 'main'"; ``used``: ``formula_signals(node)`` if
    known)."""
    used = sorted(formula_signals(node) if used is None else used)
    missing = [s for s in used if s not in given]
    if missing:
        raise DataError(f"missing signal(s) {', '.join(missing)} for {context} "
                        f"(given: {', '.join(map(str, given)) or 'none'})")  # fmt: skip
    return used



#: The comparison whose robustness is the negation of each one's (not (a >= b) is a < b, ...).
NEGATED_COMPARISON = {">=": "<", ">": "<=", "<=": ">", "<": ">=", "==": "!=", "!=": "=="}


def negation_normal_form(node: Node) -> Node:
    """An equivalent formula with negation pushed into the predicates, robustness unchanged.

    Uses identities that hold for robustness, not only for truth: -rho(e1 >= e2) =
    rho(e1 < e2), De Morgan for min/max, ``not always[a,b] p = eventually[a,b] not p`` (also
    for empty and cut windows). ``iff`` and a negated ``until`` have no such form in the core
    (no release operator) and raise a located :class:`SpecError`. Needed where a semantics is
    only sound on positive formulas (the smooth backend's ``"sound"`` method).
    """
    return _nnf(node, negate=False)


def _nnf(node: Node, negate: bool) -> Node:
    if isinstance(node, Pred):
        if not negate:
            return node
        return Pred(node.lhs, NEGATED_COMPARISON[node.op], node.rhs, node.span)
    if isinstance(node, Const):
        return Const(node.value != negate, node.span)
    if isinstance(node, Not):
        return _nnf(node.arg, not negate)
    if isinstance(node, And | Or):
        args = [_nnf(c, negate) for c in node.args]
        conj = isinstance(node, And) != negate
        return and_of(args, node.span) if conj else or_of(args, node.span)
    if isinstance(node, Always | Eventually):
        arg = _nnf(node.arg, negate)
        kind = (Always if isinstance(node, Eventually) else Eventually) if negate else type(node)
        return kind(node.a, node.b, arg, node.span)
    if isinstance(node, Until) and not negate:
        return Until(node.a, node.b, _nnf(node.left, False), _nnf(node.right, False), node.span)
    what = "'iff'" if isinstance(node, Iff) else "a negated 'until'"
    raise spec_error(
        f"{what} has no negation normal form (the core has no release operator); rewrite "
        "the formula without it or use method='lse'",
        node.span,
    )


# ----------------------------------------------------------------------- canonical text
# The printer: core formulas back to spec text (``str`` of a node). The output parses back to
# an equal core formula (tested as a property). Parentheses are placed by precedence for
# expressions; formula operands that are not atoms or prefix forms are always parenthesised,
# which keeps the text readable and unambiguous.

_INFIX = {"+": 1, "-": 1, "*": 2, "/": 2, "^": 4}
_NEG, _ATOM = 3, 5


def number_text(x: float) -> str:
    """Shortest text that reads back as the same float (integers without a dot)."""
    if math.isfinite(x) and x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return repr(float(x))


def _expr(e: Expr) -> tuple[str, int]:
    """Text and precedence level of an expression."""
    if isinstance(e, Num):
        return number_text(e.value), (_NEG if e.value < 0 else _ATOM)
    if isinstance(e, Signal):
        return e.name, _ATOM
    if isinstance(e, Apply):
        if e.fn == "neg":
            return "-" + _wrap(e.args[0], 4), _NEG
        if e.fn in _INFIX:
            level = _INFIX[e.fn]
            left, right = e.args
            if e.fn == "^":
                return f"{_wrap(left, _ATOM)} ^ {_wrap(right, 4)}", level
            return f"{_wrap(left, level)} {e.fn} {_wrap(right, level + 1)}", level
        return f"{e.fn}({', '.join(_expr(a)[0] for a in e.args)})", _ATOM
    raise TypeError(f"not an expression node: {e!r}")


def _wrap(e: Expr, min_level: int) -> str:
    text, level = _expr(e)
    return text if level >= min_level else f"({text})"


def expr_text(e: Expr) -> str:
    return _expr(e)[0]


def _interval(a: float, b: float | None) -> str:
    if b is None:
        return "" if a == 0 else f"[{number_text(a)}, inf]"
    return f"[{number_text(a)}, {number_text(b)}]"


def _operand(f: Node) -> str:
    text = formula_text(f)
    return text if isinstance(f, Pred | Const | Not | Always | Eventually) else f"({text})"


def _prefix_arg(f: Node) -> str:
    text = formula_text(f)
    return text if isinstance(f, Const) else f"({text})"


def formula_text(f: Node) -> str:
    if isinstance(f, Pred):
        return f"{expr_text(f.lhs)} {f.op} {expr_text(f.rhs)}"
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Not):
        return f"not {_prefix_arg(f.arg)}"
    if isinstance(f, Always):
        return f"always{_interval(f.a, f.b)} {_prefix_arg(f.arg)}"
    if isinstance(f, Eventually):
        return f"eventually{_interval(f.a, f.b)} {_prefix_arg(f.arg)}"
    if isinstance(f, And):
        return " and ".join(_operand(c) for c in f.args)
    if isinstance(f, Or):
        return " or ".join(_operand(c) for c in f.args)
    if isinstance(f, Iff):
        return f"{_operand(f.left)} iff {_operand(f.right)}"
    if isinstance(f, Until):
        return f"{_operand(f.left)} until{_interval(f.a, f.b)} {_operand(f.right)}"
    raise TypeError(f"not a formula node: {f!r}")
