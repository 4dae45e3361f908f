"""Regression tests of the hardening pass (issue 15): each case a new user hit with bad or
unusual input, in the issue's order. Silent wrong results, lost data, tracebacks, unclear
messages, usability. Values are computed by hand in the comments."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import stlc
from stlc.cli import main
from stlc.errors import DataError, SpecError
from stlc.scenario import load_scenario
from tests.subprocesses import default_sigint

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "reach_avoid.stl"
CSV = ROOT / "examples" / "reach_avoid.csv"
BENCH = ROOT / "specs" / "benchmarks"

#: A scenario that solves in milliseconds: two integrators must reach x >= GOAL within K steps.
TINY = """title = "tiny"
[spec]
file = "tiny.stl"
horizon_param = "K"
params = {{ goal = {goal} }}
[system]
A = [[1, 0], [0, 1]]
B = [[1, 0], [0, 1]]
C = [[1, 0], [0, 1]]
outputs = ["x", "y"]
[bounds]
u = {u}
[plan]
x0 = [0, 0]
horizon = 3
"""
TINY_STL = "signal x, y\nparam K = 3\nparam goal = 1\nspec main := eventually[0, K] x >= goal\n"


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def stlc_cmd(*argv, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stlc", *map(str, argv)], capture_output=True,
                          cwd=ROOT, **kw)  # fmt: skip


def tiny(tmp_path, goal="1", u="[-1, 1]", extra="") -> Path:
    (tmp_path / "tiny.stl").write_text(TINY_STL)
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(goal=goal, u=u) + extra)
    return path


# ------------------------------------------------------------------- silent wrong results
def test_csv_with_a_byte_order_mark_keeps_its_time_column(tmp_path, capsys):
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + CSV.read_bytes())
    code, out, _ = cli(capsys, "eval", EXAMPLE, "--signal", bom)
    # dt 0.5 from the t column (not the fallback 1): satisfied with robustness 1, as without BOM
    assert code == 0 and "robustness 1 at t = 0 (satisfied)" in out
    assert "dt 0.5 (the step of column 't')" in out


def test_eval_says_which_dt_it_used(tmp_path, capsys):
    csv = tmp_path / "s.csv"
    csv.write_text("x\n1\n2\n")
    spec = tmp_path / "s.stl"
    spec.write_text("signal x\nspec main := x >= 0\n")
    assert "dt 1 (the default)" in cli(capsys, "eval", spec, "--signal", csv)[1]
    assert "dt 0.25 (--dt)" in cli(capsys, "eval", spec, "--signal", csv, "--dt", 0.25)[1]


def test_nan_robustness_is_an_error_without_numpy_warnings(tmp_path):
    spec = tmp_path / "n.stl"
    spec.write_text("signal x\nspec main := always sqrt(x) >= 0\n")
    csv = tmp_path / "n.csv"
    csv.write_text("x\n1\n-1\n")
    for extra in ([], ["--json"], ["--trace"]):
        proc = stlc_cmd("eval", spec, "--signal", csv, *extra, text=True)
        assert proc.returncode == 1 and proc.stdout == ""
        assert "predicate 'sqrt(x) >= 0' of spec 'main' is not a number at sample 1 (x = -1)" \
            in proc.stderr
        assert "RuntimeWarning" not in proc.stderr and "Traceback" not in proc.stderr


def test_nan_inside_a_window_is_not_dropped():
    """scipy's window min would skip a NaN; the monitor refuses it wherever it is."""
    phi = stlc.parse("signal x\nspec main := always[0, 3] ln(x) >= -10").formula()
    with pytest.raises(DataError, match="not a number at sample 2"):
        phi.robustness({"x": [1.0, 1.0, -1.0, 1.0]})
    phi = stlc.parse("signal x\nspec main := x - x >= 0").formula()
    with pytest.raises(DataError, match=r"sample 0 \(x = inf\)"):
        phi.robustness({"x": [math.inf]})


def test_csv_with_a_column_twice_is_refused(tmp_path, capsys):
    csv = tmp_path / "d.csv"
    csv.write_text("t,x,y,x\n0,1,1,9\n")
    code, _, err = cli(capsys, "eval", EXAMPLE, "--signal", csv)
    assert code == 1 and "the header names column(s) 'x' more than once" in err


def test_bound_for_a_signal_the_spec_lacks_is_refused(capsys):
    params = ["--param", "K=5", "--param", "goal=7,8,8,9", "--param", "obstacle=3,5,4,6"]
    code, _, err = cli(capsys, "compile", BENCH / "reach_avoid.stl", "--bound", "zz=0:1", *params)
    assert code == 1 and "'zz' is not a signal of the spec (signals: px, py)" in err
    code, _, err = cli(capsys, "compile", BENCH / "reach_avoid.stl", "--bound", "px=2:1", *params)
    assert code == 1 and "needs LO <= HI" in err


def test_dt_disagreeing_with_the_time_column_is_refused(capsys):
    code, _, err = cli(capsys, "eval", EXAMPLE, "--signal", CSV, "--dt", 0.25)
    assert code == 1 and "--dt 0.25 disagrees with column 't'" in err and "(step 0.5)" in err
    # the same dt is fine
    assert cli(capsys, "eval", EXAMPLE, "--signal", CSV, "--dt", 0.5)[0] == 0


@pytest.mark.parametrize("value", ["[1,2", "1,,2", "1,2,", "[1,2]]", "[[1]]"])
def test_malformed_param_lists_are_refused(value, capsys):
    code, _, err = cli(capsys, "eval", EXAMPLE, "--signal", CSV, "--param", f"goal={value}")
    assert code == 1 and "is not a number or a list of numbers" in err


def test_param_lists_that_are_fine():
    """(Not a regression: the forms that worked before still do.)"""
    from stlc.commands.options import parse_params

    assert parse_params(["g=[1, 2]", "h=3,4", "e=[]", "k=2"]) == {
        "g": [1.0, 2.0], "h": [3.0, 4.0], "e": [], "k": 2.0}


def test_empty_push_is_refused(capsys):
    code, _, err = cli(capsys, "plan", "--loco", "--push", "")
    assert code == 1 and "--push expects F@DEG:PHASE" in err


def test_one_entry_bounds_are_not_broadcast(tmp_path):
    with pytest.raises(DataError, match=r"\[bounds.u\] must have 2 entries, got 1"):
        load_scenario(tiny(tmp_path, u="[[-1], [1]]"))
    # a bare number is one bound for every input
    assert load_scenario(tiny(tmp_path, u="[-1, 1]")).system.u_bounds[1].tolist() == [1, 1]


def test_complex_and_text_signals_are_refused():
    phi = stlc.parse("signal x\nspec main := always x >= 0").formula()
    with pytest.raises(DataError, match="complex numbers"):
        phi.robustness({"x": np.array([1 + 2j, 1])})
    with pytest.raises(DataError, match="not numbers"):
        phi.robustness({"x": ["a", "b"]})
    with pytest.raises(DataError, match="complex numbers"):
        phi.robustness(np.array([[1j], [2]]))


def test_loco_refuses_the_scenario_options(capsys):
    for flags in (["--horizon", 5], ["--rho-min", 0.1], ["--option", "k=3"],
                  ["--solver", "SCIP"], ["--time-limit", 1]):  # fmt: skip
        code, _, err = cli(capsys, "plan", "--loco", *flags)
        assert code == 1 and f"{flags[0]}: not used by --loco" in err


def test_collision_train_zero_epochs_or_batch_are_usage_errors(tmp_path):
    for flag in ("--epochs", "--batch"):
        proc = stlc_cmd("collision", "train", tmp_path / "d.npz", "--out", tmp_path / "w.npz",
                        flag, "0", text=True)  # fmt: skip
        assert proc.returncode == 2 and "must be a whole number >= 1, got 0" in proc.stderr


def test_plan_says_whether_the_plan_satisfies_the_spec(tmp_path, capsys):
    # goal 100 is out of reach in 3 steps of |u| <= 1: the best plan ends at x = 3, rho = -97
    code, out, err = cli(capsys, "plan", tiny(tmp_path, goal="100"), "--out", tmp_path / "o")
    assert code == 1 and "optimal, spec violated" in out and "rho_check -97 (monitor)" in out
    assert "the plan found violates the spec (rho_check -97 < 0)" in err
    assert json.loads((tmp_path / "o" / "plan.json").read_text())["satisfied"] is False
    # goal 1: reached at t = 1, and x can go on to 3: rho = 3 - 1 = 2
    code, out, err = cli(capsys, "plan", tiny(tmp_path, goal="1"), "--json")
    report = json.loads(out)
    assert code == 0 and report["satisfied"] is True and report["rho_check"] == pytest.approx(2)


# --------------------------------------------------------------- lost or corrupted data
def test_unusable_out_folder_fails_before_the_solve(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("")
    start = time.perf_counter()
    code, _, err = cli(capsys, "plan", BENCH / "reach_avoid.toml", "--out", afile)
    assert code == 1 and "exists and is not a folder" in err
    assert time.perf_counter() - start < 5  # the 20-step MIP (seconds) never started
    code, _, err = cli(capsys, "plan", "--loco", "--out", afile / "sub")
    assert code == 1 and "cannot create the folder" in err
    code, _, err = cli(capsys, "collision", "heatmap", "--out", afile / "h.png")
    assert code == 1 and f"--out {afile}: exists and is not a folder" in err
    code, _, err = cli(capsys, "collision", "heatmap", "--out", tmp_path)
    assert code == 1 and "is a folder, expected a file name" in err
    code, _, err = cli(capsys, "plan", BENCH / "reach_avoid.toml", "--out", "")
    assert code == 1 and "the folder name is empty" in err


def test_collision_generate_does_not_overwrite_without_force(tmp_path, capsys):
    data = tmp_path / "d.npz"
    data.write_bytes(b"precious")
    code, _, err = cli(capsys, "collision", "generate", "--n", 5, "--out", data)
    assert code == 1 and "exists; pass --force to overwrite it" in err
    assert data.read_bytes() == b"precious"


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def _interrupt(argv: list, cpu: float) -> tuple[int, float, str]:
    """Ctrl-C once the command has used ``cpu`` seconds of CPU (a clock that does not run
    while a loaded machine keeps it waiting); the exit status, how long it took and stderr."""
    proc = subprocess.Popen([sys.executable, "-m", "stlc", *map(str, argv)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)  # fmt: skip
    deadline = time.monotonic() + 300
    while _cpu_seconds(proc.pid) < cpu and time.monotonic() < deadline:
        time.sleep(0.1)
    start = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, time.perf_counter() - start, err


@pytest.mark.parametrize("solver", ["HIGHS", "SCIP"])
def test_ctrl_c_during_a_mip_solve_exits_at_once(solver):
    # reach_avoid at horizon 80: minutes in either solver after the imports (~2 s) and a build
    # of 0.2 s, so at 6 s of CPU the solver is running (at horizon 50 the satisfy-first SCIP
    # solve sometimes ended first)
    argv = ["plan", BENCH / "reach_avoid.toml", "--horizon", 80, "--solver", solver]
    code, waited, err = _interrupt(argv, 6)
    assert code == 130 and waited < 2, err
    line = err.strip()
    assert "\n" not in line and line.startswith("stlc: interrupted during planning (mip) after")
    assert float(re.search(r"after ([\d.]+) s", line).group(1)) > 1  # inside the solve


@pytest.mark.slow
def test_ctrl_c_during_an_ipopt_solve_exits_at_once():
    # horizon 150: imports and ~9 s to build, then ~50 s of CPU in IPOPT (at horizon 100 the
    # whole command took 9.5 s of CPU on one run: the solve had ended before the signal)
    code, waited, err = _interrupt(["plan", BENCH / "reach_avoid.toml", "--horizon", 150,
                                    "--backend", "smooth"], 20)  # fmt: skip
    assert code == 130 and waited < 2, err
    line = err.strip()
    assert line.startswith("stlc: interrupted during planning (smooth) after")
    assert float(re.search(r"after ([\d.]+) s", line).group(1)) > 10  # past the build


def test_the_spinner_shows_elapsed_time_on_a_terminal(monkeypatch, capsys):
    from stlc.commands import solving

    class Tty:
        text = ""

        def isatty(self):
            return True

        def write(self, s):
            Tty.text += s

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stderr", Tty())
    monkeypatch.setattr(solving, "SPINNER_AFTER", 0.1)
    assert solving.interruptible(lambda: time.sleep(0.5) or 7, "planning (mip)") == 7
    assert "\rplanning (mip) ... 0 s" in Tty.text and Tty.text.endswith("\r\033[K")
    with pytest.raises(DataError, match="boom"):  # the worker's error reaches the caller
        solving.interruptible(lambda: (_ for _ in ()).throw(DataError("boom")), "x")


# ------------------------------------------------------------------------- tracebacks
def test_huge_window_compiled_is_refused_before_building(tmp_path, capsys):
    spec = tmp_path / "h.stl"
    spec.write_text("signal x\nspec main := always[0, 1e12] x >= 0\n")
    code, _, err = cli(capsys, "compile", spec)
    assert code == 1 and "over 1e+12 samples (2 formula nodes) is too large to build" in err
    sc = tiny(tmp_path)
    with pytest.raises(DataError, match="too large to build"):
        load_scenario(sc).plan("mip", horizon=10**9)


def test_scenario_not_utf8(tmp_path):
    path = tiny(tmp_path)
    path.write_bytes(path.read_bytes().replace(b"tiny", b"t\xe9ny", 1))
    with pytest.raises(DataError, match="not UTF-8 text"):
        load_scenario(path)


@pytest.mark.parametrize("cost, message", [
    ("{ weight = -5 }", r"\[plan.cost.weight\] must be >= 0, got -5"),
    ("{ state_weight = -1 }", r"\[plan.cost.state_weight\] must be >= 0"),
    ("{ weight = nan }", r"\[plan.cost.weight\] must be a number"),
    ("{ weight = inf }", r"\[plan.cost.weight\] must be finite"),
])  # fmt: skip
def test_negative_or_odd_cost_weights(tmp_path, cost, message):
    path = tiny(tmp_path)
    path.write_text(path.read_text().replace("horizon = 3", f"horizon = 3\ncost = {cost}"))
    with pytest.raises(DataError, match=message):
        load_scenario(path)


@pytest.mark.parametrize("argv, message", [
    (["generate", "--n", "5", "--out", "d.npz", "--jobs", "-1"], "argument --jobs: must be a whole number >= 1"),
    (["generate", "--n", "5", "--out", "d.npz", "--seed", "-1"], "argument --seed: must be a whole number >= 0"),
    (["train", "d.npz", "--out", "w.npz", "--epochs", "-1"], "argument --epochs: must be a whole number >= 1"),
    (["train", "d.npz", "--out", "w.npz", "--lr", "-1"], "argument --lr: must be a number > 0"),
    (["train", "d.npz", "--out", "w.npz", "--lr", "nan"], "argument --lr: must be a finite number"),
    (["heatmap", "--out", "h.png", "--grid", "0"], "argument --grid: must be a whole number >= 2"),
    (["heatmap", "--out", "h.png", "--grid", "1"], "argument --grid: must be a whole number >= 2"),
    (["heatmap", "--out", "h.png", "--grid", "100000"], "argument --grid: must be at most 1001"),
])  # fmt: skip
def test_collision_number_options_are_usage_errors(argv, message, tmp_path):
    proc = stlc_cmd("collision", *argv, text=True)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr


def test_output_into_a_closed_pipe_is_quiet(tmp_path):
    csv = tmp_path / "long.csv"
    csv.write_text("x\n" + "1\n" * 200_000)
    spec = tmp_path / "s.stl"
    spec.write_text("signal x\nspec main := x >= 0\n")
    cmd = [sys.executable, "-m", "stlc", "eval", str(spec), "--signal", str(csv), "--trace"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    assert proc.stdout.readline() == b"t,robustness\n"
    proc.stdout.close()  # what `| head -1` does
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1 and "Traceback" not in err and "BrokenPipe" not in err


def test_api_bad_inputs_are_data_errors(tmp_path):
    phi = stlc.parse("signal x\nspec main := always[0, 1] x >= 0").formula()
    with pytest.raises(DataError, match=r"t is a sample index \(a whole number\), got 1.5"):
        phi.robustness({"x": [1.0, 2.0, 3.0]}, t=1.5)
    with pytest.raises(DataError, match="not a rectangular array"):
        phi.robustness({"x": [[1.0, 2.0], [3.0]]})
    with pytest.raises(DataError, match="dt must be a positive number"):
        phi.horizon(float("nan"))
    with pytest.raises(DataError, match="dt must be a positive number"):
        phi.robustness({"x": [1.0, 2.0]}, dt="fast")
    sc = load_scenario(tiny(tmp_path))
    with pytest.raises(DataError, match="horizon must be a whole number"):
        sc.plan("mip", horizon=float("nan"))


@pytest.mark.parametrize("matrix, message", [
    ("A = [[inf, 0], [0, 1]]", r"\[system.A\] must hold finite numbers, got inf at \[0, 0\]"),
    ("A = [[nan, 0], [0, 1]]", r"\[system.A\] must hold finite numbers, got nan at \[0, 0\]"),
    ("A = [[1, 0], [0]]", r"\[system.A\] must be a matrix of numbers \(a list of rows\) with rows of equal length"),
    ("A = [[1, 0], [0, \"1\"]]", r"\[system.A\] must be a matrix of numbers"),
])  # fmt: skip
def test_matrices_with_inf_nan_or_ragged_rows(tmp_path, matrix, message):
    path = tiny(tmp_path)
    path.write_text(path.read_text().replace("A = [[1, 0], [0, 1]]", matrix))
    with pytest.raises(DataError, match=message):
        load_scenario(path)


# ------------------------------------------------------------------- unclear messages
def test_reserved_word_as_a_signal_name():
    with pytest.raises(SpecError) as err:
        stlc.parse("signal always")
    assert err.value.message == "'always' is a reserved word; it cannot be used as a name"
    assert (err.value.line, err.value.col) == (1, 8)


def test_flat_sum_of_250_terms_is_not_nesting():
    names = [f"x{i}" for i in range(250)]
    phi = stlc.parse(f"signal {', '.join(names)}\nspec main := {' + '.join(names)} >= 0").formula()
    values = {n: np.array([float(i), -1.0]) for i, n in enumerate(names)}
    # sum of 0..249 = 31125; sum of -1 250 times = -250
    assert phi.robustness_trace(values).tolist() == [31125.0, -250.0]
    assert stlc.parse(str(phi)).formula() == phi  # prints and reads back the same tree
    # a mixed chain keeps its signs: x0 - x1 + x2 - x3 ... = -125 at the first sample
    text = names[0] + "".join(f" {'-+'[i % 2]} {n}" for i, n in enumerate(names[1:]))
    phi = stlc.parse(f"signal {', '.join(names)}\nspec main := {text} >= 0").formula()
    assert phi.robustness(values) == -125.0
    # real nesting is still refused
    deep = "abs(" * 250 + "x0" + ")" * 250
    with pytest.raises(SpecError, match="nested more than 200 levels deep"):
        stlc.parse(f"signal x0\nspec main := {deep} >= 0").formula()


def test_text_param_is_blamed_on_the_param(tmp_path):
    path = tiny(tmp_path, goal='"abc"')
    with pytest.raises(DataError, match=r"\[spec.params.goal\] must be a list of numbers"):
        load_scenario(path)


# ----------------------------------------------------------------------------- usability
def test_trace_is_data_on_stdout_and_the_summary_on_stderr(tmp_path):
    proc = stlc_cmd("eval", EXAMPLE, "--signal", CSV, "--trace", text=True)
    lines = proc.stdout.splitlines()
    assert lines[0] == "t,robustness" and len(lines) == 51
    assert proc.stderr.startswith("spec main: robustness 1 at t = 0 (satisfied)")


def test_no_negative_zero_in_outputs(tmp_path, capsys):
    spec = tmp_path / "z.stl"
    spec.write_text("signal x\nspec main := -x >= 0\n")
    csv = tmp_path / "z.csv"
    csv.write_text("x\n0\n")
    # the outputs name the files, and pytest's temporary folders are named pytest-0, ...
    unnamed = lambda out: out.replace(str(spec), "").replace(str(csv), "")  # noqa: E731
    _, out, _ = cli(capsys, "eval", spec, "--signal", csv)
    assert "robustness 0 at" in out and "-0" not in unnamed(out)
    _, out, _ = cli(capsys, "eval", spec, "--signal", csv, "--json", "--trace")
    assert "-0" not in unnamed(out)
    _, out, _ = cli(capsys, "eval", spec, "--signal", csv, "--trace")
    assert out.splitlines()[1] == "0,0"


def test_json_writes_infinities_as_null_and_says_which(tmp_path, capsys):
    spec = tmp_path / "i.stl"
    spec.write_text("signal x\nspec main := eventually[1, 1] x >= 0\n")
    csv = tmp_path / "i.csv"
    csv.write_text("x\n1\n2\n")
    _, out, _ = cli(capsys, "eval", spec, "--signal", csv, "--trace", "--json")
    report = json.loads(out)  # strict JSON: no Infinity, no "inf" strings
    # rho(0) = x(1) = 2; at t = 1 the window [2, 2] is empty: -inf
    assert report["robustness"] == 2.0 and report["trace"] == [2.0, None]
    assert report["infinite"] == {"trace[1]": "-inf"}


def test_horizons_are_in_time_units_and_named(tmp_path, capsys):
    spec = tmp_path / "h.stl"
    spec.write_text("signal x\nspec main := always[0, 500 ms] x >= 0\n")
    code, out, _ = cli(capsys, "check", spec)  # dt 1 would not divide 0.5: check still works
    assert code == 0 and "main  horizon 0.5" in out
    csv = tmp_path / "h.csv"
    csv.write_text("t,x\n0,1\n0.25,1\n0.5,1\n")
    report = json.loads(cli(capsys, "eval", spec, "--signal", csv, "--json")[1])
    assert report["horizon_time"] == 0.5 and report["horizon_samples"] == 2


def test_inline_formula_and_standard_input(tmp_path, capsys):
    code, out, _ = cli(capsys, "eval", "--formula", "always[0,5](x >= 1)", "--signal", CSV)
    # x rises from 1 over the first 5 s (samples 0..10 at dt 0.5): min(x) - 1 = 0
    assert code == 0 and "robustness 0 at t = 0 (satisfied)" in out
    proc = stlc_cmd("eval", "-", "--signal", CSV, input=EXAMPLE.read_bytes())
    assert proc.returncode == 0 and b"robustness 1 at t = 0 (satisfied)" in proc.stdout
    proc = stlc_cmd("eval", EXAMPLE, "--signal", "-", input=CSV.read_bytes())
    assert proc.returncode == 0 and b"robustness 1 at t = 0 (satisfied)" in proc.stdout
    proc = stlc_cmd("check", "-", input=EXAMPLE.read_bytes())
    assert proc.returncode == 0 and b"<stdin>: ok" not in proc.stdout and b"main  horizon 20" \
        in proc.stdout
    code, _, err = cli(capsys, "eval", "--formula", "always (z >= 1)", "--signal", CSV)
    assert code == 1 and "unknown name 'z'" in err
    code, _, err = cli(capsys, "eval", EXAMPLE, "--formula", "x >= 1", "--signal", CSV)
    assert code == 1 and "not both" in err


def test_version():
    proc = stlc_cmd("--version", text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == f"stlc {stlc.__version__}"


def test_loco_episode_writes_its_log_and_summary(tmp_path, capsys):
    code, out, _ = cli(capsys, "plan", "--loco", "--backend", "alip", "--push", "160@270:0",
                       "--out", tmp_path)  # fmt: skip
    assert code == 0 and "wrote" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["recovered"] is True and summary["csv"].endswith("episode.csv")
    table = np.loadtxt(tmp_path / "episode.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "episode.csv").read_text().splitlines()[0].split(",")
    col = {h: i for i, h in enumerate(header)}
    # the world CoM is the stance foot plus the ROM's CoM offset: com - foot has |xy| < reach
    assert table.shape[1] == 15 and np.all(np.diff(table[:, col["t"]]) >= 0)
    assert set(np.unique(table[:, col["stance"]])) == {-1.0, 1.0}
    offset = table[:, [col["com_x"], col["com_y"]]] - table[:, [col["foot_x"], col["foot_y"]]]
    assert np.max(np.hypot(*offset.T)) < 0.5


@pytest.mark.slow
def test_readme_stepping_stones_command_reports_the_stones(tmp_path, capsys):
    code, out, _ = cli(capsys, "plan", "--loco", "--stones", 0, "--out", tmp_path)
    assert code == 0
    assert out.startswith("smooth-mpc: stepping stones (seed 0) -> every foothold on a stone")
    assert (tmp_path / "stones.png").exists() and (tmp_path / "episode.csv").exists()


def test_tests_skip_without_the_model_unless_required(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "STLC_REQUIRE_MODEL"}  # .ci/run sets it
    env["MENAGERIE_ROOT"] = str(tmp_path)  # no agility_cassie/ there
    test = "tests/test_cassie.py::test_facts_from_the_model"
    args = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0", test]
    proc = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, env=env)
    assert proc.returncode == 0 and "1 skipped" in proc.stdout, proc.stdout
    proc = subprocess.run(args, cwd=ROOT, capture_output=True, text=True,
                          env={**env, "STLC_REQUIRE_MODEL": "1"})  # fmt: skip
    assert proc.returncode == 1 and "1 error" in proc.stdout, proc.stdout


def test_a_script_entry_turns_bad_input_into_a_message_and_an_exit_code(capsys):
    """`run_script` (the bench scripts' entry): main's return code is the exit code, a
    StlcError a one-line message and code 1 (no traceback), an interrupt code 130."""
    from stlc.commands.options import run_script
    from stlc.errors import DataError

    def bad() -> int:
        raise DataError("the CSV has no column 'x'")

    def interrupted() -> int:
        raise KeyboardInterrupt

    for entry, code in ((lambda: 3, 3), (lambda: None, 0), (bad, 1), (interrupted, 130)):
        with pytest.raises(SystemExit) as exit_:
            run_script(entry)
        assert exit_.value.code == code
    err = capsys.readouterr().err
    assert "error: the CSV has no column 'x'\n" in err and "interrupted\n" in err
    assert "Traceback" not in err
