"""stlc: a specification compiler for Signal Temporal Logic.

The public API (see docs/language.md in the project): ``parse``/``load`` a spec, bind it with
``Spec.formula(...)`` to a :class:`Formula`, evaluate it with the exact monitor, compile it with
``compile_mip`` (cvxpy) or ``compile_smooth`` (CasADi), or plan with ``plan``.
"""

from __future__ import annotations

import importlib
from typing import Any

from stlc.errors import DataError, SpecError, StlcError
from stlc.formula import Formula
from stlc.lang import Spec, load, parse

__version__ = "0.1.0"

__all__ = [
    "DataError",
    "Formula",
    "Spec",
    "SpecError",
    "StlcError",
    "__version__",
    "load",
    "parse",
]

# Names whose modules pull in heavy dependencies (cvxpy, CasADi) are imported on first use.
_LAZY = {
    "compile_mip": "stlc.backends.mip",
    "compile_smooth": "stlc.backends.smooth",
    "plan": "stlc.synth",
    "LinearSystem": "stlc.synth",
    "NonlinearSystem": "stlc.synth",
    "Cost": "stlc.synth",
    "Plan": "stlc.synth",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'stlc' has no attribute {name!r}")
