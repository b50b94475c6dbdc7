"""Data bundled with refdem.

:func:`demo_packing` is the packing the main job (``refdem conductivity``
with no file, ``make demo``) runs on: a synthetic, seeded polydisperse
packing in a cylinder, stored in refdem's own ``.npz`` format and
regenerated bit for bit by ``python scripts/make_demo_data.py``.
"""

from __future__ import annotations

from importlib import resources

from ..packing import Packing

__all__ = ["DEMO_FILE", "DEMO_RECIPE", "demo_packing"]

#: File name of the demo packing inside this package.
DEMO_FILE = "demo_packing.npz"

#: The arguments of :func:`refdem.gallery.random_packing` that made it.
DEMO_RECIPE = {"n": 17_000, "seed": 2024, "shape": "cylinder", "size_ratio": 2.0, "overlap": 0.03,
               "spacing": 10e-6}


def demo_packing() -> Packing:
    """Return the bundled demo packing (about 16,000 particles in a cylinder)."""
    from ..io import read_npz

    with resources.as_file(resources.files(__package__) / DEMO_FILE) as path:
        return read_npz(path)
