"""Self-collision model of Cassie's legs (paper Sec. IV-B): data, training, evaluation.

- :mod:`~stlc.loco.collision.data`: ROM samples labelled with MuJoCo capsule distances.
- :mod:`~stlc.loco.collision.train`: fitting the six MLPs (torch, the ``train`` extra).
- :mod:`~stlc.loco.collision.model`: :class:`CollisionModel`, numpy and CasADi evaluators of
  the shipped weights (never torch).
"""

from stlc.loco.collision.data import BOX, FEATURES
from stlc.loco.collision.model import EPS, CollisionModel
from stlc.loco.collision.pairs import PAIRS

__all__ = ["BOX", "EPS", "FEATURES", "PAIRS", "CollisionModel"]
