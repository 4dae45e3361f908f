"""The canonical printer: core formulas back to spec text.

The output parses back to an equal core formula (tested as a property). Parentheses are
placed by precedence for expressions; formula operands that are not atoms or prefix forms
are always parenthesised, which keeps the text readable and unambiguous.
"""

from __future__ import annotations

import math

from stlc.core import (
    Always,
    And,
    Apply,
    Const,
    Eventually,
    Expr,
    Iff,
    Node,
    Not,
    Num,
    Or,
    Pred,
    Signal,
    Until,
)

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
