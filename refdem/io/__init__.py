"""Read packings from DEM output files and write results for other tools.

Readers return a :class:`~refdem.packing.Packing` in metres whose
``metadata`` holds at least ``source`` (the path) and ``format``:

- :func:`read_csv`: comma-separated table with a header naming x, y, z and
  a radius (``r``/``radius``) or diameter (``d``/``diameter``) column;
- :func:`read_lammps_dump`, :func:`read_lammps_dump_frames`: LAMMPS and
  LIGGGHTS text dumps (``ITEM:`` sections);
- :func:`read_yade`: YADE ``export.text``/``textExt`` files (``#format x_y_z_r``);
- :func:`read_vtk`: VTU/VTK (through meshio) with a point-data radius array;
- :func:`read_npz`: refdem's own compressed format (centres, radii, domain
  and metadata, exactly), written by :func:`write_npz`;
- :func:`read_packing`: dispatch on the extension or a format name.

Writers never overwrite an existing file unless ``overwrite=True`` and
write atomically (a temporary file in the same folder, then
:func:`os.replace`), so a failure never leaves a partial file:

- :func:`write_csv` (read back by :func:`read_csv`);
- :func:`write_npz` (read back by :func:`read_npz`, bit for bit);
- :func:`write_vtu` (particles and contacts for ParaView);
- :func:`write_spice` (a netlist that ``ngspice -b`` solves).

Files are only opened for reading; readers never modify them.  The format
decisions are listed in ``docs/io.md``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..errors import FileFormatError
from ..packing import Packing
from ._common import LENGTH_UNITS, PathLike, length_unit_factor
from .csv import read_csv, write_csv
from .lammps import read_lammps_dump, read_lammps_dump_frames
from .npz import read_npz, write_npz
from .spice import write_spice
from .vtk import read_vtk, write_vtu
from .yade import read_yade

__all__ = [
    "LENGTH_UNITS",
    "FORMATS",
    "length_unit_factor",
    "read_npz",
    "write_npz",
    "read_csv",
    "read_lammps_dump",
    "read_lammps_dump_frames",
    "read_yade",
    "read_vtk",
    "read_packing",
    "write_csv",
    "write_vtu",
    "write_spice",
]


# --------------------------------------------------------------------------- dispatch

#: Format names accepted by :func:`read_packing` and their readers.
FORMATS: Mapping[str, Callable[..., Packing]] = MappingProxyType({
    "csv": read_csv, "lammps": read_lammps_dump, "yade": read_yade, "vtk": read_vtk,
    "npz": read_npz,
})
_ALIASES = {"lammps_dump": "lammps", "liggghts": "lammps", "dump": "lammps", "vtu": "vtk"}
_EXTENSIONS = {".csv": "csv", ".dump": "lammps", ".lammpstrj": "lammps", ".liggghts": "lammps",
               ".txt": "yade", ".yade": "yade", ".vtu": "vtk", ".vtk": "vtk", ".npz": "npz"}


def read_packing(path: PathLike, *, format: str | None = None, **options: Any) -> Packing:
    """Read a packing, choosing the reader by ``format`` or by the extension.

    Parameters
    ----------
    path : str or os.PathLike
        The file; it is only read.
    format : str, optional
        ``"csv"``, ``"lammps"`` (aliases ``"lammps_dump"``, ``"liggghts"``,
        ``"dump"``), ``"yade"``, ``"vtk"`` (alias ``"vtu"``) or ``"npz"``.
        Without it the extension decides: ``.csv``; ``.dump``,
        ``.lammpstrj``, ``.liggghts``; ``.txt``, ``.yade``; ``.vtu``,
        ``.vtk``; ``.npz``.
    **options
        Passed to the reader (``length_unit``, ``domain``, ``timestep``, ...).

    Returns
    -------
    Packing
        As returned by the chosen reader [m].

    Raises
    ------
    FileFormatError
        Unknown format name or extension (listing the known ones), and
        whatever the reader raises.
    """
    where = os.fspath(path)
    if format is None:
        suffix = Path(where).suffix.lower()
        if suffix not in _EXTENSIONS:
            raise FileFormatError(
                f"{where}: unknown extension {suffix!r}; known: {sorted(_EXTENSIONS)}; or pass "
                f"format= one of {sorted(FORMATS)}")
        key = _EXTENSIONS[suffix]
    else:
        key = _ALIASES.get(str(format).lower(), str(format).lower())
        if key not in FORMATS:
            raise FileFormatError(f"{where}: unknown format {format!r}; known formats: "
                                  f"{sorted(FORMATS)} (aliases {sorted(_ALIASES)})")
    return FORMATS[key](path, **options)
