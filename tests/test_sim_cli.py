"""``stlc sim``: an episode's files, the exit status, bad input as one-line errors."""

import csv
import json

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
    assert main(["sim", "--sweep", "--out", str(tmp_path)]) == 1
    assert "needs forward walking" in capsys.readouterr().err
    assert main(["sim", "--controller", "mpc", "--out", str(tmp_path)]) == 1
    assert "unknown controller 'mpc'" in capsys.readouterr().err
