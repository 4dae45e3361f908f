"""``stlc check FILE...``: parse and bind with default parameters; list what each file holds.

``FILE`` may be ``-`` (standard input). Horizons are in the time unit of the spec's bounds
(``horizon_time``): ``always[0, 500 ms] p`` has horizon 0.5 whatever the sampling period.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from stlc.commands.options import read_spec
from stlc.commands.output import number, to_json
from stlc.errors import StlcError

HELP = "parse spec files and bind their specs with default parameters"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="+", metavar="FILE", help="spec files (.stl; - reads stdin)")
    p.add_argument("--json", action="store_true", help="print a JSON report")


def describe(path: str) -> dict[str, Any]:
    """What a spec file declares, with the horizon of every spec bound with its defaults."""
    from stlc.lang.bind import MissingParameter

    spec = read_spec(path)
    params = []
    for name, value in spec.defaults().items():
        kind = spec.params[name].kind
        default = value.tolist() if hasattr(value, "tolist") else value
        params.append({"name": name, "kind": kind, "default": default})
    specs: list[dict[str, Any]] = []
    for name, decl in spec.specs.items():
        item: dict[str, Any] = {"name": name}
        if decl.params is not None:
            item["template"] = list(decl.params)
        else:
            try:
                item["horizon_time"] = spec.formula(name).horizon_time()
            except MissingParameter as err:
                item["needs"] = err.param
        specs.append(item)
    return {"file": path, "signals": list(spec.signals), "params": params,
            "lets": spec.names("let"), "specs": specs}  # fmt: skip


def _text(report: dict[str, Any]) -> str:
    def param(p: dict[str, Any]) -> str:
        shown = f"{p['name']}[]" if p["kind"] == "array" else p["name"]
        kind = "" if p["kind"] != "int" else ": int"
        value = p["default"]
        if value is None:
            return f"{shown}{kind} (required)"
        text = f"[{', '.join(number(v, 'g') for v in value)}]" if isinstance(value, list) \
            else number(value, "g")
        return f"{shown}{kind} = {text}"

    def spec(s: dict[str, Any]) -> str:
        if "template" in s:
            return f"{s['name']}({', '.join(s['template'])})  template"
        if "needs" in s:
            return f"{s['name']}  needs parameter {s['needs']}"
        return f"{s['name']}  horizon {number(s['horizon_time'], 'g')}"

    lines = [f"{report['file']}: ok", f"  signals: {', '.join(report['signals']) or '-'}"]
    lines.append(f"  params:  {', '.join(param(p) for p in report['params']) or '-'}")
    if report["lets"]:
        lines.append(f"  lets:    {', '.join(report['lets'])}")
    specs = [spec(s) for s in report["specs"]] or ["-"]
    lines.append(f"  specs:   {specs[0]}")
    lines += [f"           {s}" for s in specs[1:]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    reports, status = [], 0
    for path in args.files:
        try:
            report = describe(path)
        except StlcError as err:
            status = 1
            print(err, file=sys.stderr)
            reports.append({"file": path, "error": str(err)})
            continue
        reports.append(report)
        if not args.json:
            print(_text(report))
    if args.json:
        print(to_json(reports))
    return status
