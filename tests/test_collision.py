"""The collision MLPs: shipped weights against MuJoCo, mirroring, CasADi, data, CLI.

The accuracy checks draw fresh held-out samples with seeds the shipped weights never saw
(training used seed 0) and label them with IK + mj_geomDistance.
"""

import subprocess
import sys

import numpy as np
import pytest

from stlc.cli import main
from stlc.errors import DataError
from stlc.loco.collision import data as cdata
from stlc.loco.collision.data import GroundTruth, generate, in_box, load, sample_rom
from stlc.loco.collision.heatmap import compute
from stlc.loco.collision.model import EPS, MIRROR_PAIRS, CollisionModel
from stlc.sim.cassie import PAIRS


@pytest.fixture(scope="module")
def model() -> CollisionModel:
    return CollisionModel.load()


@pytest.fixture(scope="module")
def truth() -> GroundTruth:
    return GroundTruth()


@pytest.fixture(scope="module")
def heldout(truth):
    """3000 reachable left-stance samples, seed 12345 (independent of the training set)."""
    rng = np.random.default_rng(12345)
    com, swing = sample_rom(rng, 3900)
    dist, ok, _ = truth.batch(com, swing)
    return com[ok][:3000], swing[ok][:3000], dist[ok][:3000]


def test_shipped_weights_reach_2mm_mae_on_heldout_data(model, heldout):
    """Acceptance 2: MAE <= 2 mm for every pair on an independent set."""
    com, swing, dist = heldout
    assert len(dist) == 3000
    err = np.abs(model.predict(com, swing, "left") - dist)
    mae = err.mean(0)
    assert (mae <= 0.002).all(), dict(zip(PAIRS, mae, strict=True))
    assert err.max() < 0.05  # no wild outlier anywhere in the box
    assert model.meta["samples"] == 1_000_000  # shipped = trained on the full set


def test_right_stance_by_mirroring_matches_mujoco(model, truth):
    """Right stance is the mirror image: compare with MuJoCo's right-stance poses."""
    rng = np.random.default_rng(777)
    com, swing = sample_rom(rng, 600)
    com, swing = com * [1, -1, 1], swing * [1, -1, 1]  # the right-stance box
    dist, ok, _ = truth.batch(com, swing, stance="right")
    pred = model.predict(com[ok], swing[ok], "right")
    assert ok.sum() > 400
    assert (np.abs(pred - dist[ok]).mean(0) <= 0.002).all()


def test_mirror_permutation_swaps_leg_roles(model):
    names = [PAIRS[i] for i in MIRROR_PAIRS]
    assert names == ["LSRS", "LTRS", "LARS", "LSRT", "LTRT", "LSRA"]
    rng = np.random.default_rng(8)
    com, swing = sample_rom(rng, 100)
    right = model.predict(com * [1, -1, 1], swing * [1, -1, 1], "right")
    left = model.predict(com, swing, "left")
    np.testing.assert_allclose(right, left[:, list(MIRROR_PAIRS)], atol=1e-12)


def test_mujoco_model_is_mirror_symmetric(truth):
    """With the capsule edit, MuJoCo's right-stance distances are the mirrored left-stance ones
    (to the 0.35 mm lateral offset of the pelvis CoM in the model file)."""
    rng = np.random.default_rng(9)
    com, swing = sample_rom(rng, 150)
    left, ok_l, _ = truth.batch(com, swing, "left")
    right, ok_r, _ = truth.batch(com * [1, -1, 1], swing * [1, -1, 1], "right")
    ok = ok_l & ok_r
    assert ok.mean() > 0.95
    assert np.abs(right[ok] - left[ok][:, list(MIRROR_PAIRS)]).max() < 2e-4


def test_numpy_single_batched_and_state_forms_agree(model):
    rng = np.random.default_rng(3)
    com, swing = sample_rom(rng, 50)
    batch = model.predict(com, swing, "right")
    single = np.array([model.predict(c, s, "right") for c, s in zip(com, swing, strict=True)])
    np.testing.assert_allclose(batch, single, atol=1e-6)  # batches run in float32
    x = np.concatenate([com, rng.normal(size=(50, 3)), swing], axis=1)  # velocities ignored
    np.testing.assert_allclose(model(x, "right"), batch, atol=1e-12)
    np.testing.assert_allclose(model(x[0], "right"), single[0], atol=1e-12)
    assert model.predict(com.reshape(5, 10, 3), swing.reshape(5, 10, 3)).shape == (5, 10, 6)


def test_casadi_matches_numpy_and_its_jacobian_matches_finite_differences(model):
    import casadi as ca

    rng = np.random.default_rng(4)
    com, swing = sample_rom(rng, 20)
    for stance in ("left", "right"):
        g = model.casadi(stance)
        assert g.size1_in(0) == 9 and g.size1_out(0) == 6
        jac = ca.Function("J", [g.mx_in(0)], [ca.jacobian(g(g.mx_in(0)), g.mx_in(0))])
        for c, s in zip(com, swing, strict=True):
            x = np.concatenate([c, [0.3, -0.1, 0.0], s])
            np.testing.assert_allclose(np.array(g(x)).ravel(), model(x, stance), atol=1e-12)
            j = np.array(jac(x))
            h = 1e-6
            fd = np.stack(
                [
                    (model(x + h * e, stance) - model(x - h * e, stance)) / (2 * h)
                    for e in np.eye(9)
                ],
                axis=1,
            )
            np.testing.assert_allclose(j, fd, atol=1e-6)
            assert np.all(j[:, 3:6] == 0)  # v_com is not a feature


def test_heatmap_boundary_agrees_with_mujoco(model, truth, tmp_path):
    """Acceptance 4: the eps contour of the prediction agrees with MuJoCo on >= 98% of a grid."""
    from stlc.loco.collision.heatmap import plot

    hm = compute(model, n=31, truth=truth)
    assert hm.valid.sum() > 0.95 * hm.valid.size
    assert hm.agreement >= 0.98
    # both sides of the boundary are on the grid (the test can fail)
    low = hm.truth.min(-1)[hm.valid]
    assert (low < EPS).mean() > 0.1 and (low >= EPS).mean() > 0.5
    plot(hm, tmp_path / "hm.png")
    assert (tmp_path / "hm.png").stat().st_size > 10_000


def test_evaluation_never_imports_torch():
    code = (
        "import sys\n"
        "from stlc.loco.collision import CollisionModel\n"
        "m = CollisionModel.load()\n"
        "m.predict([0, -0.1, 0.8], [0, -0.3, 0]); m.casadi('right')\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=str(_root()))


def _root():
    from pathlib import Path

    return Path(__file__).resolve().parents[1]


# --- data -------------------------------------------------------------------------------------


def test_generate_is_deterministic_parallel_and_resumable(tmp_path, monkeypatch):
    a = generate(36, tmp_path / "a.npz", seed=5, jobs=1, progress=False, chunk=12)
    b = generate(36, tmp_path / "b.npz", seed=5, jobs=2, progress=False, chunk=12)
    da, db = load(a), load(b)
    np.testing.assert_array_equal(da.features, db.features)
    np.testing.assert_array_equal(da.distances, db.distances)
    assert len(da) == 36 and da.attempts >= 36 and da.seed == 5
    assert in_box(da.features[:, :3], da.features[:, 3:]).all()
    # labels are MuJoCo's distances of the IK pose
    truth = GroundTruth()
    for f, d in zip(da.features[:5], da.distances[:5], strict=True):
        np.testing.assert_allclose(truth(f[:3], f[3:])[0], d, atol=1e-9)
    # interrupted run: the finished chunks on disk are reused, the rest is computed
    parts = tmp_path / "c.npz.parts"
    calls = []
    real = cdata._chunk

    def crash_after_one(seed, k, size, gt):
        if calls:
            raise KeyboardInterrupt
        calls.append(k)
        return real(seed, k, size, gt)

    monkeypatch.setattr(cdata, "_chunk", crash_after_one)
    with pytest.raises(KeyboardInterrupt):
        generate(36, tmp_path / "c.npz", seed=5, jobs=1, progress=False, chunk=12)
    assert len(list(parts.glob("chunk_*.npz"))) == 1
    monkeypatch.setattr(cdata, "_chunk", lambda *a: calls.append(a[1]) or real(*a))
    c = load(generate(36, tmp_path / "c.npz", seed=5, jobs=1, progress=False, chunk=12))
    assert sorted(calls) == [0, 1, 2]  # chunk 0 once before the crash, 1 and 2 after
    np.testing.assert_array_equal(c.features, da.features)
    assert not parts.exists()


def test_resuming_with_other_settings_is_refused(tmp_path):
    parts = tmp_path / "d.npz.parts"
    parts.mkdir()
    (parts / "meta.json").write_text('{"seed": 99}')
    with pytest.raises(DataError, match="other settings"):
        generate(10, tmp_path / "d.npz", seed=1, jobs=1, progress=False)


def test_bad_data_files_are_data_errors(tmp_path):
    with pytest.raises(DataError, match="no such data set"):
        load(tmp_path / "none.npz")
    np.savez(tmp_path / "x.npz", features=np.zeros((3, 6)))
    with pytest.raises(DataError, match="missing"):
        load(tmp_path / "x.npz")
    (tmp_path / "t.npz").write_text("not a zip")
    with pytest.raises(DataError, match="not a collision data set"):
        load(tmp_path / "t.npz")
    with pytest.raises(DataError, match="no collision weights"):
        CollisionModel.load(tmp_path / "w.npz")


# --- CLI --------------------------------------------------------------------------------------


def test_cli_generate_train_heatmap(tmp_path, capsys):
    pytest.importorskip("torch")  # the optional `train` extra
    d, w, png = tmp_path / "d.npz", tmp_path / "w.npz", tmp_path / "hm.png"
    assert main(["collision", "generate", "--n", "300", "--out", str(d), "--jobs", "1"]) == 0
    assert main(["collision", "train", str(d), "--out", str(w), "--epochs", "2"]) == 0
    trained = CollisionModel.load(w)
    assert trained.meta["samples"] == 300 and trained.meta["epochs"] == 2
    assert main(["collision", "heatmap", "--out", str(png), "--grid", "9"]) == 0
    assert png.stat().st_size > 10_000
    assert "agree on" in capsys.readouterr().out


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["collision", "train", str(tmp_path / "missing.npz"), "--out", "w.npz"]) == 1
    assert "no such data set" in capsys.readouterr().err
    assert main(["collision", "generate", "--n", "0", "--out", str(tmp_path / "a.npz")]) == 1
    assert main(["collision", "generate", "--n", "5", "--out", str(tmp_path / "a.csv")]) == 1
    assert main(["collision", "heatmap", "--out", "x.png", "--weights", "nope.npz"]) == 1


def test_training_without_torch_says_what_to_install(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` raises ImportError
    assert main(["collision", "train", str(tmp_path / "d.npz"), "--out", "w.npz"]) == 1
    assert "pip install 'stlc[train]'" in capsys.readouterr().err


def test_cli_without_the_model_says_what_to_set(monkeypatch, capsys, tmp_path):
    from stlc.sim import cassie

    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    cassie.shared.cache_clear()
    try:
        assert main(["collision", "heatmap", "--out", str(tmp_path / "h.png"), "--grid", "3"]) == 1
    finally:
        cassie.shared.cache_clear()
    err = capsys.readouterr().err
    assert "Set MENAGERIE_ROOT to a directory that contains agility_cassie/" in err
    assert "Traceback" not in err


def test_numpy_linearisation_matches_casadis_jacobian(model):
    """CollisionModel.linearise (what the linearised constraint (7) evaluates) against the
    CasADi function's values and its AD Jacobian, both stances; a CasADi symbol goes through the
    CasADi function."""
    import casadi as ca

    rng = np.random.default_rng(5)
    com, swing = sample_rom(rng, 25)
    x = np.concatenate([com, rng.normal(0, 0.3, (25, 3)), swing], axis=1)
    for stance in ("left", "right"):
        g = model.casadi(stance)
        jac = ca.Function("J", [g.mx_in(0)], [ca.jacobian(g(g.mx_in(0)), g.mx_in(0))])
        values, J = model.linearise(x, stance)
        for i in range(len(x)):
            np.testing.assert_allclose(values[i], np.array(g(x[i])).ravel(), atol=1e-12)
            np.testing.assert_allclose(J[i], np.array(jac(x[i])), atol=1e-12)
    sym = ca.SX.sym("x", 9)
    out = ca.Function("g", [sym], [model(sym)])
    np.testing.assert_allclose(np.array(out(x[0])).ravel(), model(x[0]), atol=1e-7)
