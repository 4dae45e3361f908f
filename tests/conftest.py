"""Shared test setup.

The Cassie model comes from the mujoco-menagerie package, which downloads it on first use. There
is no network here, so tests point it at the local model checkout (../shared/menagerie) when the
caller has not set MENAGERIE_ROOT.

Where the model cannot be had at all (offline, no local copy), the tests that load it are
skipped with the loader's reason, unless ``STLC_REQUIRE_MODEL=1`` (which ``.ci/run`` sets, so
that CI runs them all and fails loudly instead).

Property tests draw fresh examples on every run; ``HYPOTHESIS_PROFILE=ci`` (``.ci/run`` sets it)
derandomizes them, so that a landing is decided by the code and not by the draw (a random draw
once failed CI on a test's own assumption; a failing example prints its seed either way).
"""

import os
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

_repo = Path(__file__).resolve().parents[1]
# next to the checkout (CI, /work/main), or two levels up (a git worktree under /work/wt/)
_candidates = [_repo.parent / "shared" / "menagerie", _repo.parent.parent / "shared" / "menagerie"]
# offscreen rendering (snapshots, --video): MuJoCo picks its GL backend at import, so before it
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
if "MENAGERIE_ROOT" not in os.environ:
    for _local in _candidates:
        if (_local / "agility_cassie").is_dir():
            os.environ["MENAGERIE_ROOT"] = str(_local)
            break


def _skip_without_model() -> None:
    """When the model is unavailable, make its loader skip the calling test."""
    from stlc.sim import cassie

    try:
        cassie.model_dir()
        return
    except cassie.ModelUnavailable as err:
        reason = f"no Cassie model (STLC_REQUIRE_MODEL=1 fails instead): {str(err).split('. ')[0]}"
    loader, root = cassie.model_dir, os.environ.get("MENAGERIE_ROOT")

    def model_dir() -> str:
        if os.environ.get("MENAGERIE_ROOT") != root:  # a test pointing it elsewhere on purpose
            return loader()
        pytest.skip(reason)

    cassie.model_dir = model_dir


if os.environ.get("STLC_REQUIRE_MODEL") != "1":
    _skip_without_model()
