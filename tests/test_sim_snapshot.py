"""Snapshot starts (stlc.sim.snapshot): a pushed episode started from the snapshot of its walk is
the walked-in episode, bit for bit; the capture covers the planners' memory; the cache key.

Acceptance 1 of the episode-engine issue (3 pushes x alip and the smooth STL-MPC) is the slow
test; the CI version runs ALIP with a short walk."""

import dataclasses
import pickle

import numpy as np
import pytest

from stlc.errors import DataError
from stlc.loco.mpc import StlMpc
from stlc.loco.push import Push
from stlc.loco.rom import GaitParams, NominalGait, Stance
from stlc.sim import snapshot as snap
from stlc.sim.episode import EpisodeConfig, run_episode, walk_to_push
from stlc.sweep import mujoco as sim_sweep
from stlc.sweep.runner import run_sweep
from stlc.sweep.table import TIMING


def _same_episode(a, b):
    """Two results are the same episode: outcome, steps, every log column and qpos equal
    bitwise (the solve count too; solve times are wall-clock)."""
    assert a.outcome == b.outcome
    assert a.push_step == b.push_step and a.push_time == b.push_time
    assert a.sim_time == b.sim_time
    assert a.planning.solve_times == b.planning.solve_times and a.planning.ages == b.planning.ages
    assert a.log.keys() == b.log.keys()
    for k in a.log:
        np.testing.assert_array_equal(a.log[k], b.log[k], err_msg=k)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert len(a.steps) == len(b.steps)
    for s, t in zip(a.steps, b.steps, strict=True):
        assert (s.stance, s.t_start, s.t_end, s.rho) == (t.stance, t.t_start, t.t_end, t.rho)
        np.testing.assert_array_equal(s.foothold, t.foothold)


def _config(controller, push, push_after, latency=0.0):
    return EpisodeConfig(controller=controller, speed=0.3, push=push, push_after=push_after,
                         duration=push_after + 3.0, stop_when_decided=True, latency=latency)


def test_an_alip_episode_from_its_snapshot_is_the_walked_in_one(tmp_path):
    """Two pushes (one recovered, one not) through the sweep runner from a snapshot (walked for
    the first), and the same episodes walked in."""
    pushes = [Push(240.0, 90.0, 0.0), Push(100.0, 270.0, 0.5)]
    base = _config("alip", None, 0.8)
    specs = sim_sweep.specs(base, pushes)
    summary = run_sweep(specs, tmp_path / "sweep.csv", progress=False)
    assert [r["snapshot"] for r in summary.rows] == ["1", "1"]
    cached = list((tmp_path / "snapshots").glob("*.pkl"))
    assert len(cached) == 1
    start = snap.load(cached[0], snap.snapshot_key(sim_sweep.config(specs[0])))
    assert start is not None and start.tick > 0
    kinds = []
    for spec, row in zip(specs, summary.rows, strict=True):
        cfg = sim_sweep.config(spec)
        walked = run_episode(cfg)
        _same_episode(walked, run_episode(cfg, snapshot=start))
        expected = sim_sweep.result_columns(walked)
        for col in ("recovered", "outcome", "reason", "steps", "n_solves"):
            assert row[col] == str(expected[col]), col
        assert float(row["t_end"]) == pytest.approx(expected["t_end"], abs=1e-4)
        kinds.append(walked.outcome.kind)
    assert kinds[1] == "recovered" and kinds[0] != "recovered"
    assert summary.rows[1]["reason"] == "recovered from 100@270:0.5"  # its own push
    # a snapshot of other settings is refused, not silently used
    other = dataclasses.replace(sim_sweep.config(specs[0]), plan_every=20)
    with pytest.raises(DataError, match="other settings"):
        run_episode(other, snapshot=start)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["alip", "rom-smooth-mpc"])
def test_acceptance_snapshot_equivalence(controller):
    """Three pushes per controller (the paper's phases, directions across the circle)."""
    pushes = [Push(100.0, 270.0, 0.5), Push(200.0, 0.0, 0.0), Push(160.0, 90.0, 0.75)]
    latency = 0.0 if controller == "alip" else 0.012  # a fixed figure: a reproducible episode
    start = walk_to_push(_config(controller, pushes[0], 1.6, latency))
    for push in pushes:
        cfg = _config(controller, push, 1.6, latency)
        _same_episode(run_episode(cfg), run_episode(cfg, snapshot=start))


def test_the_stl_mpc_memory_is_captured():
    """The STL-MPC (its previous plan and every built NLP's IPOPT multipliers) restored into a
    fresh planner plans exactly what the original plans next; with a collision function (one
    every plan meets) its collision checks per stance pattern are rebuilt too."""
    gait = GaitParams()
    nominal = NominalGait.of(gait)

    def clear(x):
        return 1.0 + x[8] ** 2

    first = StlMpc(backend="smooth", gait=gait, collision=clear)
    x = nominal.state(Stance.LEFT, 0.0)
    for k in range(3):  # a few re-plans of one step: warm starts and multipliers
        first.solve(x + 0.01 * k, Stance.LEFT, 0.016 * k)
    state = snap.capture(first)
    assert "_prev" in state and "_backends" in state and state["_collision_checks"]
    # the specs (Formulas, which keep the monitor's compiled predicates) are resources, and
    # the state pickles (the snapshot cache)
    assert first.formulas and "formulas" not in state
    # nor the NLPs (CasADi functions, in a dict by kind): the backends rebuild them
    assert all("_nlps" not in b for b in state["_backends"].values())
    pickle.loads(pickle.dumps(state))
    second = StlMpc(backend="smooth", gait=gait, collision=clear)
    assert second._backends == {} and second._collision_checks == {}
    snap.restore(second, state)
    for key, problem in first._backends.items():
        np.testing.assert_array_equal(problem._lam[0], second._backends[key]._lam[0])
    a = first.solve(x + 0.03, Stance.LEFT, 0.048)
    b = second.solve(x + 0.03, Stance.LEFT, 0.048)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.T, b.T)
    assert a.message == b.message  # the same IPOPT iterations, from the same start
    # the enum members a planner holds are values, never restored into
    assert Stance.LEFT.sign == 1 and Stance.RIGHT.sign == -1


def test_the_mip_mpc_memory_is_captured_and_its_program_rebuilt():
    """The MIP STL-MPC's programs (cvxpy problems, which do not survive a deep copy) are left
    out of the capture; a fresh planner restored from the pickled state rebuilds them from the
    same data and plans exactly what the original plans next."""
    gait = GaitParams()
    x = NominalGait.of(gait).state(Stance.LEFT, 0.0)
    first = StlMpc(backend="mip", gait=gait)
    for k in range(2):
        first.solve(x + 0.01 * k, Stance.LEFT, 0.016 * k)
    state = pickle.loads(pickle.dumps(snap.capture(first)))
    backend = next(iter(state["_backends"].values()))
    assert "program" not in backend and backend["built_from"] is not None
    second = StlMpc(backend="mip", gait=gait)
    snap.restore(second, state)
    assert all(b.program is None for b in second._backends.values())
    a = first.solve(x + 0.02, Stance.LEFT, 0.032)
    b = second.solve(x + 0.02, Stance.LEFT, 0.032)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.T, b.T)
    assert all(be.builds == 1 for be in first._backends.values())  # its program re-used


def test_the_snapshot_key_holds_every_setting_but_the_push(tmp_path):
    cfg = _config("alip", Push(100.0, 270.0, 0.5), 2.0)
    key = snap.snapshot_key(cfg)
    same = [dataclasses.replace(cfg, push=Push(300.0, 0.0, 0.75)),
            dataclasses.replace(cfg, duration=9.0, stop_when_decided=False)]
    assert all(snap.snapshot_key(c) == key for c in same)
    other = [dataclasses.replace(cfg, speed=0.4), dataclasses.replace(cfg, controller="rom-alip"),
             dataclasses.replace(cfg, push_after=1.5), dataclasses.replace(cfg, plan_every=5),
             dataclasses.replace(cfg, recovery_steps=3)]
    keys = {snap.snapshot_key(c) for c in other}
    assert key not in keys and len(keys) == len(other)
    assert len(snap.code_version()) == 64
    # the cache: a file of another key, a broken file, none at all: nothing to start from
    path = snap.cache_path(tmp_path, cfg)
    s = snap.Snapshot(key=key, tick=7, mj_state=np.arange(3.0))
    snap.save(s, path)
    assert snap.load(path, key).tick == 7
    assert snap.load(path, snap.snapshot_key(other[0])) is None
    path.write_bytes(b"not a pickle")
    assert snap.load(path, key) is None
    assert snap.load(tmp_path / "missing.pkl", key) is None
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left behind


def test_sweep_settings_flow_into_the_row_key():
    """Every EpisodeConfig field but the stones' is in a MuJoCo spec's options (a field added
    later is too)."""
    with pytest.raises(DataError, match="fixed planning latency"):
        sim_sweep.specs(EpisodeConfig(controller="alip", speed=0.3), [Push(80.0, 0.0, 0.5)])
    base = EpisodeConfig(controller="alip", speed=0.3, push_after=2.0, latency=0.0)
    spec = sim_sweep.specs(base, [Push(80.0, 0.0, 0.5)])[0]
    names = {f.name for f in dataclasses.fields(EpisodeConfig)}
    # stones: sweeps refuse them (flat ground), so they and their layout stay out of the key
    assert set(spec.options) == names - {"controller", "speed", "push", "recovery_steps",
                                         "stones", "stone_layout"}  # fmt: skip
    assert spec.options["duration"] == 2.0 + 3.0 and spec.options["stop_when_decided"] is True
    assert sim_sweep.config(spec) == EpisodeConfig(controller="alip", speed=0.3, push_after=2.0,
                                                   push=Push(80.0, 0.0, 0.5), duration=5.0,
                                                   stop_when_decided=True, latency=0.0)
    slower = sim_sweep.specs(dataclasses.replace(base, plan_every=20), [Push(80.0, 0.0, 0.5)])[0]
    assert slower.key != spec.key
    bad = dataclasses.replace(spec, options={**spec.options, "bogus": 1})
    with pytest.raises(DataError, match="EpisodeConfig fields"):
        sim_sweep.config(bad)
    assert set(TIMING) <= set(sim_sweep.result_columns(run_episode(EpisodeConfig(
        duration=0.05, latency=0.0))))  # fmt: skip
