"""Comma-separated tables of spheres: :func:`read_csv` and :func:`write_csv`."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from ..errors import FileFormatError
from ..packing import Domain, Packing
from ._common import (
    PathLike,
    _atomic_write,
    _packing,
    _read_text,
    _require_packing,
    _table,
    length_unit_factor,
)

__all__ = ["read_csv", "write_csv"]

_RADIUS_NAMES = ("radius", "r")
_DIAMETER_NAMES = ("diameter", "d")


def _size_column(names: Sequence[str]) -> tuple[int, float] | None:
    """Return the index of the radius (factor 1) or diameter (factor 1/2) column."""
    for candidates, factor in ((_RADIUS_NAMES, 1.0), (_DIAMETER_NAMES, 0.5)):
        for candidate in candidates:
            if candidate in names:
                return names.index(candidate), factor
    return None


def read_csv(path: PathLike, *, length_unit: float | str = 1.0,
             domain: Domain | None = None) -> Packing:
    """Read a comma-separated table of spheres.

    The first line that is neither blank nor a ``#`` comment is the header.
    It must name ``x``, ``y``, ``z`` and a size column: ``r`` or ``radius``
    (a radius), else ``d`` or ``diameter`` (a diameter, halved); names are
    case-insensitive, a radius column wins over a diameter column, other
    columns are ignored.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file; it is only read.
    length_unit : float or str
        Length of one file unit [m], or a name of :data:`LENGTH_UNITS`
        (``"m"``, ``"cm"``, ``"mm"``, ``"um"``, ``"nm"``, ...; e.g. ``1e-6``
        or ``"um"`` for micrometres) [m].
    domain : Cylinder or Box, optional
        The container, already in metres (not scaled by ``length_unit``) [m].

    Returns
    -------
    Packing
        Centres and radii [m]; ``metadata`` has ``source``, ``format``
        (``"csv"``), ``length_unit`` [m], ``columns`` and ``size_column``.

    Raises
    ------
    FileFormatError
        Unreadable file, no header, a missing column, a row with the wrong
        number of fields (with its line number) or a non-numeric value.
    NonFiniteError, RadiusError, EmptyPackingError
        From :class:`Packing`: NaN/inf values, radii <= 0, no data rows.
    """
    unit = length_unit_factor(length_unit)
    where = os.fspath(path)
    text = _read_text(path)
    header: list[str] | None = None
    header_line = 0
    texts: list[str] = []
    lines: list[int] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if header is None:
            header = [field.strip().strip("\"'") for field in line.split(",")]
            header_line = number
        else:
            texts.append(line)
            lines.append(number)
    if header is None:
        raise FileFormatError(f"{where} is empty: no header line naming the columns x, y, z, r")
    names = [name.lower() for name in header]
    if all(_is_number(name) for name in names):
        raise FileFormatError(
            f"{where}, line {header_line}: expected a header naming the columns (x, y, z, r), "
            f"found numbers {header}"
        )
    hint = " (read_csv splits on commas)" if len(header) == 1 else ""
    missing = [axis for axis in ("x", "y", "z") if axis not in names]
    if missing:
        raise FileFormatError(
            f"{where}: no column {', '.join(missing)} in the header (line {header_line}); "
            f"header found: {header}{hint}"
        )
    size = _size_column(names)
    if size is None:
        raise FileFormatError(
            f"{where}: no radius column (r, radius) or diameter column (d, diameter) in the "
            f"header (line {header_line}); header found: {header}{hint}"
        )
    columns = [names.index(axis) for axis in ("x", "y", "z")] + [size[0]]
    values = _table(where, texts, lines, len(header), columns, [header[j] for j in columns],
                    f"expected {len(header)} comma-separated values (header at line "
                    f"{header_line}), found {{found}}: truncated or ragged row", delimiter=",")
    metadata = {"source": where, "format": "csv", "length_unit": unit,
                "columns": tuple(header), "size_column": header[size[0]]}
    return _packing(where, values[:, :3] * unit, values[:, 3] * (size[1] * unit), domain,
                    metadata, lines)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def write_csv(path: PathLike, packing: Packing, *, length_unit: float | str = 1.0,
              overwrite: bool = False) -> None:
    """Write a packing as CSV (``x,y,z,r``) that :func:`read_csv` reads back.

    Values are written with ``repr`` (shortest round-tripping decimal), so
    ``read_csv(path, length_unit=length_unit)`` returns the same floats up
    to the rounding of one division and one multiplication by the unit.  The
    domain and metadata are not stored.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file.
    packing : Packing
        The spheres [m].
    length_unit : float or str
        Length of one file unit, as in :func:`read_csv` [m].
    overwrite : bool
        Replace an existing file; without it an existing file is an error.

    Raises
    ------
    FileExistsError
        ``path`` exists and ``overwrite`` is false (the file is untouched).
    """
    _require_packing(packing)
    unit = length_unit_factor(length_unit)
    table = np.column_stack([packing.centers / unit, packing.radii / unit])

    def write(target: str) -> None:
        with open(target, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(f"# refdem packing: {len(packing)} spheres, lengths in units of "
                         f"{unit!r} m\nx,y,z,r\n")
            handle.writelines(",".join(map(repr, row)) + "\n" for row in table.tolist())

    _atomic_write(path, write, overwrite=overwrite)
