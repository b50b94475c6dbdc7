"""``refdem generate``: the paper's loose packing and hot-pressed snapshots from their seed.

Refuses (``FileExistsError``) before computing anything when an output file
exists and ``--force`` is not given; ``--check`` compares with the shipped
snapshots (exit status 1 unless identical); ``--trajectory FILE`` records the
hot press as a LAMMPS dump (``refdem trajectory FILE`` reads it).
``--mass-conserving`` runs :data:`refdem.samples.MASS_CONSERVING_RECIPE`
instead (Table 1's route, then the growth; docs/samples.md) and writes
``mass_conserving_snapshot_{1..4}``; its ``--check`` compares with
``paper_snapshots(mass_conserving=True)``, metadata included (but the file's
``source`` and ``format``).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import os
import sys
from typing import Any

from ..errors import InputError
from ..io._output import check_output_folder
from ..io.recorder import DumpRecorder
from ..samples.mass_conserving import MASS_CONSERVING_RECIPE, make_mass_conserving_snapshots
from ..samples.platform import (
    MASS_CONSERVING_ENVIRONMENT,
    SHIPPED_ENVIRONMENT,
    environment_line,
)
from ..samples.progress import text_bar
from ..samples.snapshots import (
    LOOSE_FILE,
    MASS_CONSERVING_FILES,
    PAPER_RECIPE,
    SNAPSHOT_FILES,
    make_paper_snapshots,
    paper_loose,
    paper_snapshots,
    same_snapshot,
    save,
    save_mass_conserving,
)
from .options import integer, number

__all__ = ["add_parser", "run"]


def add_parser(commands: Any) -> argparse.ArgumentParser:
    """Register ``refdem generate`` on the subcommands of ``refdem``."""
    parser = commands.add_parser(
        "generate", help="regenerate the paper's loose packing and hot-pressed snapshots")
    _add_generate_options(parser)
    parser.set_defaults(run=run)
    return parser


def _add_generate_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True,
                        help="output directory (created if missing; checked before the work)")
    parser.add_argument("--mode", choices=("hot_press", "geometric"), default=PAPER_RECIPE["mode"],
                        help="how the snapshots are densified: the sintering DEM's hot press "
                             "or geometric shrinking")
    parser.add_argument("--seed", type=integer, default=PAPER_RECIPE["seed"],
                        help="seed of the random generator")
    parser.add_argument("--n", type=integer, default=None,
                        help="number of particles instead of filling the paper's cylinder")
    parser.add_argument("--density", type=number, default=PAPER_RECIPE["density"],
                        help="tap (relative) density of the loose packing (default %(default)s)")
    parser.add_argument("--porosities", type=number, nargs="+",
                        default=PAPER_RECIPE["porosities"],
                        help="target porosities, decreasing (default: Table 1)")
    parser.add_argument("--pressure", type=number, default=None,
                        help="punch pressure [MPa] (default: the recipe's)")
    parser.add_argument("--format", dest="formats", nargs="+", default=["npz"],
                        choices=("npz", "csv", "vtu"), help="file formats of the snapshots")
    parser.add_argument("--force", action="store_true",
                        help="replace existing files (default: refuse)")
    parser.add_argument("--check", action="store_true",
                        help="compare with the shipped snapshots (exit 1 unless identical)")
    parser.add_argument("--mass-conserving", action="store_true",
                        help="the mass-conserving snapshots instead: Table 1's route (5 MPa for "
                             "samples 1-2, 30 MPa for 3-4), every radius then grown until the "
                             "union of the spheres holds the powder's volume; writes "
                             "mass_conserving_snapshot_1..4 (--mode, --porosities, --pressure "
                             "and --trajectory do not apply)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--trajectory", default=None, metavar="FILE",
                        help="also write the hot press's trajectory as a LAMMPS dump "
                             "(read it with 'refdem trajectory FILE')")
    parser.add_argument("--trajectory-every", type=integer, default=50, metavar="K",
                        help="record every K-th DEM step (and each snapshot; default 50)")


def _recipe(args: argparse.Namespace) -> dict[str, Any]:
    """The recipe that the options of ``refdem generate`` ask for."""
    recipe = copy.deepcopy(PAPER_RECIPE)
    recipe.update({"mode": args.mode, "seed": args.seed, "density": args.density,
                   "porosities": list(args.porosities)})
    if args.n is not None:
        recipe["n"] = args.n
        recipe.pop("domain")
    if args.pressure is not None:
        recipe["parameters"]["pressure"] = args.pressure * 1e6
    return recipe


def _mass_conserving_recipe(args: argparse.Namespace) -> dict[str, Any]:
    """The mass-conserving recipe with the options that apply to it (seed, n, density)."""
    fixed = [flag for flag, given in (
        ("--mode", args.mode != PAPER_RECIPE["mode"]),
        ("--porosities", list(args.porosities) != list(PAPER_RECIPE["porosities"])),
        ("--pressure", args.pressure is not None),
        ("--trajectory", args.trajectory is not None)) if given]
    if fixed:
        raise InputError(f"{', '.join(fixed)} cannot be combined with --mass-conserving: it "
                         "follows Table 1's route (refdem.samples.MASS_CONSERVING_RECIPE: its "
                         "pressures and porosities), and records no trajectory")
    recipe = copy.deepcopy(MASS_CONSERVING_RECIPE)
    recipe.update({"seed": args.seed, "density": args.density})
    if args.n is not None:
        recipe["n"] = args.n
        recipe.pop("domain")
    return recipe


def _existing(args: argparse.Namespace, names: list[str]) -> list[str]:
    """The output files that exist; refuses them without --force, before any work."""
    existing = [os.path.join(args.out, f"{name[:-4]}.{kind}") for name in names
                for kind in args.formats]
    existing = [path for path in existing if os.path.exists(path)]
    if existing and not args.force:
        raise FileExistsError(f"{existing[0]} exists (and {len(existing) - 1} more); use --force "
                              "to replace, or another --out")
    # a file in the way, a folder refdem cannot write: one line, before the hot press
    check_output_folder(args.out, [os.path.basename(p) for p in existing], overwrite=True)
    return existing


def _run_mass_conserving(args: argparse.Namespace) -> int:
    """``refdem generate --mass-conserving``: the four grown snapshots (and ``--check``)."""
    recipe = _mass_conserving_recipe(args)
    _existing(args, list(MASS_CONSERVING_FILES))
    # read before the run: --out may be the shipped files' own folder (with --force)
    shipped = paper_snapshots(mass_conserving=True) if args.check else None
    timings: dict[str, float] = {}
    _, snapshots = make_mass_conserving_snapshots(
        recipe, progress=None if args.quiet else text_bar(), timings=timings)
    for path in save_mass_conserving(snapshots, args.out, overwrite=args.force,
                                     formats=args.formats):
        print(f"wrote {path}")
    for packing in snapshots:
        m = packing.metadata
        print(f"sample {m['route']['sample']} ({m['route']['pressure'] / 1e6:g} MPa): union "
              f"porosity {m['porosity']:.4f} (Monte Carlo {m['porosity_union']:.4f} +- "
              f"{m['porosity_union_error']:.4f}), sum of spheres {m['porosity_sum']:.4f}, layer "
              f"{m['growth']['delta'] * 1e6:.4f} um, {packing.n} particles")
    print("time: " + ", ".join(f"{key} {value:.1f} s" for key, value in timings.items()))
    if shipped is not None:
        same = len(snapshots) == len(shipped) and all(
            same_snapshot(a, b) for a, b in zip(snapshots, shipped, strict=True))
        print("identical to the shipped mass-conserving snapshots" if same else
              "DIFFERENT from the shipped mass-conserving snapshots")
        _explain(same, MASS_CONSERVING_ENVIRONMENT)
        return 0 if same else 1
    return 0


def run(args: argparse.Namespace) -> int:
    """``refdem generate``: exit status 1 on a ``--check`` mismatch.

    Refuses (``FileExistsError``) before computing anything when an output
    file exists and ``--force`` is not given.
    """
    if args.mass_conserving:
        return _run_mass_conserving(args)
    recipe = _recipe(args)
    names = [LOOSE_FILE, *SNAPSHOT_FILES][: 1 + len(recipe["porosities"])]
    _existing(args, names)
    # read before the run: --out may be the shipped files' own folder (with --force)
    shipped = [paper_loose(), *paper_snapshots()] if args.check else None
    timings: dict[str, float] = {}
    recorder = (None if args.trajectory is None else DumpRecorder(
        args.trajectory, every=args.trajectory_every, overwrite=args.force))
    with recorder if recorder is not None else contextlib.nullcontext():
        loose, snapshots = make_paper_snapshots(recipe, progress=None if args.quiet else text_bar(),
                                                timings=timings, record=recorder,
                                                record_every=args.trajectory_every)
    if recorder is not None:
        print(f"wrote {recorder.path} ({recorder.frames} frames)")
    paths = save(loose, snapshots, args.out, overwrite=args.force, formats=args.formats)
    for path in paths:
        print(f"wrote {path}")
    for packing in snapshots:
        m = packing.metadata
        print(f"porosity {m['porosity']:.4f} (union {m['porosity_union']:.4f}), {packing.n} "
              f"particles, step {m['step']}")
    print("time: " + ", ".join(f"{key} {value:.1f} s" for key, value in timings.items()))
    if shipped is not None:
        same = len(snapshots) == 4 and all(
            a == b for a, b in zip([loose, *snapshots], shipped, strict=True))
        print("identical to the shipped snapshots" if same else
              "DIFFERENT from the shipped snapshots")
        _explain(same, SHIPPED_ENVIRONMENT)
        return 0 if same else 1
    return 0


def _explain(same: bool, shipped: str) -> None:
    """The arithmetic of this run, and why another CPU gives other bits (docs/samples.md)."""
    print(f"this run's arithmetic: {environment_line()}")
    if not same:
        print(f"refdem: note: the shipped files were made on {shipped}; the hot press's dot "
              "products, 3 x 3 inverses and numpy's SIMD powers round differently on another "
              "CPU or BLAS kernel, and a thousand press steps carry one ulp to another landing "
              "step (refdem.samples.platform)", file=sys.stderr)


