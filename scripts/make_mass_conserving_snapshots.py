"""Regenerate the four mass-conserving snapshots (Table 1's route, grown to the union porosity).

Usage::

    python scripts/make_mass_conserving_snapshots.py [--force] [--check] [--out DIR]

Runs :data:`refdem.samples.MASS_CONSERVING_RECIPE`
(:func:`refdem.samples.make_mass_conserving_snapshots`): the paper recipe's
loose packing (seed 2024), hot pressed at 5 MPa to porosities 0.216 and
0.164 (samples 1-2) and at 30 MPa through the four porosities of Table 1
(samples 3-4 at 0.106 and 0.050), every radius then grown by the same
layer until the union of the spheres in the die holds the powder's volume,
and writes ``mass_conserving_snapshot_{1..4}.npz`` into refdem/data.  The
same as ``refdem generate --mass-conserving --out refdem/data``; ``--check``
without ``--out`` runs into a temporary folder and compares with the
shipped files (exit status 1 unless identical; the same bits need the same
CPU and BLAS kernels, docs/samples.md).  Existing files are kept unless
``--force``.  About 4 minutes on the 2-core development machine.
"""

import sys

from make_paper_snapshots import generate

if __name__ == "__main__":
    sys.exit(generate(["--mass-conserving", *sys.argv[1:]]))
