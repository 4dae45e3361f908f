"""Plan a unicycle through a spec with the smooth backend (IPOPT on smooth robustness).

    python examples/smooth_unicycle.py [--png unicycle.png]

The unicycle x = (px, py, heading), u = (speed, turn rate) is nonlinear, so this is the smooth
backend's job (the MIP backend needs linear dynamics): reach the goal disc within 25 steps,
stay out of the obstacle disc throughout, and keep going at most 1 m per step.
"""

from __future__ import annotations

import argparse

import casadi as ca

import stlc
from stlc.synth import Cost, NonlinearSystem, plan

SPEC = """
signal px, py
param goal[] = [4, 3]
param obstacle[] = [2, 1.5]
spec reach := eventually[0, 25] ((px - goal[0])^2 + (py - goal[1])^2 <= 0.3^2)
spec avoid := always ((px - obstacle[0])^2 + (py - obstacle[1])^2 >= 0.8^2)
spec main := reach and avoid
"""

DT = 0.5  # seconds per step of the discretised model (the spec counts steps)


def step(x, u):
    """One explicit Euler step of the unicycle."""
    return ca.vertcat(x[0] + DT * u[0] * ca.cos(x[2]), x[1] + DT * u[0] * ca.sin(x[2]),
                      x[2] + DT * u[1])  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--png", help="write a plot of the plan here")
    args = ap.parse_args()
    phi = stlc.parse(SPEC, "unicycle.stl").formula()
    unicycle = NonlinearSystem(step, lambda x, u: x[:2], n_states=3, n_inputs=2,
                               u_bounds=([0.0, -1.0], [2.0, 1.0]), outputs=["px", "py"])
    result = plan(phi, unicycle, [0.0, 0.0, 0.0], 30, backend="smooth",
                  cost=Cost("quadratic", 0.01))  # fmt: skip
    print(f"{result.status}: {result.message}")
    print(f"rho~ = {result.rho:.4f} (smooth), rho = {result.rho_check:.4f} (exact monitor)")
    print(f"build {result.build_time:.3f} s, solve {result.solve_time:.3f} s, "
          f"stages {[(s['k'], s['iterations']) for s in result.info['stages']]}")
    if args.png and result.ok:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 4))
        ax.add_patch(plt.Circle((4, 3), 0.3, color="tab:green", alpha=0.5, label="goal"))
        ax.add_patch(plt.Circle((2, 1.5), 0.8, color="black", alpha=0.5, label="obstacle"))
        ax.plot(result.x[:, 0], result.x[:, 1], "o-", ms=3, label="plan")
        ax.set_aspect("equal")
        ax.legend(loc="upper left")
        fig.savefig(args.png, dpi=120, bbox_inches="tight")
        print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
