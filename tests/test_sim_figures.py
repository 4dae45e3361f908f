"""Fig. 5b's data: the collision MLPs along an executed MuJoCo trajectory against MuJoCo's own
distances for the same poses."""

import numpy as np

from stlc.sim.episode import EpisodeConfig, run_episode
from stlc.sim.figures import collision_trace


def test_the_mlps_follow_mujocos_distances_along_a_walk():
    r = run_episode(EpisodeConfig(duration=1.5, speed=0.3, latency=0.0005))
    trace = collision_trace(r)
    assert trace.predicted.shape == trace.truth.shape == (r.log["t"].size, 6)
    err = np.abs(trace.predicted - trace.truth)
    # measured: 1.3-7.5 mm mean, 12 mm at most per pair (the MLPs see the ROM state only)
    assert err.mean(axis=0).max() < 0.01
    assert err.max() < 0.02
    # nominal walking keeps the legs far apart, and both say so
    assert trace.truth.min() > 0.15 and trace.predicted.min() > 0.15


def test_an_episode_becomes_a_video(tmp_path):
    """`stlc sim --video`: an MP4 of the logged poses (offscreen GL: MUJOCO_GL from conftest),
    or a clear error without the extra."""
    import importlib.util

    import pytest

    from stlc.errors import DataError
    from stlc.sim.report import render_video

    r = run_episode(EpisodeConfig(duration=0.3, speed=0.3, latency=0.0005))
    path = tmp_path / "walk.mp4"
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        with pytest.raises(DataError, match="stlc\\[video\\]"):
            render_video(r, str(path))
        return
    line = render_video(r, str(path), fps=20)
    assert "6 frames" in line
    data = path.read_bytes()
    assert len(data) > 1000 and data[4:8] == b"ftyp"  # an MP4 container
