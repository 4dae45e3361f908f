"""Push-recovery sweeps over either closed loop (the ROM, MuJoCo): one runner, one table.

- :mod:`stlc.sweep.spec`: :class:`EpisodeSpec` (loop, controller, speed, push, criterion,
  options) and its key;
- :mod:`stlc.sweep.table`: the results table (one CSV schema, a durable row per episode, the
  old tables read converted);
- :mod:`stlc.sweep.executors`: in-process, local processes, Dask;
- :mod:`stlc.sweep.runner`: :func:`run_sweep` (resume, progress, summary);
- :mod:`stlc.sweep.report`: polar plots, the largest-recovered-force table, counts and solve
  times (``stlc report``).

The loops' adapters: :mod:`stlc.sweep.rom` (the ROM loop of :mod:`stlc.loco.romsim`) and
:mod:`stlc.sweep.mujoco` (the MuJoCo loop of :mod:`stlc.sim.episode`, with snapshot starts).
"""

from stlc.sweep.runner import Summary, run_sweep
from stlc.sweep.spec import EpisodeSpec, grid_specs
from stlc.sweep.table import COLUMNS, Table, read_table

__all__ = ["COLUMNS", "EpisodeSpec", "Summary", "Table", "grid_specs", "read_table", "run_sweep"]
