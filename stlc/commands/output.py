"""How the commands print numbers: no ``-0``, and JSON without infinities.

JSON has no infinities (Python would write the invalid ``Infinity``). A value that is +/-inf
(the robustness of ``true``, of an empty window, ...) is written as ``null``, and the report's
``"infinite"`` object says which value it was: ``{"robustness": "inf", "trace[3]": "-inf"}``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def number(x: float, spec: str = ".6g") -> str:
    """``x`` formatted with ``spec``; a zero is ``0``, never ``-0``."""
    return format(x + 0.0, spec)


def to_json(report: dict[str, Any] | list[dict[str, Any]]) -> str:
    """The report (or a list of reports) as indented JSON, infinities as null listed under
    each report's ``"infinite"``."""
    if isinstance(report, list):
        return json.dumps([json.loads(to_json(r)) for r in report], indent=2)
    infinite: dict[str, str] = {}

    def clean(value: Any, path: str) -> Any:
        if isinstance(value, np.generic | np.ndarray):
            value = value.tolist()
        if isinstance(value, dict):
            return {k: clean(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v, f"{path}[{i}]") for i, v in enumerate(value)]
        if isinstance(value, float):
            if math.isfinite(value):
                return value + 0.0
            infinite[path] = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
            return None
        return value

    out = clean(report, "")
    if infinite:
        out["infinite"] = infinite
    return json.dumps(out, indent=2)
