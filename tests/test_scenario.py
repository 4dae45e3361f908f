"""Scenario files and the `stlc compile` / `stlc plan` commands."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from stlc.backends.mip import compile_mip
from stlc.cli import main
from stlc.errors import DataError
from stlc.scenario import load_scenario

BENCH = Path(__file__).resolve().parents[1] / "specs" / "benchmarks"
RA = BENCH / "reach_avoid.toml"
RA_PARAMS = ["--param", "K=20", "--param", "goal=7,8,8,9", "--param", "obstacle=3,5,4,6"]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_scenario_loads_the_spec_and_the_system():
    sc = load_scenario(RA)
    assert sc.horizon == 20 and sc.x0.tolist() == [1, 2, 0, 0]
    assert sc.system.outputs == ["px", "py"] and sc.system.dt == 1.0
    assert sc.cost.norm == "l1" and sc.cost.weight == 0.01
    assert [r.label for r in sc.regions] == ["goal", "obstacle"]
    assert sc.regions[0].box == (7, 8, 8, 9)  # taken from the spec param it names
    phi = sc.formula(horizon=12)
    assert phi.horizon() == 12  # the horizon param follows the planning horizon


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("horizon = 20", "horizon = -1"), r"\[plan\] horizon must be a whole number"),
        (("[plot]", "[plott]"), "unknown table"),
        (('file = "reach_avoid.stl"', 'file = "reach_avoid.stl"\nfoo = 1'), r"\[spec\] unknown"),
        (("x0 = [1, 2, 0, 0]", "x0 = [1, 2, 0]"), r"\[plan.x0\] must have 4 entries"),
        (("B = [[0.5, 0], [0, 0.5], [1, 0], [0, 1]]", "B = [[0.5, 0]]"), "B has shape"),
        (('box = "goal"', 'box = "gaol"'), "names param 'gaol'"),
        (('norm = "l1"', 'norm = "l2"'), 'cost norm must be "l1" or "quadratic"'),
        (("u = [[-1, -1], [1, 1]]", "u = [[1, 1], [-1, -1]]"), "u_bounds needs lo <= hi"),
        (("title =", "title = = "), "not valid TOML"),
    ],
)
def test_bad_scenarios_say_what_and_where(tmp_path, edit, message):
    text = RA.read_text()
    assert edit[0] in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(edit[0], edit[1], 1).replace(
        'file = "reach_avoid.stl"', f'file = "{BENCH / "reach_avoid.stl"}"'))
    with pytest.raises(DataError, match=message):
        load_scenario(path)


def test_plan_command_writes_csv_png_json_and_eval_reads_the_csv(tmp_path, capsys):
    out = tmp_path / "plan"
    code, text, _ = run(capsys, "plan", RA, "--horizon", 10, "--out", out)
    assert code == 0
    assert "optimal" in text and "rho_check" in text
    report = json.loads((out / "plan.json").read_text())
    assert report["status"] == "optimal" and report["horizon"] == 10
    assert abs(report["rho"] - report["rho_check"]) <= 1e-6
    assert (out / "plan.png").stat().st_size > 10_000
    header = (out / "plan.csv").read_text().splitlines()[0].split(",")
    assert header == ["t", "px", "py", "x_px", "x_py", "x_vx", "x_vy", "u_ax", "u_ay"]
    table = np.loadtxt(out / "plan.csv", delimiter=",", skiprows=1)
    assert table.shape == (11, 9)
    # the dynamics hold in the file: p_{k+1} = p_k + v_k + u_k / 2
    assert np.allclose(table[1:, 3], table[:-1, 3] + table[:-1, 5] + table[:-1, 7] / 2)
    # an independent check through `stlc eval` on the written signal
    spec = BENCH / "reach_avoid.stl"
    code, text, _ = run(capsys, "eval", spec, "--signal", out / "plan.csv", "--param", "K=10",
                        "--param", "goal=7,8,8,9", "--param", "obstacle=3,5,4,6", "--json")
    assert code == 0
    assert json.loads(text)["robustness"] == pytest.approx(report["rho_check"], abs=1e-8)


def test_plan_command_reports_infeasibility_without_traceback(tmp_path, capsys):
    code, text, err = run(capsys, "plan", RA, "--horizon", 10, "--rho-min", 0.7)
    assert code == 1
    assert "infeasible" in text and "no plan: infeasible" in err and "Traceback" not in err
    fixed = tmp_path / "fixed.toml"  # the spec's K no longer follows the planning horizon
    fixed.write_text(RA.read_text().replace('horizon_param = "K"', "").replace(
        "params = { goal", "params = { K = 20, goal").replace(
        'file = "reach_avoid.stl"', f'file = "{BENCH / "reach_avoid.stl"}"'))
    code, _, err = run(capsys, "plan", fixed, "--horizon", 12)
    assert code == 1 and "planning horizon 12 is shorter" in err and "Traceback" not in err
    code, _, err = run(capsys, "plan", RA, "--option", "encoding=sos2")
    assert code == 1 and "unknown encoding" in err


def test_compile_summary_matches_compile_mip(capsys):
    code, text, err = run(capsys, "compile", BENCH / "reach_avoid.stl", *RA_PARAMS,
                          "--encoding", "reduced", "--bound", "px=0:10", "--bound", "py=0:10",
                          "--summary", "--json")  # fmt: skip
    assert code == 0 and err == ""
    report = json.loads(text)
    import cvxpy as cp

    from stlc.lang import load

    phi = load(BENCH / "reach_avoid.stl").formula(K=20, goal=[7, 8, 8, 9], obstacle=[3, 5, 4, 6])
    enc = compile_mip(phi, {s: cp.Variable(21) for s in ("px", "py")}, encoding="reduced",
                      bounds={"px": (0, 10), "py": (0, 10)})  # fmt: skip
    assert (report["binaries"], report["continuous"], report["constraints"]) == (
        enc.n_binary, enc.n_continuous, enc.n_constraints)
    assert report["samples"] == 21 and report["largest M"] == enc.big_m
    assert math.isfinite(report["encode time [s]"])
    code, text, err = run(capsys, "compile", BENCH / "reach_avoid.stl", *RA_PARAMS)
    assert code == 0 and "binaries" in text and "warning: no bounds for signal(s) px, py" in err


def test_compile_errors(capsys):
    code, _, err = run(capsys, "compile", BENCH / "reach_avoid.stl", *RA_PARAMS, "--horizon", 5)
    assert code == 1 and "shorter than the horizon" in err
    code, _, err = run(capsys, "compile", BENCH / "reach_avoid.stl", *RA_PARAMS,
                       "--bound", "px=0")  # fmt: skip
    assert code == 1 and "NAME=LO:HI" in err
    code, _, err = run(capsys, "compile", BENCH / "reach_avoid.stl", *RA_PARAMS,
                       "--backend", "milp")  # fmt: skip
    assert code == 1 and "unknown backend" in err
