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
"""

from . import conductance, data, electrodes, errors, gallery, io, necks, network, solvers
from .contacts import Contacts, find_contacts
from .effective import DEFAULT_VOLTAGE, Effective, Scene, effective_conductivity, prepare
from .errors import RefdemError
from .explicit import ExplicitOptions
from .packing import Box, Cylinder, Packing

__version__ = "0.1.0"

__all__ = [
    "Box",
    "Contacts",
    "Cylinder",
    "DEFAULT_VOLTAGE",
    "Effective",
    "ExplicitOptions",
    "Packing",
    "RefdemError",
    "Scene",
    "conductance",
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
    "solvers",
    "__version__",
]
