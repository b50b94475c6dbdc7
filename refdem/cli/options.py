"""The options every subcommand that reads a packing shares, and how they become a packing.

:func:`add_packing_options` adds them (file, format, unit, frame, domain,
model, solver), with keyword arguments for what a subcommand takes
differently (several files, ``--axis all``); :func:`load` reads the packing
they describe and gives it its domain: ``--cylinder``/``--box`` if given,
else the file's, with a cylinder inferred where the spheres fill one
(:func:`refdem.geometry.domain.infer_domain`); :func:`model_options` turns
the model options into keyword arguments of
:func:`refdem.effective_conductivity`.  Every length on the command line is
in the file's unit (``--length-unit``).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import io as refdem_io
from ..data import demo_packing
from ..data.experiment import BULK_CONDUCTIVITY
from ..errors import DomainError, InputError, UnsupportedError
from ..geometry.domain import describe_domain, domain_line, infer_domain, outside_domain
from ..geometry.electrodes import layers
from ..geometry.packing import Box, Cylinder, Packing
from ..geometry.periodic import periodic_axes
from ..models.base import DEFAULT_RTOL
from ..models.conductance import GrainBoundary
from ..models.registry import names, resolve
from ..solvers.solution import DEFAULT_VOLTAGE
from .messages import flag_vocabulary

__all__ = ["AXES", "NEGATIVE_NUMBER", "add_packing_options", "grain_boundary_option", "integer",
           "load", "model_options", "number", "solver_names", "warn"]

AXES = {"x": 0, "y": 1, "z": 2}

#: A negative number as the command line writes one (``-3.5e-5``, ``-.5``, ``-2``):
#: argparse's own pattern knows no exponent, so it took ``-3.5e-5`` for an option.
NEGATIVE_NUMBER = re.compile(r"^-(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$")
_INTEGER = re.compile(r"^[+-]?\d+$")


def number(text: str) -> float:
    """An argparse ``type``: a finite plain decimal, read as files are (:func:`refdem.io.parse_decimal`)."""
    try:
        value = refdem_io.parse_decimal(text)
    except InputError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def integer(text: str) -> int:
    """An argparse ``type``: an integer in plain digits (no ``1_0``, no ``1e3``)."""
    if not _INTEGER.match(text.strip()):
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer")
    return int(text)


def column_map(text: str) -> dict[str, str]:
    """An argparse ``type``: ``KEY=NAME,...`` read by :func:`refdem.io.parse_columns`."""
    try:
        return refdem_io.parse_columns(text)
    except InputError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def warn(lines: Sequence[str], flags: Sequence[str] | None = None) -> None:
    """Print each line as ``refdem: warning: ...`` on stderr, in the command line's words.

    ``flags``: the subcommand's options (:func:`refdem.cli.messages.flag_vocabulary`).
    """
    for line in lines:
        print(f"refdem: warning: {flag_vocabulary(line, flags)}", file=sys.stderr)


def solver_names() -> list[str]:
    """Every ``--solver`` some registered model accepts, "auto" first."""
    found: list[str] = []
    for name in names():
        found += [method for method in resolve(name).methods if method not in found]
    return found


def add_packing_options(parser: argparse.ArgumentParser, *, files: str = "one",
                        axis_all: bool = False, model: bool = True,
                        rtol: float = DEFAULT_RTOL) -> None:
    """Add the packing, model and solver options to a subcommand's parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    files : {"one", "many"}
        One optional packing file (default: the bundled demo packing) with
        ``--timestep``, ``--frame`` and ``--clip``, or one or more files
        (every frame of a dump: ``refdem trajectory``).
    axis_all : bool
        Whether ``--axis`` also takes "all" (the tensor).
    model : bool
        Whether the network models' options come too (``--particle-law``,
        ``--grain-boundary``, ``--electrode-layer``, ``--solver``); the
        continuum has none of them.
    rtol : float
        The default of ``--rtol`` [-].
    """
    if files == "one":
        parser.add_argument("file", nargs="?", default=None,
                            help="packing file (.csv, .dump/.lammpstrj, .txt/.yade, .vtu/.vtk, "
                                 ".npz); default: the bundled demo packing")
    else:
        parser.add_argument("file", nargs="+",
                            help="dumps (every frame) or packing files (one frame each), in order")
    parser.add_argument("--format", default=None, help="file format if the extension is not enough")
    parser.add_argument("--length-unit", default=None,
                        help="unit of every length in the file and on this command line "
                             "(--cylinder, --box, --electrode-layer, --grain-boundary): m, mm, "
                             "um, nm or metres per unit (default: the unit a CSV header states, "
                             "else m)")
    parser.add_argument("--columns", type=column_map, default=None, metavar="KEY=NAME,...",
                        help="CSV: the header names of x, y, z and the size, e.g. "
                             "x=X_mm,y=Y_mm,z=Z_mm,d=D_mm (keys x, y, z and r/radius or "
                             "d/diameter, halved); a unit in the names (X_mm, 'x [mm]', "
                             "'x (mm)') is the file's unit. Without it the header must name x, "
                             "y, z and r, radius, d or diameter, each with or without such a unit")
    if files == "one":
        frames = parser.add_mutually_exclusive_group()
        frames.add_argument("--timestep", type=integer, default=None,
                            help="LAMMPS/LIGGGHTS dump: the frame with this ITEM: TIMESTEP. A "
                                 "dump with several frames needs --timestep or --frame (refused "
                                 "otherwise, listing its timesteps)")
        frames.add_argument("--frame", type=integer, default=None, metavar="INDEX",
                            help="LAMMPS/LIGGGHTS dump: the frame at this position, 0 the first, "
                                 "-1 the last")
    domain = parser.add_mutually_exclusive_group()
    domain.add_argument("--cylinder", nargs=3, type=number, metavar=("RADIUS", "ZMIN", "ZMAX"),
                        help="domain: cylinder along z centred on x = y = 0")
    domain.add_argument("--box", nargs=6, type=number,
                        metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"), help="domain: a box")
    if files == "one":
        parser.add_argument("--clip", action="store_true",
                            help="drop the particles that lie entirely outside the domain (and "
                                 "say how many); without it such a packing is refused. Particles "
                                 "that cross the domain's surface are kept")
    physics = parser.add_argument_group("model")
    physics.add_argument("--conductivity", type=number, default=BULK_CONDUCTIVITY,
                         help="bulk conductivity [S/m] (default: NiAl, 9.8e5)")
    physics.add_argument("--neck", choices=["constant_volume", "coble", "geometric"],
                         default="constant_volume",
                         help="neck rule (geometric: the intersection circle, the union of spheres)")
    physics.add_argument("--no-correction", action="store_true",
                         help="skip the grain-boundary-fraction correction")
    if model:
        physics.add_argument("--grain-boundary", nargs=2, type=number,
                             metavar=("THICKNESS", "FACTOR"),
                             help="grain-boundary layer: thickness in the file's length unit "
                                  "(--length-unit; refused if thicker than the smallest "
                                  "particle radius) and conductivity factor [-]")
        physics.add_argument("--particle-law", choices=list(names()), default="hemisphere",
                             help="the model: Eq. 19 (1.08 pi kappa a), 4 kappa a, the FEM "
                                  "table, the multicontact star network, or the exact "
                                  "multicontact model (every feature takes every model; "
                                  "refdem.models)")
    physics.add_argument("--axis", choices=[*sorted(AXES), *(["all"] if axis_all else [])],
                         default="z",
                         help="direction of the current" + ("; 'all': the tensor (x, y and z)"
                                                            if axis_all else ""))
    physics.add_argument("--voltage", type=number, default=DEFAULT_VOLTAGE,
                         help="top electrode potential [V] (default 3.5e-5)")
    if files == "one" and model:
        physics.add_argument("--electrode-layer", type=number, default=None, metavar="THICKNESS",
                             help="electrodes: particles within THICKNESS (file units) of the "
                                  "planes (default: the particles that touch a plane or come "
                                  "within 0.05 median diameters of the outermost surface)")
    solving = parser.add_argument_group("solver")
    if model:
        solving.add_argument("--solver", default="auto", choices=solver_names(),
                             help="a method the model accepts ('petsc': on the ranks of mpiexec)")
    solving.add_argument("--rtol", type=number, default=rtol,
                         help="target relative accuracy of kappa_eff (iterative solvers)")


def check_between_electrodes(periodic: str) -> None:
    """Refuse a ``--periodic`` other than 'auto' or 'none' (a command that solves between planes)."""
    if periodic not in ("auto", "none"):
        raise InputError(f"--periodic takes 'auto' or 'none' here, got {periodic!r}")


def refuse_periodic(packing: Packing, periodic: str, doing: str) -> None:
    """Refuse a periodic packing for a command that ``doing`` between electrode planes."""
    check_between_electrodes(periodic)
    axes = periodic_axes(packing, periodic)
    if any(axes):
        letters = "".join(a for a, p in zip("xyz", axes, strict=True) if p)
        raise UnsupportedError(
            f"the packing is periodic along {letters} (its box bounds say pp): {doing}; give "
            "--periodic none to solve its box with walls, or use 'refdem conductivity' "
            "(homogenisation)")


def load(args: argparse.Namespace) -> tuple[Packing, list[str], dict[str, Any]]:
    """The packing the options describe, its warnings and what JSON should say about it.

    The domain is ``--cylinder`` or ``--box`` when given; else the file's,
    where a file without a domain (CSV, YADE) or with a box only (a dump)
    gets the cylinder its spheres fill, if they fill one
    (:func:`refdem.geometry.domain.infer_domain`, the rule of ``refdem
    trajectory --domain auto`` with a slack tied to the particle size).  An
    inferred domain is named in a warning line; ``facts["domain_source"]``
    ("given" or "inferred") and ``facts["domain_how"]``
    (:func:`refdem.geometry.domain.describe_domain`) say where the domain
    came from (the result's summary has the domain itself).
    """
    if args.file is None:
        if args.timestep is not None or args.frame is not None:
            raise InputError("--timestep and --frame select a frame of a LAMMPS/LIGGGHTS dump; "
                             "give the dump file")
        if args.columns is not None:
            raise InputError("--columns maps the columns of a CSV file; give the file")
        packing = demo_packing()
    else:
        options = {}
        if args.timestep is not None:
            options["timestep"] = args.timestep
        if args.frame is not None:
            options["frame"] = args.frame
        if args.columns is not None:
            options["columns"] = args.columns
        if args.length_unit is not None:
            options["length_unit"] = args.length_unit
        packing = refdem_io.read_packing(args.file, format=args.format, **options)
    # the unit of the command line's lengths: the one given, else the file's (a CSV header's)
    unit_name = args.length_unit or packing.metadata.get("header_unit") or "m"
    # (not metadata["length_unit"]: an npz written from a CSV in mm keeps it, in metres)
    unit = refdem_io.length_unit_factor(unit_name)
    args.length_unit = unit_name
    if args.cylinder is not None:
        radius, z_min, z_max = (value * unit for value in args.cylinder)
        packing = infer_domain(packing.with_domain(Cylinder(radius, z_min, z_max)),
                               given="--cylinder")
    elif args.box is not None:
        corners = np.array(args.box) * unit
        packing = infer_domain(packing.with_domain(Box(corners[:3], corners[3:])), given="--box")
    else:
        periodic = any(periodic_axes(packing, getattr(args, "periodic", "auto")))
        packing = infer_domain(packing, periodic=periodic)
    warnings: list[str] = []
    if packing.metadata["domain_source"] == "inferred":
        warnings.append(f"domain inferred: {domain_line(describe_domain(packing))}; give "
                        "--cylinder or --box to choose another")
    facts: dict[str, Any] = {"length_unit": unit_name, "length_unit_factor": unit,
                             "n_outside_domain": 0}
    outside = outside_domain(packing)
    if outside.any():
        count = int(outside.sum())
        where = ("the file's domain" if args.cylinder is None and args.box is None
                 else "--cylinder" if args.cylinder is not None else "--box")
        if not args.clip:
            first = int(np.flatnonzero(outside)[0])
            raise DomainError(
                f"{count} of {packing.n} particles lie entirely outside the domain ({where}; first: "
                f"particle {first} at {np.array2string(packing.centers[first] / unit, precision=6)} "
                f"{args.length_unit}): they would conduct while the cross-section leaves them "
                "out; give a domain that holds them, or --clip to drop them")
        if count == packing.n:
            raise DomainError(f"no particle reaches into the domain ({where})")
        warnings.append(f"--clip: dropped {count} of {packing.n} particles that lie entirely "
                        f"outside the domain ({where})")
        packing = packing.subset(~outside)
        facts["n_outside_domain"] = count
    warnings += refdem_io.plausibility_warnings(packing)
    described = describe_domain(packing)
    facts.update(domain_source=described["source"], domain_how=described["how"])
    return packing, warnings, facts


def grain_boundary_option(args: argparse.Namespace, packing: Packing | None, unit: float
                          ) -> tuple[GrainBoundary | None, dict[str, Any] | None]:
    """The layer of ``--grain-boundary THICKNESS FACTOR`` (THICKNESS in the file's unit).

    Returns the layer (None without the option) and its facts for ``--json``
    (SI). Shared by every command that takes the option, so that its unit is
    the same everywhere. Without a ``packing`` (a trajectory, read frame by
    frame) the radius check is left to each frame's :func:`refdem.models.conductance.check_layer`.

    Raises
    ------
    InputError
        If the thickness exceeds the smallest particle radius (a unit slip).
    """
    if args.grain_boundary is None:
        return None, None
    thickness, factor = args.grain_boundary
    layer = GrainBoundary(thickness=thickness * unit, factor=factor)
    smallest = float(np.min(packing.radii)) if packing is not None else math.inf
    if layer.thickness > smallest:
        raise InputError(f"--grain-boundary thickness {thickness:g} {args.length_unit} "
                         f"(= {layer.thickness:.4g} m) is larger than the smallest particle "
                         f"radius {smallest / unit:.4g} {args.length_unit}; it is in the "
                         "file's unit (--length-unit)")
    return layer, {"thickness": layer.thickness, "factor": layer.factor,
                   "thickness_unit": "m (given in the file's unit, --length-unit)"}


def model_options(args: argparse.Namespace, packing: Packing | None, unit: float
                  ) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Keyword arguments of :func:`refdem.effective_conductivity` for the model options.

    Returns them (the conductivity, neck, correction, grain boundary, model,
    voltage, solver and rtol) and the grain boundary's facts for ``--json``.
    """
    layer, layer_facts = grain_boundary_option(args, packing, unit)
    return ({"conductivity": args.conductivity, "neck": args.neck,
             "correction": not args.no_correction, "grain_boundary": layer,
             "particle_law": resolve(args.particle_law), "voltage": args.voltage,
             "solver": args.solver, "rtol": args.rtol}, layer_facts)


def electrode_option(args: argparse.Namespace, packing: Packing, unit: float, axis: int
                     ) -> tuple[np.ndarray, np.ndarray] | None:
    """The electrodes of ``--electrode-layer THICKNESS`` (file units), or None."""
    if getattr(args, "electrode_layer", None) is None:
        return None
    return layers(packing, thickness=args.electrode_layer * unit, axis=axis)
