"""``stlc report``: the report of a sweep's results table.

``stlc report DIR`` reads ``DIR/sweep.csv`` (or ``stlc report FILE.csv``, any results table,
the old ROM and MuJoCo tables included; several tables are read together, e.g. one sweep per
controller) and writes into ``--out`` (default: the first table's folder) ``report.png`` (the
polar plot per phase, every controller overlaid) and ``report.md`` (recovered counts, the
largest recovered force per direction and phase, solve-time statistics when the rows have
them), and prints the Markdown.
"""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "plots and tables of a push sweep's results (sweep.csv)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("tables", metavar="DIR", nargs="+",
                   help="a sweep's folder (its sweep.csv) or a results CSV; several are "
                        "reported together")  # fmt: skip
    p.add_argument("--out", metavar="DIR",
                   help="where to write report.png and report.md (default: the first "
                        "table's folder)")  # fmt: skip
    p.add_argument("--stem", default="report", metavar="NAME",
                   help="file name of the outputs without extension (default: report)")  # fmt: skip
    p.add_argument("--title", default="", help="plot and report title")
    p.add_argument("--recover-by", type=int, default=2, metavar="N",
                   help="the criterion of an old MuJoCo table, which does not record it "
                        "(default: 2)")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from stlc.errors import DataError
    from stlc.sweep import report
    from stlc.sweep.table import read_table

    paths = [Path(t) / "sweep.csv" if Path(t).is_dir() else Path(t) for t in args.tables]
    rows = []
    for path in paths:
        if not path.is_file():
            raise DataError(f"{path}: no such results table")
        rows += read_table(path, recover_by=args.recover_by)
    out = Path(args.out) if args.out else paths[0].parent
    if out.exists() and not out.is_dir():
        raise DataError(f"--out {out}: not a directory")
    png, md = report.write(rows, out, args.stem, args.title)
    print(md.read_text(), end="")
    print(f"wrote {png} and {md}")
    return 0
