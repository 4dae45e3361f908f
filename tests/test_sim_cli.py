"""``stlc sim``: an episode's files, the exit status, bad input as one-line errors."""

import csv
import json

import pytest

from stlc.cli import main
from stlc.sim.episode import LOG_COLUMNS


def test_sim_writes_log_plots_and_summary(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["sim", "--duration", "1", "--speed", "0.3", "--snapshots", "0",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    printed = capsys.readouterr().out
    assert "alip: walked" in printed and "real-time factor" in printed
    for name in ("log.csv", "steps.csv", "summary.json", "top.png", "height.png", "phase.png"):
        assert (out / name).stat().st_size > 0, name
    with open(out / "log.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == LOG_COLUMNS and len(rows) == 200  # 1 s at 200 Hz
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "ok" and summary["config"]["speed"] == 0.3
    assert abs(summary["distance_m"] - float(rows[-1]["com_x"]) + float(rows[0]["com_x"])) < 1e-4


def test_bad_input_is_one_line_and_status_1(tmp_path, capsys):
    assert main(["sim", "--push", "100@270", "--out", str(tmp_path)]) == 1
    assert "expected F@DEG:PHASE" in capsys.readouterr().err
    assert main(["sim", "--sweep", "--latency", "0", "--out", str(tmp_path)]) == 1
    assert "needs forward walking" in capsys.readouterr().err
    assert main(["sim", "--controller", "mpc", "--out", str(tmp_path)]) == 1
    assert "unknown controller 'mpc'" in capsys.readouterr().err


def test_sweep_options_are_usage_errors(tmp_path, capsys):
    for argv in (["--sweep", "--speed", "0.3", "--workers", "0"],
                 ["--sweep", "--speed", "0.3", "--forces", ""],
                 ["--sweep", "--speed", "0.3", "--phases", "0.5,x"],
                 ["--sweep", "--speed", "0.3", "--latency", "soon"]):
        try:
            main(["sim", *argv, "--out", str(tmp_path)])
        except SystemExit as stop:
            assert stop.code == 2, argv
        else:
            raise AssertionError(f"{argv} was accepted")
        assert "error: argument" in capsys.readouterr().err
    assert main(["sim", "--sweep", "--speed", "0.3", "--out", str(tmp_path)]) == 2
    assert "--sweep needs --latency SECONDS" in capsys.readouterr().err
    for flag in (["--forces", "80"], ["--workers", "2"], ["--dask"], ["--walk-in"],
                 ["--random", "4"]):
        assert main(["sim", *flag, "--out", str(tmp_path)]) == 2
        assert f"{flag[0]} only apply to --sweep" in capsys.readouterr().err
    sweep = ["sim", "--sweep", "--speed", "0.3", "--latency", "0", "--out", str(tmp_path)]
    assert main([*sweep, "--random", "4", "--phases", "0.5"]) == 2
    assert "--random replaces the grid" in capsys.readouterr().err
    assert main([*sweep, "--seed", "3"]) == 2
    assert "--seed is the seed of --random" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # nothing ran


def test_report_of_a_results_table(tmp_path, capsys):
    from pathlib import Path

    table = Path(__file__).resolve().parents[1] / "docs/figures/rom_push_mpc.csv"
    assert main(["report", str(table), "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "| smooth-mpc | 432 | 301 | 1.70 |" in printed
    assert (tmp_path / "report.png").stat().st_size > 30_000
    assert (tmp_path / "report.md").read_text() in printed
    assert main(["report", str(tmp_path / "nowhere")]) == 1
    assert "no such results table" in capsys.readouterr().err


def test_a_bad_out_directory_is_an_error_before_any_work(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for out, message in ((str(afile), "not a folder"), ("", "folder name is empty"),
                         (str(afile / "sub"), "--out")):
        assert main(["sim", "--duration", "1", "--out", out]) == 1
        assert message in capsys.readouterr().err


def test_more_bad_input(tmp_path, capsys):
    try:
        main(["sim", "--snapshots", "-1", "--out", str(tmp_path)])
    except SystemExit as stop:
        assert stop.code == 2 and "whole number >= 0" in capsys.readouterr().err
    else:
        raise AssertionError("--snapshots -1 was accepted")
    assert main(["sim", "--push", "", "--out", str(tmp_path)]) == 2
    assert "got an empty string" in capsys.readouterr().err
    assert main(["sim", "--sweep", "--video", "x.mp4", "--out", str(tmp_path)]) == 2
    assert "--video: one episode only" in capsys.readouterr().err
    assert main(["sim", "--stone-layout", "lattice", "--out", str(tmp_path)]) == 2
    assert "--stone-layout is the layout of --stones" in capsys.readouterr().err
    # an episode that cannot start (no initial pose for 5 m/s) is a verdict with its files
    out = tmp_path / "fast"
    assert main(["sim", "--speed", "-5", "--duration", "0.1", "--out", str(out)]) == 1
    assert "alip: ik: initial pose" in capsys.readouterr().out
    assert (out / "log.csv").read_text().strip() == ",".join(LOG_COLUMNS)


def test_a_planner_episode_reports_its_planning(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["sim", "--controller", "rom-alip", "--duration", "0.5", "--speed", "0.3",
                 "--latency", "0.01", "--snapshots", "0", "--out", str(out)]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    planning = json.loads((out / "summary.json").read_text())["planning"]
    # a re-plan every 10 ms (the latency) over 0.5 s, but none in the last 40 ms of each step
    assert 30 <= planning["plans"] <= 51 and planning["solve_median"] == 0.01
    assert f"planning: {planning['plans']:.0f} plans, CPU per solve median " in printed
    assert "latency median 10.0 ms" in printed and ", 0 fallbacks" in printed
    assert 0 < planning["cpu_median"] < 0.05 and planning["fallbacks"] == 0


def test_a_pushed_episode_stops_at_its_verdict_unless_full(tmp_path, capsys):
    argv = ["sim", "--speed", "0.3", "--push", "80@270:0.5", "--push-after", "1",
            "--duration", "6", "--latency", "0.0005", "--snapshots", "0"]  # fmt: skip
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    stopped = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert stopped["outcome"] == "recovered" and stopped["sim_time_s"] < 4.0
    assert main([*argv, "--full", "--out", str(tmp_path / "b")]) == 0
    full = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert full["outcome"] == "recovered" and full["sim_time_s"] == pytest.approx(6.0)


def test_report_of_several_tables_overlays_their_controllers(tmp_path, capsys):
    from pathlib import Path

    sim = Path(__file__).resolve().parents[1] / "docs/figures/sim"
    folders = [str(sim / name) for name in ("grid_alip", "grid_smooth", "grid_mip")]
    assert main(["report", *folders, "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    for row in ("| alip | 432 | 77 |", "| rom-smooth-mpc | 432 | 44 |", "| rom-mip-mpc | 432 | 1 |"):
        assert row in printed
    assert main(["report", folders[0], str(tmp_path / "nowhere")]) == 1
    assert "nowhere: no such results table" in capsys.readouterr().err
