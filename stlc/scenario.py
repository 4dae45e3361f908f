"""Planning scenarios: a spec, a linear system and a planning setup in one TOML file.

A scenario names everything ``stlc.plan`` needs, so that ``stlc plan FILE.toml`` and the
benchmarks run the same problem. Format (paths relative to the scenario file)::

    title = "reach-avoid, 2-D double integrator"

    [spec]
    file = "reach_avoid.stl"
    name = "main"                   # optional: the file's default spec
    horizon_param = "K"             # optional: the planning horizon is passed as this param
    params = { goal = [7, 8, 8, 9], obstacle = [3, 5, 4, 6] }

    [system]                        # x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k
    dt = 1.0                        # optional (default 1)
    A = [[...]]
    B = [[...]]
    C = [[...]]
    D = [[...]]                     # optional (default zeros)
    outputs = ["px", "py"]          # optional: names of the rows of y (default: spec signals)
    states = ["px", "py", "vx", "vy"]   # optional: names for the CSV
    inputs = ["ax", "ay"]

    [bounds]                        # optional: [lo, hi] per state / input
    x = [[0, 0, -2, -2], [10, 10, 2, 2]]
    u = [[-1, -1], [1, 1]]

    [plan]
    x0 = [2, 2, 0, 0]
    horizon = 20
    cost = { norm = "l1", weight = 0.01 }   # optional; norm "l1" or "quadratic"
    rho_min = 0.1                   # optional
    time_limit = 60                 # optional, seconds

    [backend.mip]                   # optional: options of one backend (stlc.plan **options)
    encoding = "standard"
    solver = "SCIP"                 # a backend's solver lives here too (default HIGHS / ipopt)

    [plot]                          # optional: the signals on the axes of the trajectory plot
    x = "px"
    y = "py"

    [[regions]]                     # optional, repeatable: boxes to draw
    label = "goal"
    box = "goal"                    # a spec param holding [x0, x1, y0, y1], or the list itself
    color = "tab:green"

Infinite bounds are written as the strings "inf" / "-inf" (TOML has them too: inf, -inf).
A bound for every state (input) is a list of n (m) numbers, or one number for all of them.
Matrices, x0 and params must be finite numbers; cost weights are >= 0.
"""

from __future__ import annotations

import operator
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from stlc.errors import DataError
from stlc.formula import Formula, check_build_size


@dataclass
class Region:
    """A box [x0, x1, y0, y1] drawn on the trajectory plot."""

    label: str
    box: tuple[float, float, float, float]
    color: str = "tab:gray"


@dataclass
class Scenario:
    """A loaded scenario; :meth:`formula` binds the spec, :meth:`plan` solves it."""

    path: Path
    title: str
    spec_file: Path
    spec_name: str | None
    params: dict[str, Any]
    horizon_param: str | None
    system: Any  # stlc.synth.LinearSystem
    x0: np.ndarray
    horizon: int
    cost: Any = None  # stlc.synth.Cost
    rho_min: float | None = None
    time_limit: float | None = None
    backend_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    regions: list[Region] = field(default_factory=list)
    plot_axes: tuple[str, str] | None = None
    state_names: list[str] = field(default_factory=list)
    input_names: list[str] = field(default_factory=list)

    @cached_property
    def spec(self) -> Any:
        """The spec file, read once (stlc.lang.Spec)."""
        from stlc.lang import load

        return load(self.spec_file)

    def formula(self, horizon: int | None = None) -> Formula:
        """The bound spec (the horizon param set to ``horizon``, default the scenario's)."""
        params = dict(self.params)
        if self.horizon_param is not None:
            params[self.horizon_param] = self.horizon if horizon is None else int(horizon)
        return self.spec.formula(self.spec_name, **params)

    def plan(self, backend: str = "mip", horizon: int | None = None, **overrides: Any) -> Any:
        """``stlc.plan`` on this scenario. ``overrides`` replace the scenario's cost, rho_min,
        time_limit or backend options (e.g. ``solver="SCIP"``, ``encoding="reduced"``)."""
        from stlc.synth import plan

        try:
            horizon = self.horizon if horizon is None else operator.index(horizon)
        except TypeError:
            raise DataError(f"the planning horizon must be a whole number >= 0, got {horizon!r}") \
                from None
        if horizon < 0:
            raise DataError(f"the planning horizon must be a whole number >= 0, got {horizon}")
        phi = self.formula(horizon)
        check_build_size(phi, horizon + 1)
        settings = {
            "cost": self.cost, "rho_min": self.rho_min,
            "time_limit": self.time_limit, **self.backend_options.get(backend, {}),
        }  # fmt: skip
        settings.update(overrides)
        return plan(phi, self.system, self.x0, horizon, backend=backend, **settings)


# ------------------------------------------------------------------------------ loading
_TOP = {"title", "spec", "system", "bounds", "plan", "backend", "plot", "regions"}
_SPEC = {"file", "name", "horizon_param", "params"}
_SYSTEM = {"dt", "A", "B", "C", "D", "outputs", "states", "inputs"}
_PLAN = {"x0", "horizon", "cost", "rho_min", "time_limit"}


class _Reader:
    """Typed access to the TOML tables with errors that name the file and the key."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, message: str) -> DataError:
        return DataError(f"{self.path}: [{key}] {message}")

    def table(self, data: dict, key: str, allowed: set[str], required: bool = True) -> dict:
        value = data.get(key.rsplit(".", 1)[-1])
        if value is None:
            if required:
                raise self.fail(key, "is missing")
            return {}
        if not isinstance(value, dict):
            raise self.fail(key, "must be a table")
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise self.fail(key, f"unknown key(s) {', '.join(unknown)} (known: "
                                 f"{', '.join(sorted(allowed))})")  # fmt: skip
        return value

    def matrix(self, value: Any, key: str) -> np.ndarray:
        arr = self._array(value, key, "a matrix of numbers (a list of rows)")
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.size == 0:
            raise self.fail(key, f"must be a non-empty list of rows, got shape {arr.shape}")
        self._finite(arr, key)
        return arr

    def vector(self, value: Any, key: str, size: int | None = None,
               finite: bool = True) -> np.ndarray:  # fmt: skip
        arr = self._array(value, key, "a list of numbers")
        if arr.ndim > 1:
            raise self.fail(key, f"must be a flat list of numbers, got {value!r}")
        arr = arr.reshape(-1)
        if size is not None and arr.size != size:
            raise self.fail(key, f"must have {size} entries, got {arr.size}")
        if finite:
            self._finite(arr, key)
        return arr

    def number(self, value: Any, key: str, minimum: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) or value != value:
            raise self.fail(key, f"must be a number, got {value!r}")
        if minimum is not None and not value >= minimum:
            raise self.fail(key, f"must be >= {minimum:g}, got {value!r}")
        return float(value)

    def _array(self, value: Any, key: str, what: str) -> np.ndarray:
        """Numbers only: TOML strings other than "inf" / "-inf" and booleans are refused."""

        def ok(v: Any) -> bool:
            if isinstance(v, list):
                return all(ok(x) for x in v)
            return (isinstance(v, int | float) and not isinstance(v, bool)) or v in ("inf",
                                                                                     "-inf")
        if not ok(value):
            raise self.fail(key, f"must be {what}, got {value!r}")
        try:
            return np.array(value, dtype=float)
        except ValueError:  # ragged
            raise self.fail(key, f"must be {what} with rows of equal length, got {value!r}") \
                from None

    def _finite(self, arr: np.ndarray, key: str) -> None:
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            where = ", ".join(map(str, bad[0]))
            raise self.fail(key, f"must hold finite numbers, got {arr[tuple(bad[0])]} at "
                                 f"[{where}]")  # fmt: skip

    def names(self, value: Any, key: str, size: int) -> list[str]:
        if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
            raise self.fail(key, f"must be a list of names, got {value!r}")
        if len(value) != size:
            raise self.fail(key, f"must name {size} entries, got {len(value)}")
        return list(value)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file (format in the module docstring)."""
    from stlc.synth import Cost, LinearSystem

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise DataError(f"cannot read scenario file {path}: {err.strerror or err}") from None
    except UnicodeDecodeError as err:
        raise DataError(f"{path}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    except tomllib.TOMLDecodeError as err:
        raise DataError(f"{path}: not valid TOML: {err}") from None
    r = _Reader(path)
    unknown = sorted(set(data) - _TOP)
    if unknown:
        raise DataError(f"{path}: unknown table(s) {', '.join(unknown)} (known: "
                        f"{', '.join(sorted(_TOP))})")  # fmt: skip

    spec = r.table(data, "spec", _SPEC)
    if "file" not in spec:
        raise r.fail("spec", "needs file = \"SPEC.stl\"")
    spec_file = (path.parent / str(spec["file"])).resolve()
    params = spec.get("params", {})
    if not isinstance(params, dict):
        raise r.fail("spec", "params must be a table of name = value")
    for name, value in params.items():
        r.vector(value, f"spec.params.{name}")

    sysd = r.table(data, "system", _SYSTEM)
    for key in ("A", "B", "C"):
        if key not in sysd:
            raise r.fail("system", f"needs the matrix {key}")
    A, B, C = (r.matrix(sysd[k], f"system.{k}") for k in ("A", "B", "C"))
    D = r.matrix(sysd["D"], "system.D") if "D" in sysd else np.zeros((C.shape[0], B.shape[1]))
    bounds = r.table(data, "bounds", {"x", "u"}, required=False)

    def pair(key: str, size: int) -> tuple[np.ndarray, np.ndarray] | None:
        if key not in bounds:
            return None
        value = bounds[key]
        if not (isinstance(value, list) and len(value) == 2):
            raise r.fail(f"bounds.{key}", "must be [lo, hi] (two lists, or two numbers)")
        lo, hi = (np.full(size, r.number(float(v) if v in ("inf", "-inf") else v,
                                         f"bounds.{key}"))
                  if not isinstance(v, list) else r.vector(v, f"bounds.{key}", size, False)
                  for v in value)  # fmt: skip
        return lo, hi

    outputs = sysd.get("outputs")
    system = LinearSystem(
        A, B, C, D, x_bounds=pair("x", A.shape[0]), u_bounds=pair("u", B.shape[1]),
        outputs=None if outputs is None else r.names(outputs, "system.outputs", C.shape[0]),
        dt=r.number(sysd.get("dt", 1.0), "system.dt"),
    )  # fmt: skip

    pl = r.table(data, "plan", _PLAN)
    if "x0" not in pl or "horizon" not in pl:
        raise r.fail("plan", "needs x0 and horizon")
    horizon = pl["horizon"]
    if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 0:
        raise r.fail("plan", f"horizon must be a whole number >= 0, got {horizon!r}")
    cost = None
    if "cost" in pl:
        c = pl["cost"]
        if not isinstance(c, dict) or set(c) - {"norm", "weight", "state_weight"}:
            raise r.fail("plan", "cost must be { norm = \"l1\"|\"quadratic\", weight = w, "
                                 "state_weight = w }")  # fmt: skip
        norm = c.get("norm", "quadratic")
        if norm not in ("l1", "quadratic"):
            raise r.fail("plan", f"cost norm must be \"l1\" or \"quadratic\", got {norm!r}")
        cost = Cost(
            norm=norm,
            weight=r.number(c.get("weight", 1.0), "plan.cost.weight", minimum=0.0),
            state_weight=r.number(c.get("state_weight", 0.0), "plan.cost.state_weight",
                                  minimum=0.0),
        )  # fmt: skip
        for key in ("weight", "state_weight"):
            if not np.isfinite(getattr(cost, key)):
                raise r.fail(f"plan.cost.{key}", f"must be finite, got {getattr(cost, key)}")

    backends = data.get("backend", {})
    if not isinstance(backends, dict) or not all(isinstance(v, dict) for v in backends.values()):
        raise r.fail("backend", "must hold one table per backend, e.g. [backend.mip]")

    plot = r.table(data, "plot", {"x", "y"}, required=False)
    plot_axes = (str(plot["x"]), str(plot["y"])) if {"x", "y"} <= set(plot) else None
    regions = []
    for k, reg in enumerate(data.get("regions", [])):
        key = f"regions.{k}"
        if not isinstance(reg, dict) or "box" not in reg:
            raise r.fail(key, "needs box = PARAM or [x0, x1, y0, y1]")
        box = reg["box"]
        label = str(reg.get("label", box if isinstance(box, str) else f"region {k + 1}"))
        if isinstance(box, str):
            if box not in params:
                raise r.fail(key, f"box names param '{box}', which [spec] params does not set")
            box = params[box]
        color = str(reg.get("color", "tab:gray"))
        from matplotlib.colors import is_color_like

        if not is_color_like(color):
            raise r.fail(key, f"color {color!r} is not a matplotlib color")
        regions.append(Region(label, tuple(r.vector(box, key, 4)), color))

    n, m = A.shape[0], B.shape[1]
    scenario = Scenario(
        path=path, title=str(data.get("title", path.stem)), spec_file=spec_file,
        spec_name=spec.get("name"), params=dict(params), horizon_param=spec.get("horizon_param"),
        system=system, x0=r.vector(pl["x0"], "plan.x0", n), horizon=horizon, cost=cost,
        rho_min=None if "rho_min" not in pl else r.number(pl["rho_min"], "plan.rho_min"),
        time_limit=None if "time_limit" not in pl else r.number(pl["time_limit"],
                                                                "plan.time_limit"),
        backend_options={k: dict(v) for k, v in backends.items()}, regions=regions,
        plot_axes=plot_axes,
        state_names=r.names(sysd["states"], "system.states", n) if "states" in sysd
        else [f"x{i}" for i in range(n)],
        input_names=r.names(sysd["inputs"], "system.inputs", m) if "inputs" in sysd
        else [f"u{i}" for i in range(m)],
    )  # fmt: skip
    if plot_axes is not None:  # checked now, not after the solve
        names = plan_outputs(scenario)
        for axis in plot_axes:
            if axis not in names:
                raise r.fail("plot", f"names '{axis}', not an output ({', '.join(names)})")
    return scenario


# ------------------------------------------------------------------------------ outputs
def plan_columns(scenario: Scenario, plan: Any) -> tuple[list[str], np.ndarray]:
    """The plan as a table: t, the outputs under their signal names (so that ``stlc eval``
    reads the file back), then states ``x_<name>`` and inputs ``u_<name>``."""
    names = list(plan_outputs(scenario))
    T = plan.x.shape[0]
    t = np.arange(T) * scenario.system.dt
    header = ["t", *names, *(f"x_{n}" for n in scenario.state_names),
              *(f"u_{n}" for n in scenario.input_names)]  # fmt: skip
    return header, np.column_stack([t, plan.y, plan.x, plan.u])


def plan_outputs(scenario: Scenario) -> tuple[str, ...]:
    if scenario.system.outputs is not None:
        return tuple(scenario.system.outputs)
    return scenario.spec.signals


def write_plan_csv(scenario: Scenario, plan: Any, path: Path) -> None:
    header, table = plan_columns(scenario, plan)
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.10g")


def plot_plan(scenario: Scenario, plan: Any, path: Path) -> None:
    """The trajectory in the plane of ``[plot]`` with the regions (or the outputs over time
    when the scenario names no plot axes), as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    names = plan_outputs(scenario)
    fig, ax = plt.subplots(figsize=(6, 6) if scenario.plot_axes else (8, 4))
    title = f"{scenario.title}\n{plan.status}, rho = {plan.rho:.4g}, monitor {plan.rho_check:.4g}"
    if scenario.plot_axes:
        for axis in scenario.plot_axes:
            if axis not in names:
                raise DataError(f"{scenario.path}: [plot] names '{axis}', not an output "
                                f"({', '.join(names)})")  # fmt: skip
        ix, iy = (names.index(a) for a in scenario.plot_axes)
        for reg in scenario.regions:
            x0, x1, y0, y1 = reg.box
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color=reg.color, alpha=0.35))
            ax.annotate(reg.label, ((x0 + x1) / 2, (y0 + y1) / 2), ha="center", va="center")
        ax.plot(plan.y[:, ix], plan.y[:, iy], "o-", ms=3, color="tab:red", label="plan")
        ax.plot(plan.y[0, ix], plan.y[0, iy], "s", color="tab:red")
        ax.set_xlabel(scenario.plot_axes[0])
        ax.set_ylabel(scenario.plot_axes[1])
        ax.set_aspect("equal")
        ax.autoscale_view()
    else:
        t = np.arange(plan.y.shape[0]) * scenario.system.dt
        for i, name in enumerate(names):
            ax.plot(t, plan.y[:, i], label=name)
        ax.set_xlabel("t")
        ax.legend()
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
