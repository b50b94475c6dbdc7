"""refdem's own compressed archive: :func:`write_npz` and :func:`read_npz`, exact round trip."""

from __future__ import annotations

import os

import numpy as np

from ..errors import FileFormatError, InputError
from ..packing import Box, Domain, Packing
from ._common import PathLike, _atomic_write, _check_readable, _packing, _require_packing, length_unit_factor

__all__ = ["read_npz", "write_npz"]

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
    InputError
        ``length_unit`` other than 1 (m).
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
        from ..packing import Cylinder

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
