"""``stlc collision generate|train|heatmap``: Cassie's self-collision MLPs (paper Sec. IV-B)."""

from __future__ import annotations

import argparse

from stlc.commands.options import (
    grid_size,
    natural_int,
    positive_float,
    positive_int,
    writable_file,
)

HELP = "self-collision MLPs for Cassie: generate data, train, plot the Fig. 4(b) heat map"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)

    g = sub.add_parser(
        "generate",
        help="label ROM samples with MuJoCo capsule distances (.npz; resumable)",
        description="Draw left-stance ROM configurations uniformly from the sampling box, solve "
        "the IK and record the six pair distances. Interrupted runs resume from OUT.parts/.",
    )
    g.add_argument("--n", type=int, required=True, help="number of samples")
    g.add_argument("--out", required=True, help="output file (.npz)")
    g.add_argument("--seed", type=natural_int, default=0, help="random seed (default 0)")
    g.add_argument("--jobs", type=positive_int, default=None,
                   help="worker processes (default: all cores)")  # fmt: skip
    g.add_argument("--force", action="store_true", help="overwrite an existing OUT")
    g.set_defaults(_verb=_generate)

    t = sub.add_parser(
        "train",
        help="fit the six MLPs (needs torch: pip install 'stlc[train]')",
        description="Train one MLP per pair (2 hidden layers of 24 tanh units) and write the "
        "weights (.npz) that CollisionModel.load reads.",
    )
    t.add_argument("data", help="data set written by `stlc collision generate`")
    t.add_argument("--out", required=True, help="weights file to write (.npz)")
    t.add_argument("--epochs", type=positive_int, default=None, help="passes over the data")
    t.add_argument("--batch", type=positive_int, default=None, help="mini-batch size")
    t.add_argument("--lr", type=positive_float, default=None, help="peak learning rate (Adam)")
    t.add_argument("--seed", type=natural_int, default=0, help="random seed (default 0)")
    t.add_argument("--threads", type=positive_int, default=None,
                   help="torch threads (default: torch's)")  # fmt: skip
    t.set_defaults(_verb=_train)

    h = sub.add_parser(
        "heatmap",
        help="Fig. 4(b): min predicted distance over swing-foot positions, next to MuJoCo's",
        description="Left stance foot under the pelvis, CoM over it at height h; the right "
        "foot moves over an xy grid at the stance foot's height. Left: the minimum of the six "
        "MLP distances with its contour at eps; right: the same from IK + mj_geomDistance.",
    )
    h.add_argument("--out", required=True, help="PNG file to write")
    h.add_argument("--weights", default=None, help="weights file (default: the shipped ones)")
    h.add_argument("--grid", type=grid_size, default=61,
                   help="grid points per axis, >= 2 (default 61)")  # fmt: skip
    h.add_argument("--csv", default=None, help="also write the grid values to this CSV file")
    h.set_defaults(_verb=_heatmap)


def run(args: argparse.Namespace) -> int:
    return args._verb(args)


def _generate(args: argparse.Namespace) -> int:
    from stlc.errors import DataError
    from stlc.loco.collision.data import generate

    out = writable_file(args.out)
    if out.exists() and not args.force:
        raise DataError(f"{out} exists; pass --force to overwrite it (or choose another --out)")
    path = generate(args.n, out, seed=args.seed, jobs=args.jobs)
    print(f"wrote {path}")
    return 0


def _train(args: argparse.Namespace) -> int:
    from stlc.loco.collision import train as tr

    writable_file(args.out)
    model = tr.train(
        args.data,
        epochs=tr.EPOCHS if args.epochs is None else args.epochs,
        batch=tr.BATCH if args.batch is None else args.batch,
        lr=tr.LR if args.lr is None else args.lr,
        seed=args.seed,
        threads=args.threads,
    )
    model.save(args.out)
    mae = ", ".join(f"{k} {v * 1e3:.2f}" for k, v in model.meta["val_mae"].items())
    print(f"wrote {args.out} ({model.meta['train_seconds']:.0f} s); validation MAE (mm): {mae}")
    return 0


def _heatmap(args: argparse.Namespace) -> int:
    from stlc.loco.collision.heatmap import compute, plot, write_csv
    from stlc.loco.collision.model import CollisionModel

    writable_file(args.out)
    if args.csv is not None:
        writable_file(args.csv, "--csv")
    model = CollisionModel.load(args.weights)
    grid = compute(model, n=args.grid)
    plot(grid, args.out)
    if args.csv is not None:
        write_csv(grid, args.csv)
    print(
        f"wrote {args.out}: predicted and MuJoCo boundaries (eps = {grid.eps} m) agree on "
        f"{grid.agreement:.1%} of {grid.valid.sum()} reachable grid points"
    )
    return 0
