"""Push specification and the paper's grid."""

import numpy as np
import pytest

from stlc.errors import DataError
from stlc.loco.push import PAPER_GRID, Push


def test_parse_and_direction_convention():
    p = Push.parse("200@90:50%")
    assert (p.force, p.direction, p.phase, p.duration) == (200.0, 90.0, 0.5, 0.1)
    assert Push.parse("200@90:0.5") == p and str(p) == "200@90:0.5"
    np.testing.assert_allclose(p.vector(), [0.0, 200.0], atol=1e-12)  # 90 deg: robot's left
    np.testing.assert_allclose(Push.parse("100@270:0").vector(), [0.0, -100.0], atol=1e-12)
    # a robot heading +90 deg (world y): a push to its left points along world -x
    np.testing.assert_allclose(p.vector(yaw=np.pi / 2), [-200.0, 0.0], atol=1e-12)
    for bad in ("200", "200@90", "x@90:0.5", "200@90:1.0", "-5@0:0"):
        with pytest.raises(DataError):
            Push.parse(bad)


def test_paper_grid():
    cases = list(PAPER_GRID.cases())
    assert len(cases) == len(PAPER_GRID) == 432
    assert PAPER_GRID.forces == (80, 120, 160, 200, 240, 280, 320, 360, 400)
    assert PAPER_GRID.directions == tuple(range(0, 331, 30))
    assert len({(c.force, c.direction, c.phase) for c in cases}) == 432


def test_random_pushes_are_seeded_and_in_range():
    from stlc.loco.push import random_pushes

    pushes = random_pushes(200, seed=7)
    assert [str(p) for p in pushes] == [str(p) for p in random_pushes(200, seed=7)]
    assert [str(p) for p in pushes] != [str(p) for p in random_pushes(200, seed=8)]
    forces = np.array([p.force for p in pushes])
    directions = np.array([p.direction for p in pushes])
    phases = np.array([p.phase for p in pushes])
    assert forces.min() >= 100 and forces.max() <= 350 and np.ptp(forces) > 200
    assert directions.min() >= 0 and directions.max() < 360 and np.ptp(directions) > 300
    assert phases.min() >= 0 and phases.max() <= 0.8 and np.ptp(phases) > 0.6
    with pytest.raises(DataError, match="n >= 1"):
        random_pushes(0, seed=1)
