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

import contextlib
import dataclasses
import os
import re
import secrets
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .errors import ElectrodeError, FileFormatError, InputError, NonFiniteError, ShapeError
from .packing import Box, Domain, Packing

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

PathLike = str | os.PathLike

#: Length units accepted by name for ``length_unit`` [m per file unit].
LENGTH_UNITS: Mapping[str, float] = MappingProxyType({
    "m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "nm": 1e-9,
})

_RADIUS_NAMES = ("radius", "r")
_DIAMETER_NAMES = ("diameter", "d")


# --------------------------------------------------------------------------- helpers


def length_unit_factor(length_unit: float | str) -> float:
    """Return the metres per file unit for a number or a unit name [m]."""
    if isinstance(length_unit, str):
        key = length_unit.strip()
        if key not in LENGTH_UNITS:
            raise InputError(
                f"unknown length_unit {length_unit!r}; use a number [m per file unit] "
                f"or one of {sorted(LENGTH_UNITS)}"
            )
        return LENGTH_UNITS[key]
    if isinstance(length_unit, bool) or not isinstance(length_unit, int | float | np.number):
        raise InputError(f"length_unit must be a number or a unit name, got {length_unit!r}")
    factor = float(length_unit)
    if not (np.isfinite(factor) and factor > 0):
        raise InputError(f"length_unit must be finite and > 0 [m per file unit], got {factor}")
    return factor


def _read_text(path: PathLike) -> str:
    """Return the text of ``path``; any OS failure becomes a FileFormatError."""
    name = os.fspath(path)
    try:
        with open(name, encoding="utf-8-sig", errors="replace") as handle:
            return handle.read()
    except OSError as exc:
        raise FileFormatError(f"cannot read {name}: {exc.strerror or exc}") from exc


def _check_readable(path: PathLike) -> None:
    """Raise FileFormatError unless ``path`` is a readable, non-empty file."""
    name = os.fspath(path)
    try:
        with open(name, "rb") as handle:
            empty = handle.read(1) == b""
    except OSError as exc:
        raise FileFormatError(f"cannot read {name}: {exc.strerror or exc}") from exc
    if empty:
        raise FileFormatError(f"{name} is empty")


def _table(where: str, texts: list[str], lines: list[int], width: int, columns: Sequence[int],
           names: Sequence[str], ragged: str, delimiter: str | None = None) -> np.ndarray:
    """Parse data lines of ``width`` fields; return the ``columns`` as floats (k, len(columns)).

    A fast all-numeric read (:func:`numpy.loadtxt`) is tried first; on any
    failure the lines are split one by one so that the error names the line.
    ``ragged`` is the message for a wrong field count, with ``{found}``.
    """
    if texts:
        try:
            table = np.loadtxt(texts, delimiter=delimiter, comments=None, ndmin=2, dtype=float)
        except ValueError:
            table = None
        if table is not None and table.shape[1] == width:
            return table[:, list(columns)]
    rows = []
    for text, line in zip(texts, lines, strict=True):
        fields = [field.strip() for field in text.split(delimiter)]
        if len(fields) != width:
            raise FileFormatError(f"{where}, line {line}: {ragged.format(found=len(fields))}")
        rows.append(fields)
    return _floats(where, rows, lines, columns, names)


def _floats(where: str, rows: list[list[str]], lines: list[int], columns: Sequence[int],
            names: Sequence[str]) -> np.ndarray:
    """Convert the fields ``columns`` of every row to a float array (rows, len(columns))."""
    table = [[row[j] for j in columns] for row in rows]
    out = np.empty((len(rows), len(columns)))
    for k, (values, line) in enumerate(zip(table, lines, strict=True)):
        for c, (value, name) in enumerate(zip(values, names, strict=True)):
            try:
                out[k, c] = float(value)
            except ValueError:
                shown = "is empty" if value == "" else f"holds {value!r}, which is not a number"
                raise FileFormatError(f"{where}, line {line}: column {name!r} {shown}") from None
    return out


def _packing(where: str, centers: np.ndarray, radii: np.ndarray, domain: Domain | None,
             metadata: dict[str, Any], lines: Sequence[int] | None = None) -> Packing:
    """Build the Packing; its own errors keep their type and gain the file (and line)."""
    try:
        return Packing(centers, radii, domain, metadata)
    except InputError as exc:
        hint = ""
        if lines is not None and len(lines) == radii.shape[0]:
            bad = np.flatnonzero(~np.all(np.isfinite(centers), axis=1) | ~np.isfinite(radii)
                                 | ~(radii > 0))
            if bad.size:
                hint = f" (first offending row: line {lines[bad[0]]})"
        raise type(exc)(f"{where}: {exc}{hint}") from None


def _size_column(names: Sequence[str]) -> tuple[int, float] | None:
    """Return the index of the radius (factor 1) or diameter (factor 1/2) column."""
    for candidates, factor in ((_RADIUS_NAMES, 1.0), (_DIAMETER_NAMES, 0.5)):
        for candidate in candidates:
            if candidate in names:
                return names.index(candidate), factor
    return None


# --------------------------------------------------------------------------- CSV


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
        Length of one file unit [m], or one of ``"m"``, ``"mm"``, ``"um"``,
        ``"µm"``, ``"nm"`` (e.g. ``1e-6`` or ``"um"`` for micrometres) [m].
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


# --------------------------------------------------------------------------- LAMMPS


@dataclasses.dataclass
class _DumpFrame:
    """One ``ITEM: TIMESTEP`` block found by :func:`_scan_dump` (file units)."""

    timestep: int | None = None
    n_atoms: int | None = None
    bounds: np.ndarray | None = None
    boundary: tuple[str, ...] = ()
    columns: tuple[str, ...] = ()
    first: int = -1
    extra: dict[str, str] = dataclasses.field(default_factory=dict)
    problem: str | None = None

    def label(self) -> str:
        return f"timestep {self.timestep}" if self.timestep is not None else "timestep (unknown)"


def _scan_dump(where: str, lines: list[str]) -> list[_DumpFrame]:
    """Split a dump into frames; truncated frames are kept with a ``problem``."""
    frames: list[_DumpFrame] = []
    frame: _DumpFrame | None = None
    pending: dict[str, str] = {}
    units: dict[str, str] = {}
    after_atoms: _DumpFrame | None = None
    i = 0

    def value(k: int, item: str) -> str:
        if k + 1 >= len(lines):
            raise _Truncated(f"ends after 'ITEM: {item}' (line {k + 1})")
        if lines[k + 1].lstrip().startswith("ITEM:"):
            raise FileFormatError(f"{where}, line {k + 2}: no value after 'ITEM: {item}'")
        return lines[k + 1].strip()

    def number(k: int, item: str) -> int:
        text = value(k, item)
        try:
            return int(text)
        except ValueError:
            raise FileFormatError(f"{where}, line {k + 2}: 'ITEM: {item}' needs an integer, "
                                  f"found {text!r}") from None

    while i < len(lines):
        text = lines[i].strip()
        if not text:
            i += 1
            continue
        if not text.startswith("ITEM:"):
            if after_atoms is not None:
                raise FileFormatError(
                    f"{where}, line {i + 1}: {after_atoms.label()} has more atom lines than "
                    f"its NUMBER OF ATOMS ({after_atoms.n_atoms})")
            raise FileFormatError(f"{where}, line {i + 1}: expected an 'ITEM:' line, "
                                  f"found {text[:60]!r}")
        after_atoms = None
        item = " ".join(text[5:].split())
        key = item.upper()
        try:
            if key == "TIMESTEP":
                if frame is not None:
                    frame.problem = "ends before its 'ITEM: ATOMS' section"
                    frames.append(frame)
                frame = _DumpFrame(extra={**units, **pending})
                pending = {}
                frame.timestep = number(i, item)
                i += 2
            elif key == "TIME":
                pending["time"] = value(i, item)
                i += 2
            elif key == "UNITS":  # written once, before the first frame
                units["units"] = value(i, item)
                i += 2
            elif frame is None:
                raise FileFormatError(f"{where}, line {i + 1}: 'ITEM: {item}' before any "
                                      "'ITEM: TIMESTEP'")
            elif key == "NUMBER OF ATOMS":
                frame.n_atoms = number(i, item)
                if frame.n_atoms < 0:
                    raise FileFormatError(f"{where}, line {i + 2}: negative NUMBER OF ATOMS "
                                          f"{frame.n_atoms}")
                i += 2
            elif key.startswith("BOX BOUNDS"):
                frame.bounds, frame.boundary = _box_bounds(where, lines, i, item, frame)
                i += 4
            elif key.startswith("ATOMS"):
                if frame.n_atoms is None or frame.bounds is None:
                    raise FileFormatError(f"{where}, line {i + 1}: {frame.label()} has no "
                                          "'ITEM: NUMBER OF ATOMS' or 'ITEM: BOX BOUNDS' "
                                          "before 'ITEM: ATOMS'")
                frame.columns = tuple(item.split()[1:])
                frame.first = i + 1
                block = lines[i + 1:i + 1 + frame.n_atoms]
                found = next((k for k, line in enumerate(block)
                              if line.lstrip().startswith("ITEM:")), len(block))
                if found < frame.n_atoms:
                    frame.problem = (f"is truncated: NUMBER OF ATOMS is {frame.n_atoms} but "
                                     f"only {found} atom line(s) follow line {i + 1}")
                    i += 1 + found
                else:
                    after_atoms = frame
                    i += 1 + frame.n_atoms
                frames.append(frame)
                frame = None
            else:
                raise FileFormatError(f"{where}, line {i + 1}: unsupported section "
                                      f"'ITEM: {item}' (not a LAMMPS/LIGGGHTS atom dump?)")
        except _Truncated as exc:
            if frame is None:
                frame = _DumpFrame(extra={**units, **pending})
            frame.problem = str(exc)
            frames.append(frame)
            frame = None
            break
    if frame is not None:
        frame.problem = "ends before its 'ITEM: ATOMS' section"
        frames.append(frame)
    if not frames:
        raise FileFormatError(f"{where}: no 'ITEM: TIMESTEP' found; an empty file or not a "
                              "LAMMPS/LIGGGHTS text dump")
    return frames


class _Truncated(Exception):
    """The file ends inside a frame header (internal; becomes the frame's problem)."""


def _box_bounds(where: str, lines: list[str], i: int, item: str,
                frame: _DumpFrame) -> tuple[np.ndarray, tuple[str, ...]]:
    """Parse the three lines after ``ITEM: BOX BOUNDS`` (orthogonal, or zero tilt)."""
    tokens = item.split()[2:]
    if "abc" in tokens or "origin" in tokens:
        raise FileFormatError(f"{where}, line {i + 1}: {frame.label()}: general triclinic "
                              "boxes ('abc origin') are not supported")
    triclinic = tokens[:3] == ["xy", "xz", "yz"]
    boundary = tuple(tokens[3:] if triclinic else tokens)
    rows = []
    for k in range(i + 1, i + 4):
        if k >= len(lines):
            raise _Truncated(f"ends inside 'ITEM: BOX BOUNDS' (line {i + 1})")
        fields = lines[k].split()
        if len(fields) != (3 if triclinic else 2):
            raise FileFormatError(f"{where}, line {k + 1}: 'ITEM: BOX BOUNDS {' '.join(tokens)}'"
                                  f" needs {3 if triclinic else 2} numbers, found {len(fields)}")
        rows.append(fields)
    values = _floats(where, rows, [i + 2, i + 3, i + 4], range(len(rows[0])),
                     ["lo", "hi", "tilt"][:len(rows[0])])
    if triclinic and np.any(values[:, 2] != 0):
        raise FileFormatError(
            f"{where}, line {i + 1}: {frame.label()} has a triclinic box with tilt factors "
            f"xy, xz, yz = {values[:, 2].tolist()}; only orthogonal boxes are supported")
    return values[:, :2], boundary


_POSITIONS = (("x", "y", "z"), ("xu", "yu", "zu"), ("xs", "ys", "zs"), ("xsu", "ysu", "zsu"))


def _dump_packing(where: str, lines: list[str], frame: _DumpFrame, index: int,
                  unit: float) -> Packing:
    """Build the Packing of one scanned frame."""
    label = f"{where}, {frame.label()}"
    if frame.problem is not None:
        raise FileFormatError(f"{label} (frame {index}) {frame.problem}")
    columns = list(frame.columns)
    if not columns:
        raise FileFormatError(f"{label}: 'ITEM: ATOMS' names no columns")
    positions = next((p for p in _POSITIONS if all(name in columns for name in p)), None)
    if positions is None:
        raise FileFormatError(f"{label}: no position columns (x y z, xu yu zu, xs ys zs or "
                              f"xsu ysu zsu) in 'ITEM: ATOMS'; columns found: {columns}")
    size = next(((columns.index(name), factor) for name, factor in
                 (("radius", 1.0), ("diameter", 0.5)) if name in columns), None)
    if size is None:
        raise FileFormatError(f"{label}: no 'radius' or 'diameter' column in 'ITEM: ATOMS'; "
                              f"columns found: {columns}")
    first, n = frame.first, frame.n_atoms or 0
    line_numbers = list(range(first + 1, first + n + 1))
    wanted = [columns.index(name) for name in positions] + [size[0]]
    wanted += [columns.index("id")] if "id" in columns else []
    values = _table(label, lines[first:first + n], line_numbers, len(columns), wanted,
                    [columns[j] for j in wanted],
                    f"expected {len(columns)} values ({' '.join(columns)}), found {{found}}")
    assert frame.bounds is not None
    lo, hi = frame.bounds[:, 0], frame.bounds[:, 1]
    centers = values[:, :3]
    if positions[0].startswith("xs"):
        centers = lo + centers * (hi - lo)
    radii = values[:, 3] * size[1]
    metadata: dict[str, Any] = {
        "source": where, "format": "lammps_dump", "timestep": frame.timestep, "frame": index,
        "box": tuple((float(a) * unit, float(b) * unit) for a, b in frame.bounds),
        "boundary": frame.boundary, "columns": tuple(columns), "length_unit": unit,
        **frame.extra,
    }
    if "id" in columns:
        ids = values[:, 4]
        order = np.argsort(ids, kind="stable")
        ids = ids[order].astype(np.int64)
        repeated = np.flatnonzero(np.diff(ids) == 0)
        if repeated.size:
            raise FileFormatError(f"{label}: atom id {ids[repeated[0]]} appears twice")
        centers, radii = centers[order], radii[order]
        line_numbers = [line_numbers[k] for k in order]
        ids.flags.writeable = False
        metadata["ids"] = ids
    try:
        box = Box(lo * unit, hi * unit)
    except InputError as exc:
        raise FileFormatError(f"{label}: invalid box bounds: {exc}") from None
    return _packing(label, centers * unit, radii * unit, box, metadata, line_numbers)


def read_lammps_dump_frames(path: PathLike, *, length_unit: float | str = 1.0) -> list[Packing]:
    """Read every frame of a LAMMPS/LIGGGHTS text dump.

    Each ``ITEM: TIMESTEP`` block gives one packing.  Columns are found by
    name in ``ITEM: ATOMS``: positions ``x y z``, else ``xu yu zu``, else
    scaled ``xs ys zs`` or ``xsu ysu zsu`` (``x = xlo + xs (xhi - xlo)``);
    size ``radius``, else ``diameter`` (halved).  Atoms are sorted by ``id``
    when that column exists.  The domain is the :class:`Box` of
    ``ITEM: BOX BOUNDS`` (orthogonal, or triclinic with zero tilt).

    Parameters
    ----------
    path : str or os.PathLike
        The dump file; it is only read.
    length_unit : float or str
        Length of one file unit (LIGGGHTS runs in SI: 1.0) [m].

    Returns
    -------
    list of Packing
        One per frame [m]; ``metadata`` has ``source``, ``format``
        (``"lammps_dump"``), ``timestep``, ``frame`` (index), ``box``
        (``((xlo, xhi), (ylo, yhi), (zlo, zhi))`` [m]), ``boundary`` (flags
        such as ``('pp', 'pp', 'ff')``), ``columns``, ``length_unit`` [m],
        ``ids`` (sorted, when present) and ``time``/``units`` when written.

    Raises
    ------
    FileFormatError
        Not a dump, a truncated frame (naming the timestep and the counts),
        a tilted box, missing columns, ragged or non-numeric atom lines.
    NonFiniteError, RadiusError, EmptyPackingError
        From :class:`Packing` (a frame with 0 atoms cannot be a packing).
    """
    unit = length_unit_factor(length_unit)
    where = os.fspath(path)
    lines = _read_text(path).splitlines()
    frames = _scan_dump(where, lines)
    return [_dump_packing(where, lines, frame, k, unit) for k, frame in enumerate(frames)]


def read_lammps_dump(path: PathLike, *, length_unit: float | str = 1.0,
                     timestep: int | None = None, frame: int | None = None) -> Packing:
    """Read one frame of a LAMMPS/LIGGGHTS text dump.

    Columns, sorting, domain and metadata are as in
    :func:`read_lammps_dump_frames`.  Only the chosen frame is parsed, so a
    truncated last frame does not prevent reading the earlier ones.

    Parameters
    ----------
    path : str or os.PathLike
        The dump file; it is only read.
    length_unit : float or str
        Length of one file unit [m].
    timestep : int, optional
        Select the frame with this ``ITEM: TIMESTEP`` value [-].
    frame : int, optional
        Select the frame by position (0 first, -1 last) [-].  Give at most
        one of ``timestep`` and ``frame``; with neither, the file must hold
        exactly one frame.

    Returns
    -------
    Packing
        The frame's spheres [m] in the box of its ``ITEM: BOX BOUNDS``.

    Raises
    ------
    InputError
        Both or neither selector for a multi-frame file, or no such frame.
    FileFormatError, NonFiniteError, RadiusError, EmptyPackingError
        As in :func:`read_lammps_dump_frames`.
    """
    unit = length_unit_factor(length_unit)
    for name, selector in (("timestep", timestep), ("frame", frame)):
        if selector is not None and (isinstance(selector, bool)
                                     or not isinstance(selector, int | np.integer)):
            raise InputError(f"{name} must be an integer or None, got {selector!r}")
    if timestep is not None and frame is not None:
        raise InputError(f"give timestep or frame, not both (got {timestep}, {frame})")
    where = os.fspath(path)
    lines = _read_text(path).splitlines()
    frames = _scan_dump(where, lines)
    steps = [f.timestep for f in frames]
    shown = steps if len(steps) <= 8 else [*steps[:4], "...", *steps[-3:]]
    if timestep is not None:
        if timestep not in steps:
            raise InputError(f"{where} has no timestep {timestep}; timesteps found: {shown}")
        index = steps.index(timestep)
    elif frame is not None:
        if not -len(frames) <= frame < len(frames):
            raise InputError(f"{where} holds {len(frames)} frame(s), frame={frame} is out of "
                             "range")
        index = frame % len(frames)
    elif len(frames) == 1:
        index = 0
    else:
        raise InputError(f"{where} holds {len(frames)} frames (timesteps {shown}); pass "
                         "timestep= or frame= (frame=-1 for the last), or use "
                         "read_lammps_dump_frames")
    return _dump_packing(where, lines, frames[index], index, unit)


# --------------------------------------------------------------------------- YADE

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


# --------------------------------------------------------------------------- VTK


def _meshio_read(where: str) -> Any:
    """Read with meshio's per-format reader (``meshio.read`` prints and exits on failure)."""
    import meshio

    suffix = Path(where).suffix.lower()
    formats = meshio.extension_to_filetypes.get(suffix, [])
    readers = [getattr(meshio, fmt.split("-")[0], None) for fmt in formats]
    readers = [module.read for module in readers if hasattr(module, "read")]
    if not readers:
        raise FileFormatError(f"{where}: meshio has no reader for the extension {suffix!r}")
    problems = []
    for read in readers:
        try:
            return read(where)
        except Warning:
            raise
        except Exception as exc:  # meshio and its parsers raise many kinds
            problems.append(f"{type(exc).__name__}: {exc}".rstrip(": "))
    raise FileFormatError(f"meshio cannot read {where}: {'; '.join(problems)}")


def read_vtk(path: PathLike, *, radius_name: str | None = None,
             length_unit: float | str = 1.0, domain: Domain | None = None) -> Packing:
    """Read sphere centres and radii from a VTU/VTK (any meshio format) file.

    The points are the centres; the radius is a point-data array: the one
    named ``radius_name``, else the first of ``radius``, ``radii``, ``r``
    (case-insensitive), else ``diameter`` (halved).

    Parameters
    ----------
    path : str or os.PathLike
        The file; it is only read.
    radius_name : str, optional
        Exact name of the point-data array holding the radii [-].
    length_unit : float or str
        Length of one file unit [m].
    domain : Cylinder or Box, optional
        The container, already in metres [m].

    Returns
    -------
    Packing
        Centres and radii [m]; ``metadata`` has ``source``, ``format``
        (``"vtk"``), ``radius_array``, ``point_data`` (array names) and
        ``length_unit`` [m].

    Raises
    ------
    FileFormatError
        Unreadable file, points not 3-D, no radius array (listing the
        point-data arrays found), a radius array of the wrong shape.
    NonFiniteError, RadiusError, EmptyPackingError
        From :class:`Packing`.
    """
    unit = length_unit_factor(length_unit)
    where = os.fspath(path)
    _check_readable(path)
    mesh = _meshio_read(where)
    points = np.asarray(mesh.points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise FileFormatError(f"{where}: points must be 3-D, got shape {points.shape}")
    available = list(mesh.point_data)
    factor = 1.0
    if radius_name is not None:
        name = radius_name if radius_name in available else None
    else:
        lowered = {key.lower(): key for key in reversed(available)}
        name = next((lowered[key] for key in ("radius", "radii", "r") if key in lowered), None)
        if name is None and "diameter" in lowered:
            name, factor = lowered["diameter"], 0.5
    if name is None:
        wanted = repr(radius_name) if radius_name is not None else "radius, radii, r or diameter"
        cells = sorted({key for key in mesh.cell_data})
        raise FileFormatError(f"{where}: no point-data array {wanted}; point-data arrays "
                              f"found: {available}" + (f"; cell-data arrays: {cells}" if cells
                                                       else ""))
    radii = np.asarray(mesh.point_data[name], dtype=float)
    if radii.shape not in ((points.shape[0],), (points.shape[0], 1)):
        raise FileFormatError(f"{where}: point-data array {name!r} must have one value per "
                              f"point ({points.shape[0]}), got shape {radii.shape}")
    metadata = {"source": where, "format": "vtk", "radius_array": name,
                "point_data": tuple(available), "length_unit": unit}
    return _packing(where, points * unit, radii.reshape(-1) * (factor * unit), domain, metadata)


# --------------------------------------------------------------------------- dispatch

_NPZ_VERSION = 1


def read_npz(path: PathLike, *, length_unit: float | str = 1.0) -> Packing:
    """Read a packing written by :func:`write_npz` (centres, radii, domain, metadata).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file; it is only read.
    length_unit : float or str
        Must be 1 (or "m"): archives are always in metres [m per unit].

    Returns
    -------
    Packing
        Exactly the packing that was written [m]; ``metadata`` gains
        ``source`` and ``format``.

    Raises
    ------
    FileFormatError
        Missing, unreadable or not a refdem archive (missing arrays named).
    """
    import json

    where = os.fspath(path)
    if length_unit_factor(length_unit) != 1.0:
        raise InputError(f"{where}: refdem archives are in metres; length_unit must be 1 (m), "
                         f"got {length_unit!r}")
    _check_readable(path)
    try:
        with np.load(where, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (OSError, ValueError, EOFError) as error:
        raise FileFormatError(f"{where}: not a readable .npz archive ({error})") from error
    missing = [name for name in ("refdem_version", "centers", "radii", "domain", "metadata")
               if name not in arrays]
    if missing:
        raise FileFormatError(f"{where}: not a refdem packing archive; missing arrays {missing} "
                              f"(found {sorted(arrays)})")
    version = int(arrays["refdem_version"])
    if version != _NPZ_VERSION:
        raise FileFormatError(f"{where}: archive version {version}, this refdem reads "
                              f"{_NPZ_VERSION}")
    domain_array = np.asarray(arrays["domain"], dtype=float)
    kind = str(arrays.get("domain_kind", np.array("none")))
    domain: Domain | None
    if kind == "none":
        domain = None
    elif kind == "cylinder" and domain_array.shape == (5,):
        from .packing import Cylinder

        domain = Cylinder(domain_array[0], domain_array[1], domain_array[2],
                          center=domain_array[3:5])
    elif kind == "box" and domain_array.shape == (6,):
        domain = Box(domain_array[:3], domain_array[3:])
    else:
        raise FileFormatError(f"{where}: unknown domain {kind!r} with {domain_array.size} values")
    try:
        metadata = json.loads(str(arrays["metadata"]))
    except json.JSONDecodeError as error:
        raise FileFormatError(f"{where}: metadata is not valid JSON ({error})") from error
    metadata = dict(metadata, source=where, format="npz")
    return _packing(where, arrays["centers"], arrays["radii"], domain, metadata)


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
        ``"dump"``), ``"yade"`` or ``"vtk"`` (alias ``"vtu"``).  Without it
        the extension decides: ``.csv``; ``.dump``, ``.lammpstrj``,
        ``.liggghts``; ``.txt``, ``.yade``; ``.vtu``, ``.vtk``.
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


# --------------------------------------------------------------------------- writers


def _atomic_write(path: PathLike, write: Callable[[str], None], *, overwrite: bool) -> None:
    """Call ``write(temporary)`` in the folder of ``path``, then move it into place."""
    target = os.fspath(path)
    if not overwrite and os.path.lexists(target):
        raise FileExistsError(f"{target} already exists; pass overwrite=True to replace it")
    if os.path.isdir(target):
        raise IsADirectoryError(f"{target} is a directory")
    folder, name = os.path.split(os.path.abspath(target))
    for _ in range(100):
        temporary = os.path.join(folder, f".{name}.{secrets.token_hex(6)}.tmp")
        try:
            os.close(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:
            continue
    else:  # pragma: no cover - 100 random collisions
        raise FileExistsError(f"cannot create a temporary file next to {target}")
    try:
        write(temporary)
        descriptor = os.open(temporary, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)
        if overwrite:
            os.replace(temporary, target)
            return
        try:
            os.link(temporary, target)  # fails if the target appeared meanwhile
        except FileExistsError:
            raise FileExistsError(f"{target} already exists; pass overwrite=True to replace "
                                  "it") from None
        except OSError:  # no hard links on this file system
            if os.path.lexists(target):
                raise FileExistsError(f"{target} already exists; pass overwrite=True to "
                                      "replace it") from None
            os.replace(temporary, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)


def _require_packing(packing: Any) -> None:
    if not isinstance(packing, Packing):
        raise InputError(f"packing must be a refdem Packing, got {type(packing).__name__}")


def _data_array(kind: str, name: Any, value: Any, length: int) -> np.ndarray:
    """Validate one named (length,) or (length, 3) array for VTU output."""
    if not isinstance(name, str) or not name:
        raise InputError(f"{kind} names must be non-empty strings, got {name!r}")
    array = np.asarray(value)
    if array.dtype == bool:
        array = array.astype(np.uint8)
    if array.dtype.kind not in "iuf":
        raise InputError(f"{kind} {name!r} must be numeric, got dtype {array.dtype}")
    if array.shape not in ((length,), (length, 3)):
        raise ShapeError(f"{kind} {name!r} must have shape ({length},) or ({length}, 3), got "
                         f"{array.shape}")
    return array


def _pair_array(name: str, value: Any, n_nodes: int | None) -> np.ndarray:
    """Validate an (m, 2) array of distinct, non-negative (and < n_nodes) indices."""
    pairs = np.asarray(value)
    if pairs.size == 0 and pairs.ndim == 1:
        pairs = pairs.reshape(0, 2)
    if pairs.ndim != 2 or pairs.shape[1] != 2:
        raise ShapeError(f"{name} must have shape (m, 2), got {pairs.shape}")
    if pairs.size and pairs.dtype.kind not in "iu":
        raise InputError(f"{name} must hold integers, got dtype {pairs.dtype}")
    pairs = pairs.astype(np.int64)
    bad = np.flatnonzero(np.any(pairs < 0, axis=1)
                         | (np.any(pairs >= n_nodes, axis=1) if n_nodes is not None else False))
    if bad.size:
        limit = f"0..{n_nodes - 1}" if n_nodes is not None else ">= 0"
        raise InputError(f"{name} row {bad[0]} = {pairs[bad[0]].tolist()} is out of range "
                         f"({limit})")
    same = np.flatnonzero(pairs[:, 0] == pairs[:, 1])
    if same.size:
        raise InputError(f"{name} row {same[0]} joins node {pairs[same[0], 0]} to itself")
    return pairs


def write_vtu(path: PathLike, packing: Packing, *,
              point_data: Mapping[str, Any] | None = None, contacts: Any = None,
              contact_data: Mapping[str, Any] | None = None, overwrite: bool = False) -> None:
    """Write particles (and contacts) as a VTU file for ParaView.

    Every particle is a ``vertex`` cell at its centre with point data
    ``radius`` (use ParaView's Glyph filter, scale by ``radius``, to draw
    spheres) plus each ``point_data`` array.  Each contact is a ``line``
    cell joining two centres; its ``contact_data`` arrays are cell data, and
    the vertex cells carry NaN for them (meshio needs every cell array on
    every cell block).

    Parameters
    ----------
    path : str or os.PathLike
        Destination file (VTU XML, zlib-compressed binary).
    packing : Packing
        The spheres [m].
    point_data : mapping of str to array_like, optional
        Per-particle arrays of shape (n,) or (n, 3); NaN is allowed (e.g.
        for particles removed from the network) [any unit].
    contacts : (m, 2) array_like of int, optional
        Particle index pairs to draw as lines [-].
    contact_data : mapping of str to array_like, optional
        Per-contact arrays of shape (m,) or (m, 3); needs ``contacts``
        [any unit].
    overwrite : bool
        Replace an existing file; without it an existing file is an error.

    Raises
    ------
    ShapeError
        An array of the wrong length or shape (named in the message).
    InputError
        The reserved name ``radius`` in ``point_data``, non-numeric arrays,
        contact indices out of range, ``contact_data`` without ``contacts``.
    FileExistsError
        ``path`` exists and ``overwrite`` is false (the file is untouched).
    """
    import meshio

    _require_packing(packing)
    n = len(packing)
    points: dict[str, np.ndarray] = {"radius": np.asarray(packing.radii)}
    for name, value in (point_data or {}).items():
        if name == "radius":
            raise InputError("point_data must not redefine 'radius' (it is always written)")
        points[name] = _data_array("point_data", name, value, n)
    cells = [meshio.CellBlock("vertex", np.arange(n, dtype=np.int64).reshape(n, 1))]
    cell_data: dict[str, list[np.ndarray]] = {}
    if contacts is None:
        if contact_data:
            raise InputError("contact_data needs contacts")
    else:
        pairs = _pair_array("contacts", contacts, n)
        arrays = {name: _data_array("contact_data", name, value, pairs.shape[0]).astype(float)
                  for name, value in (contact_data or {}).items()}
        if pairs.shape[0]:
            cells.append(meshio.CellBlock("line", pairs))
            cell_data = {name: [np.full((n, *a.shape[1:]), np.nan), a]
                         for name, a in arrays.items()}
    mesh = meshio.Mesh(np.asarray(packing.centers), cells, point_data=points,
                       cell_data=cell_data)
    _atomic_write(path, lambda target: meshio.vtu.write(target, mesh), overwrite=overwrite)


def write_spice(path: PathLike, pairs: Any, conductances: Any, *, top: Any, bottom: Any,
                voltage: float, title: str = "refdem network", n_nodes: int | None = None,
                overwrite: bool = False) -> None:
    r"""Write the resistor network as a SPICE netlist for ``ngspice -b``.

    Branch ``k`` joining particles ``i`` and ``j`` becomes
    ``R<k> n<i> n<j> <1/K_k>`` (17 significant digits).  The top electrode
    is node ``ntop`` driven by ``Vtop ntop 0 DC <voltage>``; each top
    particle ``i`` hangs from it through ``VT<i> ntop n<i> DC 0`` and each
    bottom particle through ``VB<i> n<i> 0 DC 0``.  A ``.op`` analysis then
    prints every node voltage and, as ``vt<i>#branch``, the current [A]
    entering the network at top particle ``i`` (so
    :math:`I_{top} = \sum_i I(VT_i) = -I(Vtop)`); ``vb<i>#branch`` is the
    current leaving at bottom particle ``i``.  Names are fixed by these
    rules, so nothing is returned.

    Parameters
    ----------
    path : str or os.PathLike
        Destination netlist (e.g. ``network.cir``).
    pairs : (m, 2) array_like of int
        Particle indices of each branch [-].
    conductances : (m,) array_like
        Branch conductances K, finite and > 0 [S].
    top, bottom : array_like of int
        Particle indices of the two electrodes; non-empty, disjoint; repeats
        are ignored [-].
    voltage : float
        Potential of the top electrode; the bottom one is ground [V].
    title : str
        The netlist's title line (one line) [-].
    n_nodes : int, optional
        Number of particles; when given, every index must be below it [-].
    overwrite : bool
        Replace an existing file; without it an existing file is an error.

    Raises
    ------
    ShapeError, NonFiniteError, InputError
        Wrong shapes, indices out of range or self-loops, conductances not
        finite or <= 0, a multi-line title, or a cluster of branches joined
        to neither electrode (ngspice would report a singular matrix).
    ElectrodeError
        An empty, overlapping or out-of-range electrode.
    FileExistsError
        ``path`` exists and ``overwrite`` is false (the file is untouched).
    """
    from scipy.sparse import coo_array
    from scipy.sparse.csgraph import connected_components

    if n_nodes is not None and (isinstance(n_nodes, bool)
                                or not isinstance(n_nodes, int | np.integer) or n_nodes < 1):
        raise InputError(f"n_nodes must be a positive integer or None, got {n_nodes!r}")
    branches = _pair_array("pairs", pairs, n_nodes)
    values = np.asarray(conductances, dtype=float)
    if values.shape != (branches.shape[0],):
        raise ShapeError(f"conductances must have shape ({branches.shape[0]},) like pairs, got "
                         f"{values.shape}")
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise NonFiniteError(f"conductance {bad[0]} is not finite: {values[bad[0]]}")
    bad = np.flatnonzero(~(values > 1.0 / np.finfo(float).max))  # also keeps 1/K finite
    if bad.size:
        raise InputError(f"conductance {bad[0]} must be > 0 [S] with a finite 1/K, got "
                         f"{values[bad[0]]}")
    electrodes = {}
    for name, value in (("top", top), ("bottom", bottom)):
        nodes = np.asarray(value).reshape(-1)
        if nodes.size == 0:
            raise ElectrodeError(f"the {name} electrode is empty")
        if nodes.dtype.kind not in "iu":
            raise ElectrodeError(f"{name} must hold integer indices, got dtype {nodes.dtype}")
        nodes = np.unique(nodes.astype(np.int64))
        if nodes[0] < 0 or (n_nodes is not None and nodes[-1] >= n_nodes):
            wrong = nodes[0] if nodes[0] < 0 else nodes[-1]
            raise ElectrodeError(f"{name} electrode index {wrong} is out of range")
        electrodes[name] = nodes
    shared = np.intersect1d(electrodes["top"], electrodes["bottom"])
    if shared.size:
        raise ElectrodeError(f"{shared.size} particle(s) are in both electrodes, first "
                             f"{shared[0]}")
    voltage = float(voltage)
    if not np.isfinite(voltage):
        raise NonFiniteError(f"voltage must be finite [V], got {voltage}")
    if not isinstance(title, str) or not title.isascii() or "\n" in title or "\r" in title:
        raise InputError(f"title must be a one-line ASCII string, got {title!r}")
    if branches.shape[0]:
        size = int(max(branches.max(), electrodes["top"][-1], electrodes["bottom"][-1])) + 1
        graph = coo_array((np.ones(branches.shape[0]), (branches[:, 0], branches[:, 1])),
                          shape=(size, size))
        _, label = connected_components(graph, directed=False)
        grounded = np.zeros(size, dtype=bool)
        grounded[np.unique(label[np.concatenate(list(electrodes.values()))])] = True
        floating = np.flatnonzero(~grounded[label[branches[:, 0]]])
        if floating.size:
            raise InputError(
                f"{floating.size} branch(es) belong to clusters joined to neither electrode "
                f"(first: branch {floating[0]}, nodes {branches[floating[0]].tolist()}); "
                "ngspice cannot solve floating nodes; remove them first")

    def write(target: str) -> None:
        with open(target, "w", encoding="ascii", newline="\n") as handle:
            handle.write(f"{title}\n* written by refdem.io.write_spice: {branches.shape[0]} "
                         f"resistors [ohm], {electrodes['top'].size} top and "
                         f"{electrodes['bottom'].size} bottom node(s)\n")
            handle.write(f"Vtop ntop 0 DC {voltage:.17g}\n")
            handle.writelines(f"VT{i} ntop n{i} DC 0\n" for i in electrodes["top"].tolist())
            handle.writelines(f"VB{i} n{i} 0 DC 0\n" for i in electrodes["bottom"].tolist())
            handle.writelines(f"R{k} n{i} n{j} {1.0 / g:.17g}\n"
                              for k, ((i, j), g) in enumerate(zip(branches.tolist(),
                                                                  values.tolist(), strict=True)))
            handle.write(".op\n.end\n")

    _atomic_write(path, write, overwrite=overwrite)


def write_npz(path: PathLike, packing: Packing, *, overwrite: bool = False) -> None:
    """Write a packing to refdem's compressed archive (read back exactly by :func:`read_npz`).

    Parameters
    ----------
    path : str or os.PathLike
        Target file (``.npz``); refused if it exists unless ``overwrite``.
    packing : Packing
        Centres, radii, domain and metadata (JSON-serialisable values) are stored.
    overwrite : bool
        Replace an existing file.
    """
    import json

    _require_packing(packing)
    domain = packing.domain
    if domain is None:
        kind, values = "none", np.zeros(0)
    elif isinstance(domain, Box):
        kind, values = "box", np.concatenate([domain.lower, domain.upper])
    else:
        kind, values = "cylinder", np.array([domain.radius, domain.z_min, domain.z_max,
                                             *domain.center])
    metadata = {key: value for key, value in packing.metadata.items()
                if key not in ("source", "format")}
    try:
        text = json.dumps(metadata, sort_keys=True)
    except TypeError as error:
        raise InputError(f"packing metadata must be JSON-serialisable: {error}") from error

    def write(target: str) -> None:
        with open(target, "wb") as handle:
            np.savez_compressed(handle, refdem_version=np.array(_NPZ_VERSION),
                                centers=packing.centers, radii=packing.radii,
                                domain_kind=np.array(kind), domain=values,
                                metadata=np.array(text))

    _atomic_write(path, write, overwrite=overwrite)
