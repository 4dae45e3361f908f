"""What a results table says: polar plots per phase, the largest recovered force, counts, and
solve times (``stlc report``; ``stlc sim --sweep`` and ``bench/rom_push_grid.py`` end with it).

Curves and columns are per controller: labelled by the controller's name when the table holds
one loop, by ``loop controller`` when it mixes the ROM and MuJoCo loops, with the criterion
added when it holds more than one (``recover_by``). The largest recovered force of a direction
and phase is the paper's "maximum allowable force": the largest F such that every grid force up
to F recovered (:func:`stlc.loco.romsim.max_recovered`; 0 when the smallest fails).

Pushes not on a grid (``--random``: one force per direction and phase, so no "largest
recovered force") are drawn as one polar scatter per controller instead (recovered filled),
and the force table is left out.

Paired comparison, where two or more controllers met the same pushes: against the first
controller, how many of the common pushes both, only one or neither recovered, and McNemar's
exact two-sided p-value (a binomial test of the pushes only one of the two recovered): the
probability of a split at least this uneven if the two recovered equally often. A count ratio
over a few dozen pushes moves by a push or two with any change; this says whether it could be
chance. On a grid also the direction-phase cells where the controller's largest recovered force
(on the common pushes) is below or above the first controller's, those below named.

Solve times, where the rows have them: the median over the episodes of each episode's median
solve, the 90th percentile of the episodes' 90th percentiles, the largest solve, and the mean
(total time over total solves).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from stlc.loco.romsim import max_recovered


def labels(rows: Sequence[dict[str, str]]) -> list[str]:
    """The curve label of each row (see the module docstring)."""
    loops = {r["loop"] for r in rows}
    criteria = {r["recover_by"] for r in rows}
    out = []
    for r in rows:
        name = r["controller"] if len(loops) == 1 else f"{r['loop']} {r['controller']}"
        if len(criteria) > 1:
            name += f" ({r['recover_by']} steps)"
        out.append(name)
    return out


def by_label(rows: Sequence[dict[str, str]]) -> dict[str, list[dict[str, str]]]:
    """Rows grouped by curve label (sorted by label)."""
    groups: dict[str, list[dict[str, str]]] = {}
    for label, r in zip(labels(rows), rows, strict=True):
        groups.setdefault(label, []).append(r)
    return dict(sorted(groups.items()))


def is_grid(rows: Sequence[dict[str, str]]) -> bool:
    """Whether the pushes of every controller form a grid (each direction and phase with more
    than one force), so that a largest recovered force means something."""
    for group in by_label(rows).values():
        cells: dict[tuple[str, str], set[str]] = {}
        for r in group:
            cells.setdefault((r["phase"], r["direction"]), set()).add(r["force"])
        if min(len(forces) for forces in cells.values()) < 2:
            return False
    return True


def plot(rows: Sequence[dict[str, str]], png: str | Path, title: str = "") -> Path:
    """The polar plot: for a grid, Fig. 6's (one panel per phase, every controller overlaid),
    else every push as a point (one panel per controller)."""
    from stlc.loco.plots import plot_push_grid, plot_push_scatter

    curves = [{**r, "planner": label} for label, r in zip(labels(rows), rows, strict=True)]
    return (plot_push_grid if is_grid(rows) else plot_push_scatter)(curves, png, title)


def max_force_table(rows: Sequence[dict[str, str]]) -> str:
    """Markdown: the largest recovered force (N) per direction (columns) and phase (rows),
    one block of rows per controller."""
    dirs = sorted({float(r["direction"]) for r in rows})
    lines = ["| controller | phase | " + " | ".join(f"{d:g}" for d in dirs) + " |",
             "| --- | --- |" + " ---: |" * len(dirs)]  # fmt: skip
    for label, group in by_label(rows).items():
        best = max_recovered(group)
        for phase in sorted({p for p, _ in best}):
            cells = [f"{best[(phase, d)]:g}" if (phase, d) in best else "" for d in dirs]
            lines.append(f"| {label} | {phase:.0%} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def counts_table(rows: Sequence[dict[str, str]]) -> str:
    """Markdown: rows, recovered pushes (and the ratio to the first controller) and the
    outcomes per controller."""
    groups = by_label(rows)
    base = None
    lines = ["| controller | episodes | recovered | ratio | outcomes |",
             "| --- | ---: | ---: | ---: | --- |"]  # fmt: skip
    for label, group in groups.items():
        ok = sum(r["recovered"] == "1" for r in group)
        base = ok if base is None else base
        outcomes: dict[str, int] = {}
        for r in group:
            outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
        words = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items(), key=lambda kv: -kv[1]))
        ratio = f"{ok / base:.2f}" if base else "-"
        lines.append(f"| {label} | {len(group)} | {ok} | {ratio} | {words} |")
    return "\n".join(lines)


#: The columns that make two rows the same push (of different controllers).
PUSH_KEY = ("speed", "force", "direction", "phase", "push_duration", "recover_by")


def push_key(row: dict[str, str]) -> tuple[str, ...]:
    """The row's push (:data:`PUSH_KEY`), to match rows of different controllers."""
    return tuple(row.get(k, "") for k in PUSH_KEY)


def paired(base: Sequence[dict[str, str]], other: Sequence[dict[str, str]]) -> dict[str, float]:
    """Recoveries of the pushes common to ``base`` and ``other`` (rows of one controller
    each): counts ``both``, ``only_base``, ``only_other``, ``neither`` and McNemar's exact
    two-sided ``p`` (see the module docstring; 1 when no push splits them)."""
    from scipy.stats import binomtest

    def recovered(rows: Sequence[dict[str, str]]) -> dict[tuple[str, ...], bool]:
        return {push_key(r): r["recovered"] == "1" for r in rows}

    a, b = recovered(base), recovered(other)
    pairs = [(a[k], b[k]) for k in a.keys() & b.keys()]
    out = {"both": sum(x and y for x, y in pairs), "only_base": sum(x and not y for x, y in pairs),
           "only_other": sum(y and not x for x, y in pairs),
           "neither": sum(not (x or y) for x, y in pairs)}  # fmt: skip
    split = out["only_base"] + out["only_other"]
    out["p"] = binomtest(out["only_other"], split, 0.5).pvalue if split else 1.0
    return out


def cells_against(base: Sequence[dict[str, str]], other: Sequence[dict[str, str]]
                  ) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:  # fmt: skip
    """The (phase, direction) cells of the pushes common to ``base`` and ``other`` (rows of one
    controller each, a grid) where ``other``'s largest recovered force
    (:func:`stlc.loco.romsim.max_recovered`) is below ``base``'s, and those where it is above."""
    common = {push_key(r) for r in base} & {push_key(r) for r in other}
    a, b = (max_recovered(r for r in rows if push_key(r) in common) for rows in (base, other))
    cells = sorted(a.keys() & b.keys())
    return [c for c in cells if b[c] < a[c]], [c for c in cells if b[c] > a[c]]


def paired_table(rows: Sequence[dict[str, str]]) -> str | None:
    """Markdown: each controller against the first on their common pushes (:func:`paired`);
    on a grid also the direction-phase cells where its largest recovered force is below or
    above the first's (:func:`cells_against`, those below listed); None when no two
    controllers share a push."""
    groups = list(by_label(rows).items())
    grid = is_grid(rows)
    lines, below_lists = [], []
    for label, group in groups[1:]:
        c = paired(groups[0][1], group)
        n = c["both"] + c["only_base"] + c["only_other"] + c["neither"]
        if not n:
            continue
        cells = ""
        if grid:
            below, above = cells_against(groups[0][1], group)
            cells = f" {len(below)} / {len(above)} |"
            if below:
                where = ", ".join(f"{d:g} deg at {p:.0%}" for p, d in below)
                below_lists.append(f"{label} below {groups[0][0]}: {where}.")
        lines.append(f"| {label} | {n} | {c['both']} | {c['only_other']} | "
                     f"{c['only_base']} | {c['neither']} | {c['p']:.3g} |" + cells)
    if not lines:
        return None
    head = [f"| controller | common pushes | both | only it | only {groups[0][0]} | neither "
            "| p (McNemar) |" + (" cells below / above |" if grid else ""),
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: |" + (" ---: |" if grid else "")]
    return "\n".join(head + lines + (["", *below_lists] if below_lists else []))


def _floats(rows: Sequence[dict[str, str]], column: str) -> np.ndarray:
    return np.array([float(r[column]) for r in rows if r.get(column, "") != ""])


def solve_table(rows: Sequence[dict[str, str]]) -> str | None:
    """Markdown: solve-time statistics per controller (ms), None when no row has them."""
    lines = ["| controller | solves | mean (ms) | median (ms) | p90 (ms) | max (ms) |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]  # fmt: skip
    any_times = False
    for label, group in by_label(rows).items():
        med, p90, top = (_floats(group, c) for c in ("solve_median", "solve_p90", "solve_max"))
        n, total = _floats(group, "n_solves"), _floats(group, "solve_total")
        if n.sum() == 0 or total.size == 0:
            continue
        any_times = True
        cells = [f"{n.sum():.0f}", f"{1e3 * total.sum() / n.sum():.2f}"]
        cells += [f"{1e3 * np.median(med):.2f}" if med.size else "-",
                  f"{1e3 * np.percentile(p90, 90):.2f}" if p90.size else "-",
                  f"{1e3 * top.max():.2f}" if top.size else "-"]  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) if any_times else None


def markdown(rows: Sequence[dict[str, str]], title: str = "Push recovery") -> str:
    """The whole report as Markdown."""
    parts = [f"# {title}", "", "## Recovered pushes", "", counts_table(rows)]
    if is_grid(rows):
        parts += ["", "## Largest recovered force (N)", "",
                  "Per direction (deg, counter-clockwise from forward; 90 = the robot's left) "
                  "and phase of the left-stance step: the largest F such that every grid force "
                  "up to F recovered.", "", max_force_table(rows)]  # fmt: skip
    pairs = paired_table(rows)
    if pairs is not None:
        parts += ["", "## Paired comparison", "", "The pushes both controllers met: which "
                  "recovered them, and the chance of a split this uneven if the two were equal "
                  "(McNemar's exact test); on a grid, the direction-phase cells where its "
                  "largest recovered force is below / above the first's.", "", pairs]  # fmt: skip
    solves = solve_table(rows)
    if solves is not None:
        parts += ["", "## Solve times", "", "Medians are over the episodes' median solves, "
                  "p90 over their 90th percentiles.", "", solves]  # fmt: skip
    return "\n".join(parts) + "\n"


def write(rows: Sequence[dict[str, str]], out: str | Path, stem: str = "report",
          title: str = "") -> tuple[Path, Path]:  # fmt: skip
    """``<stem>.png`` (the polar plot) and ``<stem>.md`` (the tables) in directory ``out``."""
    from stlc.errors import DataError

    if not rows:
        raise DataError("the results table has no rows")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    png = plot(rows, out / f"{stem}.png", title)
    md = out / f"{stem}.md"
    md.write_text(markdown(rows, title or "Push recovery"))
    return png, md
