"""Regenerate the paper's loose packing and four hot-pressed snapshots into refdem/data.

Usage::

    python scripts/make_paper_snapshots.py [--force] [--check] [--out DIR]

Runs :data:`refdem.samples.snapshots.PAPER_RECIPE` (17,000 particles of the
default NiAl-like size distribution in the paper's cylinder, tap density
0.65, seed 2024, hot press to the porosities of Table 1) and writes
``paper_loose.npz`` and ``paper_snapshot_{1..4}.npz``.  The result depends
only on the recipe and the machine's arithmetic (one BLAS thread, serial
numpy/scipy arithmetic: the same CPU and BLAS kernels give the same bits,
docs/samples.md); ``--check`` without ``--out`` runs into a temporary folder
and compares with the shipped files.  Existing files are kept unless
``--force``.  The same as ``refdem generate --out refdem/data``.
"""

import pathlib
import sys
import tempfile

from refdem.cli import main as refdem_main

DATA = pathlib.Path(__file__).resolve().parents[1] / "refdem" / "data"


def generate(argv: list[str]) -> int:
    """``refdem generate`` into refdem/data, or into a temporary folder for a --check."""
    if "--out" in argv:
        return refdem_main(["generate", *argv])
    if "--check" in argv:  # a check compares; it does not replace the shipped files
        with tempfile.TemporaryDirectory() as folder:
            return refdem_main(["generate", "--out", folder, *argv])
    return refdem_main(["generate", "--out", str(DATA), *argv])


def main(argv: list[str]) -> int:
    """Run ``refdem generate`` with ``--out refdem/data`` unless another --out is given."""
    return generate(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
