"""LAMMPS and LIGGGHTS text dumps (``ITEM:`` sections): one frame or every frame."""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np

from ..errors import FileFormatError, InputError
from ..packing import Box, Packing
from ._common import PathLike, _floats, _packing, _read_text, _table, length_unit_factor

__all__ = ["read_lammps_dump", "read_lammps_dump_frames"]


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
