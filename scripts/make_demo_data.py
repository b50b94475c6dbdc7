"""Regenerate refdem/data/demo_packing.npz from its recipe (bit for bit)."""

import pathlib
import sys

import refdem
from refdem.data import DEMO_FILE, DEMO_RECIPE

target = pathlib.Path(refdem.data.__file__).parent / DEMO_FILE
packing = refdem.gallery.random_packing(**DEMO_RECIPE)
packing = refdem.Packing(packing.centers, packing.radii, packing.domain,
                         dict(packing.metadata, recipe="refdem.gallery.random_packing",
                              description="synthetic demo packing, not a physical sample"))
refdem.io.write_npz(target, packing, overwrite="--overwrite" in sys.argv)
print(f"wrote {target}: {packing.n} particles")
