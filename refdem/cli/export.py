"""``refdem export``: a VTU file for ParaView and/or a SPICE netlist of the solved packing.

The VTU carries the result's per-particle and per-contact fields for every
model (:meth:`refdem.Effective.point_data`: potentials, currents, Joule
power, and the body fields of the exact multicontact model); the SPICE
netlist needs a resistor-network model, and the model says so in one message
when it is not one.  Both files are complete before either is renamed into
place; nothing is written over without ``--overwrite``.  A periodic packing
(a dump's ``pp`` bounds) is refused in one line unless ``--periodic none``.
"""

from __future__ import annotations

import argparse
from typing import Any

from .. import io as refdem_io
from ..errors import InputError
from ..geometry.domain import describe_domain, domain_line
from ..models.registry import resolve
from .conductivity import solve
from .options import add_packing_options, check_between_electrodes, load, refuse_periodic, warn

__all__ = ["add_parser", "run"]


def add_parser(commands: Any) -> argparse.ArgumentParser:
    """Register ``refdem export`` on the subcommands of ``refdem``."""
    parser = commands.add_parser("export", help="write VTU (ParaView) and/or a SPICE netlist")
    add_packing_options(parser)
    parser.add_argument("--vtu", default=None,
                        help="VTU file with potentials, currents (and the body fields of the "
                             "exact multicontact model)")
    parser.add_argument("--spice", default=None,
                        help="SPICE netlist for ngspice (resistor-network models)")
    parser.add_argument("--overwrite", action="store_true", help="replace existing output files")
    parser.add_argument("--periodic", default="auto", metavar="AXES",
                        help="'auto' (a dump's box bounds) or 'none': the export solves "
                             "between electrodes, so a periodic packing is refused unless "
                             "--periodic none solves its box with walls")
    parser.set_defaults(run=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """``refdem export``: solve, then write the files (all or nothing)."""
    if args.vtu is None and args.spice is None:
        raise InputError("nothing to export: give --vtu FILE and/or --spice FILE")
    inputs = [args.file] if args.file is not None else []
    if args.spice is not None:
        resolve(args.particle_law).resistor_network()  # refused before any work
    targets = [path for path in (args.vtu, args.spice) if path is not None]
    # Refused targets cost nothing: checked before the packing is read.
    refdem_io.check_output_targets(targets, overwrite=args.overwrite, inputs=inputs)
    check_between_electrodes(args.periodic)  # before the packing is read
    packing, warnings, facts = load(args)
    refuse_periodic(packing, args.periodic,
                    "export writes the fields of a solve between electrodes")
    result = solve(args, packing, facts)
    warnings += result.warnings
    scene = result.scene
    outputs = []
    if args.vtu is not None:
        def vtu(temporary: str) -> None:
            refdem_io.write_vtu(temporary, packing, point_data=result.point_data(),
                                contacts=scene.contacts.pairs, contact_data=result.contact_data(),
                                overwrite=True)
        outputs.append((args.vtu, vtu))
    if args.spice is not None:
        def spice(temporary: str) -> None:
            keep = scene.active_contacts
            active = scene.reduction.active
            refdem_io.write_spice(temporary, scene.contacts.pairs[keep],
                                  result.conductances[keep], top=scene.top[active[scene.top]],
                                  bottom=scene.bottom[active[scene.bottom]],
                                  voltage=result.voltage, overwrite=True)
        outputs.append((args.spice, spice))
    # All or nothing: both files are complete before either is renamed into place.
    written = refdem_io.write_outputs(outputs, overwrite=args.overwrite, inputs=inputs)
    warn(warnings)
    for path in written:
        print(f"wrote {path}")
    print(f"effective conductivity {result.value:.6e} S/m")
    print(f"domain {domain_line(describe_domain(packing))}")
    return 0
