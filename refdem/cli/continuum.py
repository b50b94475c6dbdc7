"""``refdem continuum FILE --voxel ...``: the continuum value of a packing from the command line.

:func:`add_continuum_parser` adds the sub-command to an ``argparse``
sub-parser collection; :func:`run_continuum` runs it and returns the exit
status.  One voxel size gives one solve; three or more give a resolution
study extrapolated to zero voxel size.  The packing options are those of
``refdem conductivity`` (the file, ``--format``, ``--length-unit``,
``--timestep``/``--frame``, ``--cylinder``/``--box``, ``--clip``; the same
parser code, :func:`refdem.cli.options.add_packing_options` without the network
models' options), and so are the
solid's (``--neck`` with its default, ``--no-correction``: the continuum
solves the solid the network models, the union of the spheres with each
contact's neck fill; ``--neck geometric`` is the union alone) and
``--conductivity``, ``--axis``, ``--voltage``, ``--rtol``; ``--region`` solves a
part of the domain (necks of the whole packing), as ``conductivity --region``
does.  Lengths on the command line are in ``--length-unit``.

``--json`` has the keys of ``refdem conductivity --json``: ``value`` is the
electrode-to-electrode value, ``value_interior`` the interior estimator
(extrapolated, for a study), with ``refdem_version``, the solid, the domain,
``bounds`` and ``warnings`` (a value above a bound of a porous body at the
voxelised solid's porosity).
"""

from __future__ import annotations

import argparse

from ..continuum.effective import effective_conductivity
from ..continuum.study import resolution_study
from ..errors import InputError, RefdemError
from ..geometry.domain import describe_domain
from ..geometry.packing import Box
from ..io.tables import dumps, provenance
from ..models.bounds import bound_warnings, porosity_bounds
from .messages import error_line
from .options import add_packing_options, integer, load, number, refuse_periodic, warn

__all__ = ["add_continuum_parser", "run_continuum"]

_AXES = {"x": 0, "y": 1, "z": 2}
#: The continuum's target relative accuracy by default (its CG rule; the networks' is 1e-10).
CONTINUUM_RTOL = 1e-6


def add_continuum_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``continuum`` sub-command to ``subparsers`` (from ``add_subparsers()``)."""
    parser = subparsers.add_parser(
        "continuum", help="continuum kappa_eff of the packing's solid on a voxel grid",
        description=__doc__.splitlines()[0])
    add_packing_options(parser, model=False, rtol=CONTINUUM_RTOL)
    grid = parser.add_argument_group("grid")
    grid.add_argument("--voxel", type=number, nargs="+", required=True, metavar="EDGE",
                      help="voxel edge(s) in the file's unit; three or more run a resolution "
                           "study extrapolated to zero voxel size")
    grid.add_argument("--supersample", type=integer, default=1,
                      help="sample points per voxel edge (1: voxel-centre inclusion)")
    grid.add_argument("--window", nargs=2, type=number, metavar=("LOWER", "UPPER"),
                      help="interior window along the axis, file units (default: the "
                           "central half)")
    grid.add_argument("--region", nargs=6, type=number, default=None,
                      metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
                      help="solve in this sub-volume of the domain (file units; spheres "
                           "clipped to it, necks of the whole packing), as 'refdem "
                           "conductivity --region'; default: the whole domain")
    parser.add_argument("--periodic", default="auto", metavar="AXES",
                        help="'auto' (a dump's box bounds) or 'none': the continuum solves "
                             "between electrode planes, so a periodic packing is refused "
                             "unless --periodic none solves its box with walls")
    parser.add_argument("--json", action="store_true",
                        help="print JSON instead of text: the keys of 'refdem conductivity "
                             "--json' (value: electrode to electrode; value_interior)")
    parser.set_defaults(run=run_continuum)
    return parser


def _warnings(values: dict[str, tuple[float, float]], porosity: float, conductivity: float
              ) -> tuple[dict[str, float | None], list[str]]:
    """The bounds at the voxelised solid's porosity and the lines of the values above them.

    ``values``: what -> (value [S/m], its relative accuracy [-]).  The porosity
    is exact (the voxels counted), so a value is flagged when it exceeds a
    bound by more than its accuracy (the solve's rtol, or an extrapolation's
    error): a prism of solid conducts exactly the parallel bound.
    """
    bounds = porosity_bounds((porosity, 0.0), conductivity)
    lines = []
    for what, (value, accuracy) in values.items():
        lines += bound_warnings(value * (1 - accuracy), bounds, what=what,
                                solid="the voxelised solid")
    return bounds, lines


def run_continuum(args: argparse.Namespace) -> int:
    """Run the ``continuum`` sub-command; return the exit status (2 on an error, in one line)."""
    try:
        return _run(args)
    except RefdemError as error:
        error_line(error, [flag for action in add_continuum_parser(
            argparse.ArgumentParser().add_subparsers())._actions for flag in action.option_strings])
        return 2


def _run(args: argparse.Namespace) -> int:
    packing, warnings, facts = load(args)
    refuse_periodic(packing, args.periodic, "the continuum solves between electrode planes")
    unit = facts["length_unit_factor"]
    # --box and --cylinder give the domain (load()); --region a part of it
    region = None if args.region is None else Box([v * unit for v in args.region[:3]],
                                                   [v * unit for v in args.region[3:]])
    options = dict(
        conductivity=args.conductivity, axis=_AXES[args.axis], box=region,
        neck=None if args.neck == "geometric" else args.neck, correction=not args.no_correction,
        supersample=args.supersample, rtol=args.rtol, voltage=args.voltage,
        window=None if args.window is None else tuple(v * unit for v in args.window))
    voxels = [v * unit for v in args.voxel]
    head = provenance(
        model="continuum", model_parameters={"supersample": args.supersample},
        neck=args.neck, correction=not args.no_correction, grain_boundary=None,
        solver="amg-cg (smoothed_aggregation)", domain=describe_domain(packing),
        region=None if region is None else {"lower": region.lower.tolist(),
                                            "upper": region.upper.tolist()},
        source=str(packing.metadata.get("source", "bundled demo packing")),
        solid=("union of the spheres" if options["neck"] is None else
               f"union of the spheres with {args.neck} neck fills"), **facts)
    if len(voxels) >= 3:
        study = resolution_study(packing, voxels=voxels, **options)
        last = study.results[-1]
        bounds, lines = _warnings(
            {"kappa_eff (continuum, extrapolated)": (
                study.electrodes.value, max(args.rtol, study.electrodes.error / study.electrodes.value)),
             "kappa_interior (continuum, extrapolated)": (
                study.value, max(args.rtol, study.error / study.value))},
            study.porosity.value, study.conductivity)
        out = {**head, "value": study.electrodes.value, "value_error": study.electrodes.error,
               "value_interior": study.value, "value_interior_error": study.error,
               "relative": study.electrodes.value / study.conductivity,
               "relative_interior": study.relative, "order": study.order,
               "order_interior": study.order, "order_electrodes": study.electrodes.order,
               "asymptotic": study.asymptotic, "note": study.interior.note,
               "porosity": study.porosity.value, "conductivity": study.conductivity,
               "axis": last.axis, "levels": [_summary(r) for r in study.results]}
        text = str(study)
    elif len(voxels) == 1:
        result = effective_conductivity(packing, voxel=voxels[0], **options)
        bounds, lines = _warnings({"kappa_eff (continuum)": (result.value_electrodes, args.rtol),
                                   "kappa_interior (continuum)": (result.value, args.rtol)},
                                  result.porosity, result.conductivity)
        out, text = {**head, **_summary(result)}, str(result)
    else:
        raise InputError("give one voxel size, or three or more for a resolution study")
    warnings += lines
    out.update(bounds=bounds, warnings=warnings)
    warn(warnings)
    if args.json:
        print(dumps(out, indent=1, sort_keys=True))
    else:
        print(f"refdem {head['refdem_version']}: {head['source']}")
        print(text)
        print(f"upper bounds            Hashin-Shtrikman {bounds['hashin_shtrikman_upper']:.4e} "
              f"S/m, bulk {bounds['bulk']:.4e} S/m (porosity {bounds['porosity']:.4f}, the "
              "voxelised solid)")
    return 0


def _summary(result) -> dict:
    """One solve's facts under the names of ``refdem conductivity --json``."""
    return {"value": result.value_electrodes, "value_interior": result.value,
            "relative": result.relative_electrodes, "relative_interior": result.relative,
            "conductivity": result.conductivity, "porosity": result.porosity,
            "voxel": result.voxel, "shape": list(result.shape), "axis": result.axis,
            "interior_window": list(result.window), "length": result.length,
            "area": result.area, "voltage": result.voltage, "current": result.current,
            "current_top": result.current_top, "current_bottom": result.current_bottom,
            "conservation": result.conservation, "iterations": result.solver.iterations,
            "energy_error": result.solver.energy_error,
            "interior_change": result.solver.interior_change,
            "n_unknowns": result.solver.n_unknowns, "n_removed_voxels": result.n_removed_voxels,
            "seconds": result.seconds, "peak_rss": result.peak_rss}
