"""Binding: from the declarations of a spec (:class:`stlc.lang.spec.Spec`) to core formulas.

:class:`Binder` binds one spec (``Spec.formula(name, **params)`` makes one): it resolves names
(template arguments and comprehension indices, then params, lets and signals), applies
parameter values, expands spec references, templates and comprehensions, folds constant
arithmetic, converts interval units and checks what can be checked before any signal is seen.
The result is a :class:`~stlc.formula.Formula` over the core IR of :mod:`stlc.core`. Every
error is a :class:`SpecError` at the offending place.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from stlc.core import (
    FUNCTIONS,
    NUMPY_FUNCTIONS,
    Always,
    Apply,
    Const,
    Eventually,
    Expr,
    Iff,
    Node,
    Not,
    Num,
    Pred,
    Signal,
    Span,
    Until,
    and_of,
    or_of,
    signals_of,
    spec_error,
)
from stlc.errors import SpecError
from stlc.lang import ast
from stlc.lang.grammar import RTAMT_LETTERS

#: Seconds per interval unit.
UNITS = {None: 1.0, "s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: Deepest formula/expression nesting accepted (the backends recurse over it).
MAX_NESTING = 200
#: Largest number of instances one comprehension may expand to.
MAX_EXPANSION = 100_000
_BUILTINS = {f: n for f, n in FUNCTIONS.items() if f.isalpha() and f != "neg"}
IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class MissingParameter(SpecError):
    """A parameter without default was used but not given (``.param`` names it)."""

    def __init__(self, param: str, span: Span) -> None:
        self.param = param
        err = spec_error(
            f"parameter '{param}' has no value: give it when binding "
            f"(formula(..., {param}=...) or --param {param}=...) or declare a default",
            span,
        )
        super().__init__(err.message, err.filename, err.line, err.col, err.source)


@dataclass(frozen=True)
class Declared:
    """A declaration in the table of a :class:`stlc.lang.spec.Spec`."""

    kind: str  # "signal", "param", "let", "spec"
    name: str
    span: Span
    decl: ast.Decl | None  # None for signals


class Binder:
    """One binding of one spec: parameter values, expansion stack, caches."""

    def __init__(self, table: dict[str, Declared], given: Mapping[str, Any]) -> None:
        self.table = table
        self.given = given
        self.values: dict[str, float | np.ndarray] = {}
        self.lets: dict[str, Expr] = {}
        self.bound_specs: dict[str, Node] = {}
        self.active: list[str] = []
        self.depth = 0

    # -------------------------------------------------------------- helpers
    def _enter(self, what: str, span: Span) -> None:
        if what in self.active:
            chain = " -> ".join((*self.active[self.active.index(what):], what))
            raise spec_error(f"definition cycle: {chain}", span)
        self.active.append(what)

    def _nested(self, span: Span) -> None:
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise spec_error(f"formula nested more than {MAX_NESTING} levels deep", span)

    def _unknown(self, name: str, span: Span, what: str) -> SpecError:
        close = difflib.get_close_matches(name, list(self.table), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        if name in RTAMT_LETTERS:
            hint = (f" (RTAMT's '{name}' is '{RTAMT_LETTERS[name]}', which stlc does not "
                    "support; here it is a name)")  # fmt: skip
        return spec_error(f"unknown {what} '{name}'{hint}", span)

    # -------------------------------------------------------------- formulas
    def bind_spec(self, name: str, span: Span) -> Node:
        if name not in self.bound_specs:
            decl: ast.SpecDecl = self.table[name].decl  # type: ignore[assignment]
            self._enter(f"spec {name}", span)
            self.bound_specs[name] = self.formula(decl.body, {})
            self.active.pop()
        return self.bound_specs[name]

    def formula(self, t: ast.Term, scope: dict[str, Expr]) -> Node:
        self._nested(t.span)
        try:
            return self._formula(t, scope)
        finally:
            self.depth -= 1

    def _formula(self, t: ast.Term, scope: dict[str, Expr]) -> Node:
        f = self.formula
        if isinstance(t, ast.Compare):
            exprs = [self.expr(e, scope) for e in t.operands]
            preds = [Pred(exprs[i], op, exprs[i + 1], t.span) for i, op in enumerate(t.ops)]
            return and_of(preds, t.span)
        if isinstance(t, ast.Bool):
            return Const(t.value, t.span)
        if isinstance(t, ast.NotF):
            return Not(f(t.arg, scope), t.span)
        if isinstance(t, ast.Logic):
            children = [f(c, scope) for c in t.args]
            return (and_of if t.op == "and" else or_of)(children, t.span)
        if isinstance(t, ast.Implies):
            return or_of([Not(f(t.left, scope), t.span), f(t.right, scope)], t.span)
        if isinstance(t, ast.IffF):
            return Iff(f(t.left, scope), f(t.right, scope), t.span)
        if isinstance(t, ast.XorF):
            return Not(Iff(f(t.left, scope), f(t.right, scope), t.span), t.span)
        if isinstance(t, ast.Temporal):
            a, b, span = self.interval(t.interval, scope, t.span)
            cls = Always if t.op == "always" else Eventually
            return cls(a, b, f(t.arg, scope), span)
        if isinstance(t, ast.At):
            at = self.bound(t.time, scope)
            return Always(at, at, f(t.arg, scope), t.time.span)
        if isinstance(t, ast.UntilF):
            a, b, span = self.interval(t.interval, scope, t.span)
            return Until(a, b, f(t.left, scope), f(t.right, scope), span)
        if isinstance(t, ast.Comprehension):
            return self.comprehension(t, scope)
        if isinstance(t, ast.Name):
            return self.reference(t, scope)
        if isinstance(t, ast.Call):
            return self.template(t, scope)
        raise spec_error(
            "expected a formula, found an expression; compare it with something "
            "(e.g. '... >= 0')",
            t.span,
        )

    def reference(self, t: ast.Name, scope: dict[str, Expr]) -> Node:
        if t.id in scope:
            raise spec_error(f"'{t.id}' is a value, not a formula", t.span)
        entry = self.table.get(t.id)
        if entry is None:
            raise self._unknown(t.id, t.span, "spec")
        if entry.kind != "spec":
            raise spec_error(
                f"'{t.id}' is a {entry.kind}, not a formula; compare it with something "
                f"(e.g. '{t.id} >= 0')",
                t.span,
            )
        decl: ast.SpecDecl = entry.decl  # type: ignore[assignment]
        if decl.params is not None:
            raise spec_error(
                f"template '{t.id}' takes {len(decl.params)} argument(s): "
                f"{t.id}({', '.join(decl.params)})",
                t.span,
            )
        return self.bind_spec(t.id, t.span)

    def template(self, t: ast.Call, scope: dict[str, Expr]) -> Node:
        entry = self.table.get(t.name)
        if entry is None or entry.kind != "spec":
            if t.name in _BUILTINS or t.name == "len" or entry is not None:
                raise spec_error(
                    f"expected a formula, found the value '{t.name}(...)'; compare it with "
                    "something (e.g. '... >= 0')",
                    t.span,
                )
            raise self._unknown(t.name, t.span, "spec")
        decl: ast.SpecDecl = entry.decl  # type: ignore[assignment]
        if decl.params is None:
            raise spec_error(f"spec '{t.name}' takes no arguments", t.span)
        if len(t.args) != len(decl.params):
            raise spec_error(
                f"template '{t.name}' takes {len(decl.params)} argument(s) "
                f"({', '.join(decl.params)}), got {len(t.args)}",
                t.span,
            )
        args = {p: self.expr(a, scope) for p, a in zip(decl.params, t.args, strict=True)}
        self._enter(f"spec {t.name}", t.span)
        try:
            return self.formula(decl.body, args)
        finally:
            self.active.pop()

    def comprehension(self, t: ast.Comprehension, scope: dict[str, Expr]) -> Node:
        lo, hi = (self.integer(e, scope, "comprehension bound") for e in (t.lo, t.hi))
        if hi - lo + 1 > MAX_EXPANSION:
            raise spec_error(
                f"comprehension {lo}..{hi} would expand to {hi - lo + 1} formulas "
                f"(at most {MAX_EXPANSION})",
                t.span,
            )
        body = [
            self.formula(t.body, {**scope, t.var: Num(float(i), t.span)})
            for i in range(lo, hi + 1)
        ]
        return (and_of if t.op == "and" else or_of)(body, t.span)

    # ------------------------------------------------------------- intervals
    def interval(
        self, iv: ast.Interval | None, scope: dict[str, Expr], span: Span
    ) -> tuple[float, float | None, Span]:
        if iv is None:
            return 0.0, None, span
        a = self.bound(iv.lo, scope)
        if iv.hi.expr is None:  # [a, inf]: to the end of the signal
            return a, None, iv.span
        b = self.bound(iv.hi, scope)
        if b < a:
            raise spec_error(
                f"empty interval [{a:g}, {b:g}]: the upper bound is less than the lower bound",
                iv.span,
            )
        return a, b, iv.span

    def bound(self, bd: ast.Bound, scope: dict[str, Expr]) -> float:
        if bd.expr is None:
            raise spec_error("inf can only be the upper bound of an interval ([a, inf])",
                             bd.span)  # fmt: skip
        value = self.constant(bd.expr, scope, "a time bound") * UNITS[bd.unit]
        if value < 0:
            raise spec_error(f"time bound {value:g} is negative", bd.span)
        return value

    # ------------------------------------------------------------ expressions
    def constant(self, t: ast.Term, scope: dict[str, Expr], what: str) -> float:
        e = self.expr(t, scope)
        if not isinstance(e, Num):
            sig = ", ".join(sorted(signals_of(e)))
            raise spec_error(f"{what} must be a constant; this one depends on {sig}", t.span)
        return e.value

    def integer(self, t: ast.Term, scope: dict[str, Expr], what: str) -> int:
        v = self.constant(t, scope, what)
        if v != round(v):
            raise spec_error(f"{what} must be an integer, got {v:g}", t.span)
        return round(v)

    def expr(self, t: ast.Term, scope: dict[str, Expr]) -> Expr:
        self._nested(t.span)
        try:
            return self._expr(t, scope)
        finally:
            self.depth -= 1

    def _expr(self, t: ast.Term, scope: dict[str, Expr]) -> Expr:
        if isinstance(t, ast.Number):
            if not math.isfinite(t.value):
                raise spec_error("number is too large", t.span)
            return Num(t.value, t.span)
        if isinstance(t, ast.Name):
            return self.name(t, scope)
        if isinstance(t, ast.Index):
            return self.index(t, scope)
        if isinstance(t, ast.Neg):
            return _fold(Apply("neg", (self.expr(t.operand, scope),), t.span))
        if isinstance(t, ast.Arith):
            return self.chain(t, scope)
        if isinstance(t, ast.Call):
            return self.call(t, scope)
        raise spec_error("expected an expression (a value), found a formula", t.span)

    def chain(self, t: ast.Arith, scope: dict[str, Expr]) -> Expr:
        """``a + b - c + ...`` (or ``a * b / c ...``): up to :data:`MAX_CHAIN` terms nested
        from the left as written; a longer chain is grouped pairwise, so that a sum of 250
        terms nests 8 levels deep, not 250 (the same real number; the last bits of rounding
        may differ from left-to-right)."""
        group = _CHAINS.get(t.op)
        links: list[ast.Arith] = []  # the operators of the chain, right to left
        node: ast.Term = t
        while group is not None and isinstance(node, ast.Arith) and node.op in group:
            links.append(node)
            node = node.left
        if len(links) < 2:
            return _fold(Apply(t.op, (self.expr(t.left, scope), self.expr(t.right, scope)),
                               t.span))  # fmt: skip
        links.reverse()
        pairwise = len(links) + 1 > MAX_CHAIN
        depth = math.ceil(math.log2(len(links) + 1)) if pairwise else len(links)
        self.depth += depth - 1  # the depth of the tree built below, as nesting goes
        try:
            first = self.expr(node, scope)
            rest = [(link.op, link, self.expr(link.right, scope)) for link in links]
        finally:
            self.depth -= depth - 1
        if not pairwise:
            out = first
            for op, link, e in rest:
                out = _fold(Apply(op, (out, e), link.span))
            return out
        return _pairwise(first, rest, group)

    def name(self, t: ast.Name, scope: dict[str, Expr]) -> Expr:
        if t.id in scope:
            return scope[t.id]
        entry = self.table.get(t.id)
        if entry is None:
            raise self._unknown(t.id, t.span, "name")
        if entry.kind == "signal":
            return Signal(t.id, t.span)
        if entry.kind == "param":
            value = self.param(t.id, t.span)
            if isinstance(value, np.ndarray):
                raise spec_error(f"array parameter '{t.id}' needs an index: {t.id}[i]", t.span)
            return Num(value, t.span)
        if entry.kind == "let":
            return self.let(t.id, t.span)
        raise spec_error(f"'{t.id}' is a spec (a formula), not a value", t.span)

    def let(self, name: str, span: Span) -> Expr:
        if name not in self.lets:
            decl: ast.LetDecl = self.table[name].decl  # type: ignore[assignment]
            self._enter(f"let {name}", span)
            self.lets[name] = self.expr(decl.expr, {})
            self.active.pop()
        return self.lets[name]

    def index(self, t: ast.Index, scope: dict[str, Expr]) -> Expr:
        entry = self.table.get(t.name)
        if t.name in scope or entry is None or entry.kind != "param":
            what = "a value" if t.name in scope else (f"a {entry.kind}" if entry else None)
            if what is None:
                raise self._unknown(t.name, t.span, "array parameter")
            raise spec_error(f"'{t.name}' is {what}, not an array; it cannot be indexed", t.span)
        arr = self.param(t.name, t.span)
        if not isinstance(arr, np.ndarray):
            raise spec_error(f"parameter '{t.name}' is not an array; it cannot be indexed", t.span)
        i = self.integer(t.index, scope, "an array index")
        if not 0 <= i < len(arr):
            raise spec_error(
                f"index {i} is out of range for '{t.name}' of length {len(arr)}", t.index.span
            )
        return Num(float(arr[i]), t.span)

    def call(self, t: ast.Call, scope: dict[str, Expr]) -> Expr:
        if t.name == "len":
            if len(t.args) != 1:
                raise spec_error(f"len takes 1 argument, got {len(t.args)}", t.span)
            (arg,) = t.args
            entry = self.table.get(arg.id) if isinstance(arg, ast.Name) else None
            value = self.param(arg.id, arg.span) if entry and entry.kind == "param" else None
            if not isinstance(value, np.ndarray):
                raise spec_error("len() takes an array parameter", arg.span)
            return Num(float(len(value)), t.span)
        if t.name not in _BUILTINS:
            entry = self.table.get(t.name)
            if entry is not None and entry.kind == "spec":
                raise spec_error(
                    f"'{t.name}' is a spec (a formula), not a function; it cannot be used "
                    "as a value",
                    t.span,
                )
            raise self._unknown(t.name, t.span, "function")
        arity = _BUILTINS[t.name]
        if len(t.args) != arity:
            raise spec_error(f"{t.name} takes {arity} argument(s), got {len(t.args)}", t.span)
        return _fold(Apply(t.name, tuple(self.expr(a, scope) for a in t.args), t.span))

    # ---------------------------------------------------------------- params
    def param(self, name: str, span: Span) -> float | np.ndarray:
        if name not in self.values:
            decl: ast.ParamDecl = self.table[name].decl  # type: ignore[assignment]
            self._enter(f"param {name}", span)
            self.values[name] = self._param_value(decl, span)
            self.active.pop()
        return self.values[name]

    def _param_value(self, decl: ast.ParamDecl, use: Span) -> float | np.ndarray:
        name = decl.name
        if name in self.given:
            return _check_value(decl, self.given[name])
        if decl.default is None:
            raise MissingParameter(name, use)
        if decl.kind == "array":
            items = decl.default if isinstance(decl.default, tuple) else (decl.default,)
            return np.array([self.constant(e, {}, "an array element") for e in items])
        value = self.constant(decl.default, {}, f"the default of '{name}'")  # type: ignore[arg-type]
        if decl.kind == "int" and value != round(value):
            raise spec_error(f"parameter '{name}' is an int; its default is {value:g}", decl.span)
        return value


def _check_value(decl: ast.ParamDecl, value: Any) -> float | np.ndarray:
    """A parameter value given from Python or the command line, checked against its kind."""
    name = decl.name
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise spec_error(f"parameter '{name}' must be numeric, got {value!r}", decl.span) from None
    if decl.kind == "array":
        if arr.ndim != 1:
            raise spec_error(
                f"parameter '{name}' is an array; give a list of numbers, got {value!r}",
                decl.span,
            )
    elif arr.ndim != 0:
        raise spec_error(f"parameter '{name}' is a number, got {value!r}", decl.span)
    if not np.all(np.isfinite(arr)):
        raise spec_error(f"parameter '{name}' must be finite, got {value!r}", decl.span)
    if decl.kind == "array":
        return arr
    if decl.kind == "int" and float(arr) != round(float(arr)):
        raise spec_error(f"parameter '{name}' is an int, got {value!r}", decl.span)
    return float(arr)


#: Operators that chain from the left, by group: the first of a group applies a term, the
#: second its inverse.
_CHAINS = {"+": ("+", "-"), "-": ("+", "-"), "*": ("*", "/"), "/": ("*", "/")}
#: Longest chain nested from the left as written (see ``Binder.chain``).
MAX_CHAIN = 32


def _pairwise(first: Expr, rest: list[tuple[str, ast.Arith, Expr]],
              group: tuple[str, str]) -> Expr:  # fmt: skip
    """``first op1 e1 op2 e2 ...`` as a balanced tree: ``L + (R)`` or ``L - (R')`` where R'
    flips the operators of the right half (a - (b + c) = a - b - c)."""
    if not rest:
        return first
    mid = len(rest) // 2
    left = _pairwise(first, rest[:mid], group)
    op, link, head = rest[mid]
    flip = op == group[1]
    tail = [(group[1] if (o == group[0]) == flip else group[0], ln, e)
            for o, ln, e in rest[mid + 1:]]  # fmt: skip
    return _fold(Apply(op, (left, _pairwise(head, tail, group)), link.span))


def _fold(e: Apply) -> Expr:
    """Evaluate an application of constants; keep anything that reads a signal."""
    if not all(isinstance(a, Num) for a in e.args):
        return e
    with np.errstate(all="ignore"):
        value = float(NUMPY_FUNCTIONS[e.fn](*(a.value for a in e.args)))  # type: ignore[attr-defined]
    if not math.isfinite(value):
        raise spec_error(
            f"'{Apply(e.fn, e.args)}' is not a finite real number (= {value})", e.span
        )
    return Num(value, e.span)
