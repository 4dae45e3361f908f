"""The sweep runner (stlc.sweep) on the ROM loop with ALIP (fast): keys, resume, the durable
table and its repair, the executors, errors, interruption and kills.

The MuJoCo loop's part (snapshot starts) is tests/test_sim_snapshot.py."""

import csv
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stlc.errors import DataError
from stlc.loco import romsim
from stlc.loco.alip import RomAlipPlanner
from stlc.loco.push import PAPER_GRID, Push, PushGrid
from stlc.sweep import report, rom
from stlc.sweep.executors import Dask, InProcess, Processes
from stlc.sweep.runner import run_sweep
from stlc.sweep.spec import KEY, EpisodeSpec
from stlc.sweep.table import COLUMNS, TIMING, Table, convert, read_table
from tests.subprocesses import default_sigint

REPO = Path(__file__).resolve().parents[1]
GRID12 = PushGrid(forces=(80.0, 240.0, 400.0), directions=(0.0, 90.0), phases=(0.0, 0.5))
SMALL = PushGrid(forces=(80.0, 400.0), directions=(0.0, 270.0), phases=(0.5,))


def _results(rows):
    """Rows without their wall-clock columns, by key."""
    return {tuple(r[k] for k in KEY): {k: v for k, v in r.items() if k not in TIMING}
            for r in rows}


def _lines(path):
    return Path(path).read_text().splitlines()


def test_a_row_is_the_rom_loops_own_episode(tmp_path):
    specs = rom.specs("alip", SMALL)
    summary = run_sweep(specs, tmp_path / "t.csv", progress=False)
    assert (summary.done, summary.skipped, summary.failed) == (4, 0, 0)
    assert [r["force"] for r in summary.rows] == ["80.0", "400.0", "80.0", "400.0"]
    for spec, row in zip(specs, summary.rows, strict=True):
        ep = romsim.simulate(RomAlipPlanner(), spec.push)  # the same episode, run directly
        assert row["recovered"] == str(int(ep.recovered)) and row["reason"] == ep.reason
        assert int(row["n_solves"]) == ep.n_solves == len(ep.solve_times)
        assert float(row["solve_max"]) >= float(row["solve_p90"]) >= float(row["solve_median"])
    with open(tmp_path / "t.csv") as f:
        assert tuple(next(csv.reader(f))) == COLUMNS
    # pandas reads the table; one row per episode
    df = pd.read_csv(tmp_path / "t.csv")
    assert list(df.columns) == list(COLUMNS) and len(df) == 4
    assert set(df["options"]) == {'{"steps_after":3}'}


def test_rerun_skips_finished_rows_and_every_setting_is_in_the_key(tmp_path):
    path = tmp_path / "t.csv"
    specs = rom.specs("alip", SMALL)
    first = run_sweep(specs[:3], path, progress=False)
    again = run_sweep(specs, path, progress=False)
    assert (first.done, again.done, again.skipped) == (3, 1, 3)
    assert len(_lines(path)) == 1 + 4
    # another speed, criterion or option runs its own rows, never the 0.3 m/s ones
    for other in (rom.specs("alip", SMALL, speed=0.4),
                  rom.specs("alip", SMALL, recover_by=3),
                  rom.specs("alip", SMALL, n_steps=3)):
        s = run_sweep(other, path, progress=False)
        assert (s.done, s.skipped) == (4, 0)
        assert {r["speed"] for r in s.rows} == {repr(other[0].speed)}
    assert len(_lines(path)) == 1 + 16
    rows = read_table(path)
    assert len({tuple(r[k] for k in KEY) for r in rows}) == 16
    # the 0.4 m/s rows really walked at 0.4 (a different episode from the 0.3 ones)
    fast = [r for r in rows if r["speed"] == "0.4"]
    slow = [r for r in rows if r["speed"] == "0.3" and r["options"] == '{"steps_after":3}'
            and r["recover_by"] == "2"]
    assert [r["min_reach_margin"] for r in fast] != [r["min_reach_margin"] for r in slow]


def test_the_same_rows_on_every_executor(tmp_path):
    """Acceptance 3: a 12-push grid in-process, on 2 local processes and on a Dask
    LocalCluster of 2 workers gives the same rows (all but the wall-clock columns)."""
    specs = rom.specs("alip", GRID12)
    got = {}
    for name, make in (("serial", InProcess), ("processes", lambda: Processes(2)),
                       ("dask", lambda: Dask(2))):
        ex = make()
        try:
            got[name] = run_sweep(specs, tmp_path / f"{name}.csv", ex, progress=False)
        finally:
            ex.close()
        assert got[name].done == 12 and got[name].failed == 0
    assert _results(got["serial"].rows) == _results(got["processes"].rows)
    assert _results(got["serial"].rows) == _results(got["dask"].rows)
    assert len(_results(got["serial"].rows)) == 12


def test_an_episode_that_raises_is_an_error_row_and_the_sweep_goes_on(tmp_path, monkeypatch):
    real = rom.simulate

    def flaky(planner, push, **kw):
        if push.force == 400.0 and push.direction == 0.0:
            raise RuntimeError("boom")
        return real(planner, push, **kw)

    monkeypatch.setattr(rom, "simulate", flaky)
    s = run_sweep(rom.specs("alip", SMALL), tmp_path / "t.csv", progress=False)
    assert (s.done, s.failed) == (4, 1)
    bad = [r for r in s.rows if r["outcome"] == "error"]
    assert len(bad) == 1 and bad[0]["reason"] == "error: RuntimeError: boom"
    assert bad[0]["recovered"] == "0"


def test_bad_specs_fail_before_any_episode(tmp_path):
    path = tmp_path / "t.csv"
    with pytest.raises(DataError, match="unknown ROM planner"):
        run_sweep(rom.specs("nope", SMALL), path, progress=False)
    with pytest.raises(DataError, match="recover_by <= steps_after"):
        run_sweep(rom.specs("alip", SMALL, recover_by=4), path, progress=False)
    with pytest.raises(DataError, match="unknown loop"):
        EpisodeSpec("moon", "alip", 0.3, Push(80, 0, 0.5))
    with pytest.raises(DataError, match="JSON"):
        EpisodeSpec("rom", "alip", 0.3, Push(80, 0, 0.5), options={"x": float("nan")})
    assert read_table(path) == []  # the header only


def test_a_truncated_last_row_is_cut_off_and_its_episode_runs_again(tmp_path):
    path = tmp_path / "t.csv"
    specs = rom.specs("alip", SMALL)
    run_sweep(specs[:3], path, progress=False)
    full = path.read_bytes()
    last = full.rstrip(b"\n").rfind(b"\n") + 1
    for cut in (last + 5, last + full[last:].find(b'"') + 3, len(full) - 1):  # inside quotes too
        path.write_bytes(full[:cut])  # a kill in the middle of writing the third row
        assert len(read_table(path)) == 2  # readers ignore the partial line
        s = run_sweep(specs, path, progress=False)
        assert (s.done, s.skipped) == (2, 2)  # the cut row and the fourth
        lines = _lines(path)
        assert len(lines) == 5 and lines[:3] == full.decode().splitlines()[:3]
        rows = read_table(path)
        assert len(rows) == 4 and len({tuple(r[k] for k in KEY) for r in rows}) == 4
        path.write_bytes(full)
    path.write_bytes(full[:10])  # a kill while the header was written
    s = run_sweep(specs, path, progress=False)
    assert s.done == 4 and tuple(_lines(path)[0].split(",")) == COLUMNS


def test_a_table_replaced_under_the_sweep_is_written_again_from_its_rows(tmp_path, capsys):
    """A ``git checkout`` or ``git stash`` of a committed table replaces the file while a sweep
    appends to it: the next row rewrites the file from every row of the sweep (before, the rows
    went on to the replaced file, which no name points to, and were lost)."""
    path = tmp_path / "t.csv"
    run_sweep(rom.specs("alip", SMALL)[:2], path, progress=False)
    rows = read_table(path)
    with Table(path) as table:
        old = path.read_text()
        path.unlink()
        path.write_text(old.splitlines()[0] + "\n")  # an older version: the header only
        table.append(rows[0] | {"force": "999.0"})
        assert "written again from its 2 rows" in capsys.readouterr().err
        table.append(rows[0] | {"force": "998.0"})
    lines = _lines(path)
    assert len(lines) == 5 and lines[1:3] == old.splitlines()[1:3]
    assert [r["force"] for r in read_table(path)][2:] == ["999.0", "998.0"]


def test_a_table_that_is_not_a_sweep_table_is_a_one_line_error(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"loop,controller\n\xff\xfe\x00rom,alip\n")
    for call in (lambda: read_table(bad), lambda: Table(bad)):
        with pytest.raises(DataError, match=r"not UTF-8 text \(byte 16\)"):
            call()
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(DataError, match="not a sweep table"):
        read_table(other)
    legacy = tmp_path / "legacy.csv"  # the old columns: readable, not appendable
    legacy.write_text("planner,speed,force,direction,phase,recovered,outcome,reason,t_end,steps,"
                      "distance,rtf\n")
    with pytest.raises(DataError, match="columns of an older sweep table"):
        Table(legacy)


def test_the_old_tables_convert(tmp_path):
    rom = tmp_path / "rom.csv"
    rom.write_text("planner,force,direction,phase,recovered,reason,first_inside,rho_step2,"
                   "rho_last,min_reach_margin,n_solves,solve_time,fallbacks\n"
                   "alip,80,0,0.5,1,recovered,2,1.0000,0.9000,0.3080,50,0.0202,0\n"
                   "alip,120,90,0.5,0,reach: far,,,,-0.0100,20,0.0100,0\n")
    sim = tmp_path / "sim.csv"
    sim.write_text("planner,speed,force,direction,phase,recovered,outcome,reason,t_end,steps,"
                   "distance,rtf\nmujoco-alip,0.3,80.0,0.0,0.5,1,recovered,recovered from "
                   "80@0:0.5,4.0085,11,1.22,0.33\n")
    a, b = read_table(rom), read_table(sim, recover_by=3)
    assert [r["outcome"] for r in a] == ["recovered", "reach"]
    assert a[0]["rho_judged"] == "0.9" and a[0]["solve_total"] == "0.0202"
    assert a[0]["options"] == '{"steps_after":3}' and a[0]["speed"] == "0.3"
    assert (b[0]["loop"], b[0]["controller"], b[0]["recover_by"]) == ("mujoco", "alip", "3")
    assert convert(rom, tmp_path / "new.csv") == 2
    assert read_table(tmp_path / "new.csv") == a


def test_report_of_the_committed_rom_grid(tmp_path):
    """The ROM results of docs/figures/rom_push_mpc.csv: counts as docs/locomotion-mpc.md
    states them, the table from max_recovered, the polar plot."""
    rows = read_table(REPO / "docs/figures/rom_push_mpc.csv")
    png, md = report.write(rows, tmp_path)
    text = md.read_text()
    for line in ("| alip | 432 | 177 | 1.00 |", "| mip-mpc | 432 | 184 | 1.04 |",
                 "| smooth-mpc | 432 | 301 | 1.70 |"):
        assert line in text
    alip = [r for r in rows if r["controller"] == "alip"]
    best = romsim.max_recovered(alip)
    row50 = " | ".join(f"{best[(0.5, d)]:g}" for d in range(0, 360, 30))
    assert f"| alip | 50% | {row50} |" in text
    assert "## Solve times" in text and png.stat().st_size > 30_000


def test_report_of_random_pushes_is_a_scatter_without_a_force_table(tmp_path):
    """Pushes off the grid (the committed ROM random run): no direction has two forces, so
    there is no largest recovered force; the counts stay, the plot is one scatter panel per
    controller."""
    rows = read_table(REPO / "docs/figures/rom_random/rom_push_grid.csv")
    assert not report.is_grid(rows) and report.is_grid(
        read_table(REPO / "docs/figures/rom_push_mpc.csv"))
    png, md = report.write(rows, tmp_path)
    text = md.read_text()
    recovered = sum(r["recovered"] == "1" for r in rows if r["controller"] == "alip")
    assert f"| alip | 40 | {recovered} | 1.00 |" in text
    assert "Largest recovered force" not in text and png.stat().st_size > 30_000


def _run_bench(out, *args, **kw):
    cmd = [sys.executable, str(REPO / "bench/rom_push_grid.py"), "--planner", "alip",
           "--out", str(out), *args]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, preexec_fn=default_sigint, **kw)


def _wait_rows(path, n, proc, timeout=120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.exists() and len(path.read_bytes().splitlines()) > n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the sweep wrote no rows")


@pytest.fixture(scope="module")
def row_s50(tmp_path_factory):
    """The s = 0.5 row of the paper's grid for ALIP, run uninterrupted."""
    grid = PushGrid(PAPER_GRID.forces, PAPER_GRID.directions, (0.5,))
    path = tmp_path_factory.mktemp("fresh") / "t.csv"
    return run_sweep(rom.specs("alip", grid), path, progress=False).rows


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_killed_sweep_keeps_every_finished_row_once(tmp_path, seed, row_s50):
    """Acceptance 4: SIGKILL at a random moment, rerun: every row written before the kill is
    kept, unchanged and once; the rest is run; the table parses."""
    rng = np.random.default_rng(seed)
    path = tmp_path / "rom_push_grid.csv"
    proc = _run_bench(tmp_path, "--phases", "0.5", "--workers", "1")
    _wait_rows(path, 1, proc)
    time.sleep(float(rng.uniform(0.0, 1.5)))
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = path.read_bytes()
    complete = before[: before.rfind(b"\n") + 1].decode().splitlines()
    rerun = _run_bench(tmp_path, "--phases", "0.5", "--workers", "1")
    _, err = rerun.communicate(timeout=600)
    assert rerun.returncode == 0, err.decode()
    lines = _lines(path)
    assert lines[: len(complete)] == complete  # nothing before the kill changed
    rows = read_table(path)
    keys = [tuple(r[k] for k in KEY) for r in rows]
    assert len(lines) == 1 + 108 and len(set(keys)) == 108
    assert _results(rows) == _results(row_s50)


def test_ctrl_c_keeps_every_finished_row(tmp_path):
    path = tmp_path / "rom_push_grid.csv"
    proc = _run_bench(tmp_path, "--phases", "0.5", "--workers", "2")
    _wait_rows(path, 3, proc)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C sends: the whole process group
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert "interrupted" in err.decode()
    rows = read_table(path)
    text = path.read_text()
    assert text.endswith("\n") and len(rows) == len(text.splitlines()) - 1 >= 3
    rerun = _run_bench(tmp_path, "--phases", "0.5", "--workers", "2")
    out, err = rerun.communicate(timeout=600)
    assert rerun.returncode == 0 and f"{len(rows)} skipped" in out.decode()
    assert len(read_table(path)) == 108


def test_workers_that_cannot_start_are_an_error_at_once(tmp_path):
    """A program read from standard input cannot be re-imported by spawned workers."""
    script = textwrap.dedent(f"""
        from stlc.loco.push import PushGrid
        from stlc.sweep import rom
        from stlc.sweep import run_sweep
        from stlc.sweep.executors import Processes
        run_sweep(rom.specs("alip", PushGrid((80.0,), (0.0, 90.0), (0.5,))),
                  {str(tmp_path / "t.csv")!r}, Processes(2), progress=False)
    """)
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-"], input=script, capture_output=True, text=True,
                          timeout=120, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.returncode != 0 and time.monotonic() - t0 < 60
    assert "worker processes died" in proc.stderr and "standard input" in proc.stderr


def test_one_progress_bar_over_the_whole_grid(tmp_path, capsys):
    specs = rom.specs("alip", GRID12)
    run_sweep(specs[:5], tmp_path / "t.csv")
    capsys.readouterr()
    run_sweep(specs, tmp_path / "t.csv")
    err = capsys.readouterr().err
    counts = {m.split("|")[-1].strip().split()[0] for m in err.replace("\r", "\n").splitlines()
              if "/12" in m}
    assert counts >= {"5/12", "12/12"} and "alip=" in err
    assert all(c.endswith("/12") for c in counts)  # never a bar of a chunk


def test_rows_record_their_code_and_a_rerun_says_when_it_keeps_others(tmp_path, capsys):
    from stlc.sweep.table import code_digest

    path = tmp_path / "t.csv"
    specs = rom.specs("alip", SMALL)
    s = run_sweep(specs, path, progress=False)
    assert {r["code"] for r in s.rows} == {code_digest()[:12]}
    text = path.read_text().replace(code_digest()[:12], "0123456789ab", 2)
    path.write_text(text)
    capsys.readouterr()
    again = run_sweep(specs, path, progress=False)
    assert again.skipped == 4 and "2 of the rows kept were computed by other code" in \
        capsys.readouterr().err


def test_the_rom_stl_mpc_option_collision_loads_the_shipped_mlps():
    import numpy as np

    from stlc.loco.collision import CollisionModel
    from stlc.sweep.rom import ROM_PLANNERS

    x = np.array([0.0, -0.12, 0.8, 0.3, 0.0, 0.0, 0.1, -0.25, 0.05])
    with_mlps = ROM_PLANNERS["smooth-mpc"](collision=True)
    np.testing.assert_allclose(with_mlps.collision(x), CollisionModel.load()(x))
    assert ROM_PLANNERS["mip-mpc"]().collision is None


def test_the_rom_mip_planners_differ_in_their_timing():
    from stlc.loco.rom import Stance
    from stlc.sweep.rom import ROM_PLANNERS

    fixed, search = ROM_PLANNERS["mip-mpc"](), ROM_PLANNERS["mip-mpc-search"]()
    assert not fixed._backend("mpc", Stance.LEFT).search
    assert search._backend("mpc", Stance.LEFT).search


def _push_row(controller, force, recovered, direction=90.0):
    return {"loop": "rom", "controller": controller, "speed": "0.3", "force": str(force),
            "direction": str(direction), "phase": "0.5", "push_duration": "0.1", "recover_by": "2",
            "recovered": "1" if recovered else "0",
            "outcome": "recovered" if recovered else "not-steady"}


def test_the_paired_comparison_counts_common_pushes_and_gives_mcnemars_exact_p():
    """Of 16 common pushes 10 only b recovers, 2 only a, 3 both, 1 neither (pushes of one
    controller alone are left out); p by hand: 2 P(X <= 2), X ~ Binomial(12, 1/2)."""
    outcomes = [(False, True)] * 10 + [(True, False)] * 2 + [(True, True)] * 3 + [(False, False)]
    rows = [_push_row(c, 100 + i, ok) for i, pair in enumerate(outcomes)
            for c, ok in zip("ab", pair, strict=True)]
    rows += [_push_row("a", 999, True), _push_row("b", 998, False)]  # not common
    c = report.paired([r for r in rows if r["controller"] == "a"],
                      [r for r in rows if r["controller"] == "b"])
    p = 2 * sum(math.comb(12, k) for k in range(3)) / 2**12
    assert (c["both"], c["only_base"], c["only_other"], c["neither"]) == (3, 2, 10, 1)
    assert c["p"] == pytest.approx(p) and 0.038 < p < 0.039
    assert f"| b | 16 | 3 | 10 | 2 | 1 | {p:.3g} |" in report.markdown(rows)
    same = report.paired(rows[:2], rows[:2])
    assert same["p"] == 1.0 and same["only_base"] == same["only_other"] == 0
    assert "Paired comparison" not in report.markdown([r for r in rows if r["controller"] == "a"])


def test_the_paired_comparison_counts_the_cells_below_and_above_the_first():
    """Largest recovered forces by hand (every force up to it recovered), on common pushes:
    at 90 deg a 120 N, b 80 N (b's 160 N after a failure does not count): below; at 180 deg a
    0, b 120 N: above; at 270 deg both 80 N, and a's extra 40 N failure, a push b did not meet,
    is left out (counted, it would make a's 0 and b above there too)."""
    results = {90.0: ((1, 1, 0), (1, 0, 1)), 180.0: ((0, 1, 0), (1, 1, 0)), 270.0: ((1, 0, 0),) * 2}
    rows = [_push_row(c, f, ok, d) for d, pair in results.items()
            for c, oks in zip("ab", pair, strict=True)
            for f, ok in zip((80, 120, 160), oks, strict=True)]
    rows.append(_push_row("a", 40, False, 270.0))

    def split(controller):
        return [r for r in rows if r["controller"] == controller]

    assert report.cells_against(split("a"), split("b")) == ([(0.5, 90.0)], [(0.5, 180.0)])
    assert report.cells_against(split("b"), split("a")) == ([(0.5, 180.0)], [(0.5, 90.0)])
    text = report.markdown(rows)
    assert "| 1 / 1 |" in text and "b below a: 90 deg at 50%." in text
    assert "cells below" not in report.markdown([r for r in rows if r["force"] == "80"])

