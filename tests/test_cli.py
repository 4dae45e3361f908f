"""`stlc check` and `stlc eval`: outputs, JSON, exit codes, located errors, bad CSV files."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from stlc.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = str(ROOT / "examples" / "reach_avoid.stl")
CSV = str(ROOT / "examples" / "reach_avoid.csv")


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_eval_example(capsys):
    code, out, _ = run(capsys, "eval", EXAMPLE, "--signal", CSV)
    assert code == 0
    assert out.strip() == ("spec main: robustness 1 at t = 0 (satisfied); 50 samples, dt 0.5 "
                           "(the step of column 't')")


def test_eval_json_with_trace_and_params(capsys):
    code, out, _ = run(capsys, "eval", EXAMPLE, "--signal", CSV, "--spec", "reach",
                       "--param", "goal=[1,1]", "--trace", "--json")
    report = json.loads(out)
    assert code == 0
    assert report["dt"] == 0.5 and report["samples"] == 50
    assert report["horizon_samples"] == 40 and report["horizon_time"] == 20
    # the goal (1, 1) is the start point: reached at t = 0, robustness = the half-width 1
    assert report["robustness"] == 1.0 and report["satisfied"] is True
    # at the end the robot sits at (8, 8): 1 - max(|8 - 1|, |8 - 1|) = -6
    assert len(report["trace"]) == 50 and report["trace"][-1] == pytest.approx(-6.0)


def test_eval_violated_spec_still_exits_zero(capsys, tmp_path):
    spec = tmp_path / "s.stl"
    spec.write_text("signal x, y\nspec main := always x <= 5\n")
    code, out, _ = run(capsys, "eval", str(spec), "--signal", CSV)
    assert code == 0 and "(violated)" in out and "robustness -3" in out


def test_eval_trace_text(capsys, tmp_path):
    csv = tmp_path / "s.csv"
    csv.write_text("x,other\n1,a\n3,b\n-2,c\n")
    spec = tmp_path / "s.stl"
    spec.write_text("signal x\nspec main := eventually[0, 1] x >= 1\n")
    code, out, err = run(capsys, "eval", str(spec), "--signal", str(csv), "--trace")
    # 'other' is not a signal: ignored, text and all; the CSV alone on stdout
    assert code == 0
    assert out.splitlines() == ["t,robustness", "0,2", "1,2", "2,-3"]
    assert err.startswith("spec main: robustness 2 at t = 0 (satisfied); 3 samples, dt 1 ")


def test_check_lists_specs_and_horizons(capsys):
    code, out, _ = run(capsys, "check", EXAMPLE)
    assert code == 0
    assert "signals: x, y" in out
    assert "in_square(cx, cy, r)  template" in out and "main  horizon 20" in out


def test_check_json_reports_needed_params(capsys, tmp_path):
    spec = tmp_path / "p.stl"
    spec.write_text("signal x\nparam K: int\nspec main := eventually[0, K] x >= 0\n")
    code, out, _ = run(capsys, "check", str(spec), "--json")
    (report,) = json.loads(out)
    assert code == 0
    assert report["params"] == [{"name": "K", "kind": "int", "default": None}]
    assert report["specs"] == [{"name": "main", "needs": "K"}]


def test_spec_error_is_printed_gcc_style_and_exits_one(capsys, tmp_path):
    bad = tmp_path / "bad.stl"
    bad.write_text("signal x\nspec main := always[0, 3] (x >= unknown)\n")
    good = tmp_path / "good.stl"
    good.write_text("signal x\nspec main := x >= 0\n")
    code, out, err = run(capsys, "check", str(bad), str(good))
    assert code == 1
    assert err.splitlines() == [
        f"{bad}:2:33: error: unknown name 'unknown'",
        "  spec main := always[0, 3] (x >= unknown)",
        "  " + " " * 32 + "^",
    ]
    assert f"{good}: ok" in out  # the other file is still checked


@pytest.mark.parametrize(
    "content, message",
    [
        ("t,y\n0,1\n", "no column for signal(s) x (columns: t, y)"),
        ("", "the CSV file is empty"),
        ("x,y\n", "has a header but no data rows"),
        ("x,y\n1,2\nfoo,3\n", "data row 2, column 'x': 'foo' is not a finite number"),
        ("x,y\n1,2\nnan,3\n", "data row 2, column 'x': 'nan' is not a finite number"),
        ("x,y\n1,2\n3\n", "data row 2 has 1 fields, the header has 2"),
        ("t,x,y\n0,1,1\n1,1,1\n3,1,1\n", "column 't' is not uniformly increasing"),
    ],
)
def test_bad_csv_is_a_one_line_error(capsys, tmp_path, content, message):
    csv = tmp_path / "s.csv"
    csv.write_text(content)
    code, out, err = run(capsys, "eval", EXAMPLE, "--signal", str(csv), "--spec", "inside")
    assert code == 1 and out == ""
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_missing_files_and_bad_params(capsys, tmp_path):
    assert run(capsys, "eval", EXAMPLE, "--signal", str(tmp_path / "no.csv"))[0] == 1
    code, _, err = run(capsys, "eval", str(tmp_path / "no.stl"), "--signal", CSV)
    assert code == 1 and "cannot read spec file" in err
    code, _, err = run(capsys, "eval", EXAMPLE, "--signal", CSV, "--param", "K")
    assert code == 1 and "--param expects NAME=VALUE" in err
    code, _, err = run(capsys, "eval", EXAMPLE, "--signal", CSV, "--param", "Q=1")
    assert code == 1 and "unknown parameter(s) Q" in err
    code, _, err = run(capsys, "eval", EXAMPLE, "--signal", CSV, "--param", "K=100")
    assert code == 1 and "signal too short" in err and "needs 201 samples" in err


def test_usage_errors_exit_two(capsys):
    with pytest.raises(SystemExit) as ex:
        main(["eval", EXAMPLE])  # --signal is required
    assert ex.value.code == 2
    with pytest.raises(SystemExit) as ex:
        main(["frobnicate"])
    assert ex.value.code == 2


def test_module_entry_point():
    proc = subprocess.run([sys.executable, "-m", "stlc", "eval", EXAMPLE, "--signal", CSV],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0 and "(satisfied)" in proc.stdout


def test_plan_loco_one_plan(capsys, tmp_path):
    """`stlc plan --loco`: one plan from the nominal keyframe, printed and plotted."""
    code, out, _ = run(capsys, "plan", "--loco", "--json", "--out", str(tmp_path))
    report = json.loads(out)
    assert code == 0 and report["mode"] == "plan" and report["planner"] == "smooth-mpc"
    assert report["status"] == "optimal" and report["rho_check"] > 0
    assert len(report["durations"]) == 3 and len(report["footholds"]) == 2
    assert (tmp_path / "plan.png").stat().st_size > 10_000


def test_plan_loco_episode_with_alip(capsys, tmp_path):
    code, out, _ = run(capsys, "plan", "--loco", "--backend", "alip", "--push", "160@270:0",
                       "--out", str(tmp_path))
    assert code == 0 and "alip: push 160@270:0 -> recovered" in out
    assert "keyframes (step: rho_riem)" in out and (tmp_path / "episode.png").exists()


def test_plan_loco_errors(capsys):
    code, _, err = run(capsys, "plan", "--push", "100@0:0")
    assert code == 1 and "scenario file" in err
    code, _, err = run(capsys, "plan", "--loco", "--backend", "alip", "--stones", "1")
    assert code == 1 and "STL-MPC" in err
    code, _, err = run(capsys, "plan", "--loco", "--push", "100@0")
    assert code == 1 and "F@DEG:PHASE" in err
    code, _, err = run(capsys, "plan", "--loco", "--stones", "-1")
    assert code == 1 and "non-negative" in err
    code, _, err = run(capsys, "plan", "--loco", "--steps", "1", "--push", "100@0:0")
    assert code == 1 and "at least 2 steps" in err
    code, _, err = run(capsys, "plan", "--loco", "--backend", "foo")
    assert code == 1 and "unknown backend 'foo'" in err
