"""Errors a user can act on.

Every error that stlc raises on purpose derives from :class:`StlcError`; the CLI prints its
``str()`` and exits with status 1, never a traceback. :class:`SpecError` points at a place in a
spec file and prints gcc-style, with the source line and a caret.
"""

from __future__ import annotations


class StlcError(Exception):
    """An error in the user's input (spec, data, scenario, solver settings)."""


class DataError(StlcError):
    """Bad data: a CSV with a missing column, a signal of the wrong shape, a NaN, ..."""


class SpecError(StlcError):
    """An error located in a spec: ``FILE:LINE:COL: error: MESSAGE`` plus the line and a caret.

    ``line`` and ``col`` are 1-based. ``source`` is the text of the offending line when known.
    """

    def __init__(
        self,
        message: str,
        filename: str = "<string>",
        line: int = 1,
        col: int = 1,
        source: str | None = None,
    ) -> None:
        self.message = message
        self.filename = filename
        self.line = line
        self.col = col
        self.source = source
        super().__init__(self.__str__())

    def __str__(self) -> str:
        head = f"{self.filename}:{self.line}:{self.col}: error: {self.message}"
        if self.source is None:
            return head
        text = self.source.expandtabs(1)
        return f"{head}\n  {text}\n  {' ' * (self.col - 1)}^"


class NonlinearPredicateError(SpecError):
    """A predicate that a backend needs to be linear (affine in the signals) is not."""
