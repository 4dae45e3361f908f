"""Push sweeps: the grid, the resumable CSV (read by the ROM loop's summaries), the table."""

import csv

from stlc.loco.push import PushGrid
from stlc.loco.romsim import max_recovered
from stlc.sim import sweep
from stlc.sim.episode import EpisodeConfig, EpisodeResult, Outcome


def _fake_batch(calls):
    def run_batch(configs, workers=1, progress=True):
        calls.extend(configs)
        out = []
        for c in configs:  # "recovered" below 200 N, except a failure at 160 N / 90 deg
            ok = c.push.force < 200 and not (c.push.force == 160 and c.push.direction == 90)
            kind = "recovered" if ok else "fall"
            out.append(EpisodeResult(c, Outcome(kind, kind, 1.0), sim_time=1.0, wall_time=1.0))
        return out

    return run_batch


def test_sweep_rows_resume_and_summaries(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(sweep, "run_batch", _fake_batch(calls))
    pushes = PushGrid(forces=(80.0, 120.0, 160.0, 200.0), directions=(0.0, 90.0), phases=(0.5,))
    configs = sweep.grid(EpisodeConfig(speed=0.3), pushes)
    assert len(configs) == 8 and all(c.stop_when_decided for c in configs)
    path = str(tmp_path / "sweep.csv")
    rows = sweep.run_sweep(configs[:5], path, progress=False)
    assert len(rows) == 5 and len(calls) == 5
    rows = sweep.run_sweep(configs, path, progress=False)  # resumes: only the 3 missing run
    assert len(rows) == 8 and len(calls) == 8
    with open(path) as f:
        assert tuple(next(csv.reader(f))) == sweep.FIELDS
    assert {r["planner"] for r in rows} == {"mujoco-alip"}
    # largest force with every smaller one recovered: 160 forward, 120 toward the left
    assert max_recovered(rows) == {(0.5, 0.0): 160.0, (0.5, 90.0): 120.0}
    assert sweep.table(rows).splitlines() == ["phase     0    90", "  0.5   160   120"]
