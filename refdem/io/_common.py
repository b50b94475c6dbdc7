"""Shared pieces of :mod:`refdem.io`: length units, text parsing, atomic writes, checks."""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import FileFormatError, InputError, ShapeError
from ..packing import Domain, Packing

PathLike = str | os.PathLike

#: Length units accepted by name for ``length_unit`` [m per file unit].
LENGTH_UNITS: Mapping[str, float] = MappingProxyType({
    "m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "nm": 1e-9,
})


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
