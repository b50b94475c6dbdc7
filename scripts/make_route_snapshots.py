"""Regenerate samples 1-2 of the Table 1 route (hot pressed at 5 MPa) into refdem/data.

Usage::

    python scripts/make_route_snapshots.py [--force] [--check] [--out DIR]

Presses the shipped loose packing (``paper_loose.npz``) at 5 MPa with the
paper recipe's other hot-press parameters to porosities 0.216 and 0.164
(:func:`refdem.samples.route.make_route_snapshots`) and writes
``paper_snapshot_1_5mpa.npz`` and ``paper_snapshot_2_5mpa.npz``.  Existing
files are kept unless ``--force``; ``--check`` compares a fresh run with the
shipped files (exit status 1 unless identical).  About 3-4 minutes on the
2-core development machine.
"""

import argparse
import os
import pathlib
import sys
import time

DATA = pathlib.Path(__file__).resolve().parents[1] / "refdem" / "data"


def main(argv: list[str]) -> int:
    """Run the 5 MPa hot press and write (or check) the two files."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(DATA))
    parser.add_argument("--force", action="store_true")
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args(argv)
    from refdem import io
    from refdem.samples import text_bar
    from refdem.samples.route import ROUTE_FILES, low_pressure_snapshots, make_route_snapshots

    paths = [os.path.join(args.out, name) for name in ROUTE_FILES]
    if not args.check:
        io.check_output_targets(paths, overwrite=args.force)
    start = time.perf_counter()
    snapshots = make_route_snapshots(progress=text_bar())
    print(f"hot press at 5 MPa: {time.perf_counter() - start:.1f} s")
    for packing in snapshots:
        m = packing.metadata
        print(f"porosity {m['porosity']:.4f} (union {m['porosity_union']:.4f}), step {m['step']}")
    if args.check:
        same = all(a == b for a, b in zip(snapshots, low_pressure_snapshots(), strict=True))
        print("identical to the shipped 5 MPa samples" if same else "DIFFERENT from the shipped")
        from refdem.samples.platform import ROUTE_ENVIRONMENT, environment_line

        print(f"this run's arithmetic: {environment_line()}")
        if not same:
            print(f"note: the shipped 5 MPa files were made on {ROUTE_ENVIRONMENT}; another CPU "
                  "or BLAS kernel rounds the press's arithmetic differently (docs/samples.md)",
                  file=sys.stderr)
        return 0 if same else 1
    for path, packing in zip(paths, snapshots, strict=True):
        io.write_npz(path, packing, overwrite=args.force)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
