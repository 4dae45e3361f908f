"""The STL-MPC and the ROM push grid still behave as recorded (tests/mpc_fixture.py): the plans
of 14 seeded states per backend equal to 1e-9 (statuses, specs and solver messages equal), and
the grid rows of 24 pushes identical. A few cases run in the fast suite; ``-m slow`` runs all."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from tests.mpc_fixture import (
    BACKENDS,
    PLANS,
    cases,
    grid_rows,
    plan_record,
    planner,
    read_grid,
    solve_case,
)

#: (backend, case) pairs of the fast suite (about 10 s): a cheap sample of both stances.
FAST = {("smooth", 0), ("smooth", 5), ("smooth", 8), ("mip", 1), ("mip", 4), ("mip", 7)}
N_CASES = 14


@cache
def _record() -> dict[str, np.ndarray]:
    with np.load(PLANS) as f:
        return {k: f[k] for k in f.files}


@cache
def _cases():
    return cases()


@cache
def _planner(backend: str, kind: str):
    return planner(backend, kind)


def _params() -> list:
    return [
        pytest.param(backend, i, marks=() if (backend, i) in FAST else (pytest.mark.slow,),
                     id=f"{backend}-{i}")
        for backend in BACKENDS
        for i in range(N_CASES)
    ]


def test_the_record_holds_every_case():
    keys = {k.rsplit("/", 2)[0] for k in _record()}
    assert keys == {f"{b}/{i}" for b in BACKENDS for i in range(N_CASES)}
    assert len(_cases()) == N_CASES


@pytest.mark.parametrize("backend, i", _params())
def test_plans_equal_the_record(backend, i):
    case = _cases()[i]
    plans = solve_case(_planner(backend, case.kind), case)
    record = _record()
    for s, plan in enumerate(plans):
        for name, value in plan_record(plan).items():
            want = record[f"{backend}/{i}/{s}/{name}"]
            if value.dtype.kind in "US":
                assert str(value) == str(want), f"{backend}/{i}/{s} {name}"
            else:
                np.testing.assert_allclose(value, want, rtol=0, atol=1e-9,
                                           err_msg=f"{backend}/{i}/{s} {name}")


def test_alip_grid_rows_equal_the_record():
    assert grid_rows("alip") == [r for r in read_grid() if r["planner"] == "alip"]


@pytest.mark.slow
def test_smooth_mpc_grid_rows_equal_the_record():
    assert grid_rows("smooth-mpc") == [r for r in read_grid() if r["planner"] == "smooth-mpc"]
