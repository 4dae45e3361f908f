"""A spec file read: ``load``/``parse``/``parse_formula`` turn a file and its includes (or one
inline formula) into a :class:`Spec`, a table of declarations checked for duplicates and
include cycles, which binds its specs to formulas through :class:`stlc.lang.bind.Binder`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stlc.core import Span, spec_error
from stlc.errors import SpecError
from stlc.formula import Formula
from stlc.lang import ast
from stlc.lang.bind import IDENT, Binder, Declared
from stlc.lang.grammar import RESERVED, parse_module, parse_term


def parse(text: str, filename: str = "<string>") -> Spec:
    """Parse spec text; includes are resolved relative to ``filename``'s folder."""
    return Spec._read(parse_module(text, filename), Path(filename).resolve().parent)


def parse_formula(text: str, signals: Sequence[str], filename: str = "<formula>") -> Spec:
    """A spec of one formula, RTAMT style (``always[0:5](x >= 3)``), over the given signals:
    its spec is 'main'. Names in ``signals`` that cannot name a signal (not identifiers,
    reserved words) are left out."""
    source, term = parse_term(text, filename)
    span = Span(source, 1, 1)
    names = tuple((s, span) for s in dict.fromkeys(signals) if IDENT.fullmatch(s)
                  and s not in RESERVED)  # fmt: skip
    decls = (ast.SignalDecl(span, names), ast.SpecDecl(span, "main", None, term))
    return Spec._read(ast.Module(source, decls), Path.cwd())


def load(path: str | Path) -> Spec:
    """Read a spec file and the files it includes."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise SpecError(f"cannot read spec file: {err.strerror or err}", str(path), 1, 1) from None
    except UnicodeDecodeError as err:
        raise SpecError(f"spec file is not UTF-8 text: {err.reason}", str(path), 1, 1) from None
    return Spec._read(parse_module(text, str(path)), path.resolve().parent, path.resolve())


class Spec:
    """The declarations of a spec file and its includes, ready to bind.

    ``signals`` are in declaration order (the column order of array signals);
    ``table`` maps every declared name to its :class:`Declared` entry.
    """

    def __init__(self, root: ast.Module, table: dict[str, Declared], signals: list[str]) -> None:
        self.root = root
        self.table = table
        self.signals = tuple(signals)

    # ----------------------------------------------------------------- reading
    @classmethod
    def _read(cls, root: ast.Module, folder: Path, path: Path | None = None) -> Spec:
        table: dict[str, Declared] = {}
        signals: list[str] = []
        seen: set[Path] = set()

        def declare(kind: str, name: str, span: Span, decl: ast.Decl | None) -> None:
            if name in table:
                prev = table[name]
                raise spec_error(
                    f"'{name}' is already declared (as a {prev.kind} at {prev.span})", span
                )
            table[name] = Declared(kind, name, span, decl)
            if kind == "signal":
                signals.append(name)

        def visit(module: ast.Module, here: Path, stack: tuple[Path, ...]) -> None:
            for d in module.decls:
                if isinstance(d, ast.SignalDecl):
                    for name, span in d.names:
                        declare("signal", name, span, None)
                elif isinstance(d, ast.ParamDecl):
                    declare("param", d.name, d.span, d)
                elif isinstance(d, ast.LetDecl):
                    declare("let", d.name, d.span, d)
                elif isinstance(d, ast.SpecDecl):
                    if d.params is not None and len(set(d.params)) != len(d.params):
                        raise spec_error(f"template '{d.name}' repeats an argument name", d.span)
                    declare("spec", d.name, d.span, d)
                else:
                    include(d, here, stack)

        def include(d: ast.IncludeDecl, here: Path, stack: tuple[Path, ...]) -> None:
            target = (here / d.path).resolve()
            if target in stack:
                chain = " -> ".join(p.name for p in (*stack, target))
                raise spec_error(f"include cycle: {chain}", d.span)
            if target in seen:
                return  # included already (a diamond), not a cycle
            try:
                text = target.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as err:
                why = getattr(err, "strerror", None) or str(err)
                raise spec_error(f"cannot include '{d.path}' ({target}): {why}", d.span) from None
            seen.add(target)
            visit(parse_module(text, str(target)), target.parent, (*stack, target))

        start = (path,) if path is not None else ()
        if path is not None:
            seen.add(path)
        visit(root, folder, start)
        return cls(root, table, signals)

    # ------------------------------------------------------------------ queries
    def names(self, kind: str) -> list[str]:
        """Declared names of one kind, in declaration order."""
        return [n for n, d in self.table.items() if d.kind == kind]

    @property
    def params(self) -> dict[str, ast.ParamDecl]:
        return {n: d.decl for n, d in self.table.items() if d.kind == "param"}  # type: ignore[misc]

    @property
    def specs(self) -> dict[str, ast.SpecDecl]:
        return {n: d.decl for n, d in self.table.items() if d.kind == "spec"}  # type: ignore[misc]

    def defaults(self) -> dict[str, float | np.ndarray | None]:
        """Every parameter's default value (None where it has none)."""
        binder = Binder(self.table, {})
        return {
            name: None if decl.default is None else binder.param(name, decl.span)
            for name, decl in self.params.items()
        }

    def default_name(self) -> str:
        """'main' if declared, else the last spec (without arguments) of the root file."""
        plain = [n for n, d in self.specs.items() if d.params is None]
        if "main" in plain:
            return "main"
        own = [n for n in plain if self.table[n].span.source is self.root.source]
        if not (own or plain):
            raise SpecError("the file declares no spec", self.root.source.filename, 1, 1,
                            self.root.source.line(1))
        return (own or plain)[-1]

    # ------------------------------------------------------------------ binding
    def formula(self, name: str | None = None, /, **params: Any) -> Formula:
        """Bind spec ``name`` (default: :meth:`default_name`) with parameter values."""
        name = self.default_name() if name is None else name
        entry = self.table.get(name)
        if entry is None or entry.kind != "spec":
            specs = ", ".join(self.specs) or "none"
            raise SpecError(
                f"no spec named '{name}' (specs: {specs})", self.root.source.filename, 1, 1,
                self.root.source.line(1),
            )
        decl: ast.SpecDecl = entry.decl  # type: ignore[assignment]
        if decl.params is not None:
            raise spec_error(
                f"spec '{name}' is a template with arguments ({', '.join(decl.params)}); "
                "call it from another spec",
                decl.span,
            )
        unknown = sorted(set(params) - set(self.params))
        if unknown:
            raise spec_error(
                f"unknown parameter(s) {', '.join(unknown)} given for spec '{name}' "
                f"(declared: {', '.join(self.params) or 'none'})",
                decl.span,
            )
        node = Binder(self.table, params).bind_spec(name, decl.span)
        return Formula(node, self.signals, name)
