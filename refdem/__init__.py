"""refdem: a verification-first reference implementation of the DEM resistor-network model.

The model of Nisar et al. (2024): particles are circuit nodes, sintered
contacts are branches whose conductance follows from the neck radius, and
Kirchhoff's law with fixed potentials on the top and bottom particle layers
gives the effective electrical conductivity.

Quick start::

    import refdem
    lattice = refdem.gallery.simple_cubic()
    result = refdem.effective_conductivity(lattice.packing, conductivity=9.8e5)
    print(result)

The modules, bottom to top (each stage a pure function of the one before):
``packing`` (spheres, domain) -> ``contacts`` (overlaps, the neighbour search)
-> ``necks`` (neck rules; ``correction``, Eqs. 22-25) -> ``conductance``
(particle laws, grain boundary, branches) -> ``electrodes`` -> ``network``
(graph, condensation) and ``reduction`` (what carries current) -> ``solvers`` and ``explicit`` (methods)
-> ``solution`` (the one dispatch, :func:`solve`; every answer checked by
``check``, extreme conductance contrast merged by ``contraction``) -> ``scene`` (geometry a
sweep reuses) -> ``effective`` (kappa_eff) and ``tensor`` (kappa along x, y
and z, :func:`conductivity_tensor`; periodic packings through ``periodic``,
minimum-image contacts, and ``homogenisation``).  ``multicontact`` is the
``particle_law="multicontact"`` network (one body per particle shared by its
necks; ``multicontact_exact`` solves the same model with every body's field as
an unknown, ``particle_law="multicontact-exact"``, preconditioned by
``affine_aggregation``), ``continuum`` the
voxel finite-volume solve of the same solid that the networks are compared
with (docs/continuum.md), ``distributed`` the ``solver="petsc"`` route on MPI
ranks.  ``trajectory`` runs along the frames of a DEM trajectory.  The subpackages ``io``,
``samples``, ``paper``, ``calibration``, ``paper_report`` and ``cli`` are
loaded on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

from . import (
    conductance,
    correction,
    data,
    electrodes,
    errors,
    gallery,
    io,
    necks,
    network,
    reduction,
    solvers,
)
from .conductance import GrainBoundary
from .contacts import Contacts, find_contacts
from .effective import Effective, effective_conductivity
from .errors import RefdemError
from .explicit import ExplicitOptions
from .network import Network
from .packing import Box, Cylinder, Packing
from .scene import Scene, prepare
from .solution import DEFAULT_VOLTAGE, Solution, solve
from .tensor import ConductivityTensor, conductivity_tensor

__version__ = "0.1.0"

#: Subpackages and modules imported on first attribute access (``refdem.paper`` ...).
_LAZY = ("samples", "paper", "paper_report", "calibration", "cli", "experiment", "tables",
         "explicit", "scene", "solution", "effective", "contacts", "packing", "continuum",
         "tensor", "periodic", "homogenisation", "trajectory", "multicontact_exact")

__all__ = [
    "Box",
    "ConductivityTensor",
    "Contacts",
    "Cylinder",
    "DEFAULT_VOLTAGE",
    "Effective",
    "ExplicitOptions",
    "GrainBoundary",
    "Network",
    "Packing",
    "RefdemError",
    "Scene",
    "Solution",
    "conductance",
    "conductivity_tensor",
    "correction",
    "data",
    "effective_conductivity",
    "electrodes",
    "errors",
    "find_contacts",
    "gallery",
    "io",
    "necks",
    "network",
    "prepare",
    "reduction",
    "solve",
    "solvers",
    "__version__",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'refdem' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(__all__) | set(_LAZY))
