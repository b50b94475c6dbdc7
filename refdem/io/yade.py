"""YADE ``export.text`` / ``export.textExt`` sphere files (``#format x_y_z_r``)."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import FileFormatError
from ..packing import Domain, Packing
from ._common import PathLike, _packing, _read_text, _table, length_unit_factor

__all__ = ["read_yade"]

# format name -> (index of the id column or None, index of x, number of columns or None)
_YADE_LAYOUTS: Mapping[str, tuple[int | None, int, int | None]] = {
    "x_y_z_r": (None, 0, 4),
    "x_y_z_r_matid": (None, 0, 5),
    "id_x_y_z_r_matid": (0, 1, 6),
    "x_y_z_r_attrs": (None, 0, None),
}


def read_yade(path: PathLike, *, length_unit: float | str = 1.0,
              domain: Domain | None = None) -> Packing:
    """Read a YADE ``export.text`` / ``export.textExt`` sphere file.

    The first line is ``#format <name>``; the data rows are whitespace
    separated and later ``#`` lines are comments.  Supported names:
    ``x_y_z_r`` (4 columns), ``x_y_z_r_matId`` (5; the material id is
    ignored), ``id_x_y_z_r_matId`` (6; ids kept in ``metadata['ids']``, file
    order kept) and ``x_y_z_r_attrs`` (4 or more; the attributes are ignored).

    Parameters
    ----------
    path : str or os.PathLike
        The text file; it is only read.
    length_unit : float or str
        Length of one file unit (YADE works in SI: 1.0) [m].
    domain : Cylinder or Box, optional
        The container, already in metres [m].

    Returns
    -------
    Packing
        Centres and radii [m]; ``metadata`` has ``source``, ``format``
        (``"yade"``), ``yade_format`` and ``length_unit`` [m].

    Raises
    ------
    FileFormatError
        No or another ``#format`` line (naming what was found), rows with the
        wrong number of values (with the line number), non-numeric values.
    NonFiniteError, RadiusError, EmptyPackingError
        From :class:`Packing`.
    """
    unit = length_unit_factor(length_unit)
    where = os.fspath(path)
    lines = _read_text(path).splitlines()
    if not lines or not "".join(lines).strip():
        raise FileFormatError(f"{where} is empty; a YADE file starts with '#format x_y_z_r'")
    match = re.fullmatch(r"#\s*format\s+(\S+)", lines[0].strip())
    if match is None:
        raise FileFormatError(f"{where}, line 1: expected '#format x_y_z_r', found "
                              f"{lines[0].strip()[:60]!r}")
    name = match.group(1)
    if name.lower() not in _YADE_LAYOUTS:
        raise FileFormatError(f"{where}, line 1: unsupported YADE format {name!r}; supported: "
                              "x_y_z_r, x_y_z_r_matId, id_x_y_z_r_matId, x_y_z_r_attrs")
    id_column, x_column, width = _YADE_LAYOUTS[name.lower()]
    texts: list[str] = []
    numbers: list[int] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if line and not line.startswith("#"):
            texts.append(line)
            numbers.append(number)
    if width is None:
        width = max(len(texts[0].split()), 4) if texts else 4
    columns = [x_column + k for k in range(4)] + ([id_column] if id_column is not None else [])
    names = ["x", "y", "z", "r", "id"][:len(columns)]
    values = _table(where, texts, numbers, width, columns, names,
                    f"format {name} expects {width} values, found {{found}}: truncated or "
                    "ragged row")
    metadata: dict[str, Any] = {"source": where, "format": "yade", "yade_format": name,
                                "length_unit": unit}
    if id_column is not None:
        ids = values[:, 4].astype(np.int64)
        ids.flags.writeable = False
        metadata["ids"] = ids
    return _packing(where, values[:, :3] * unit, values[:, 3] * unit, domain, metadata, numbers)
