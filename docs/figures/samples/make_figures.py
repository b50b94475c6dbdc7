"""Write the figures and numbers of docs/samples.md from the shipped paper snapshots.

Usage::

    python docs/figures/samples/make_figures.py

Reads the shipped loose packing and the four hot-pressed snapshots
(:func:`refdem.samples.snapshots.paper_snapshots`), runs the fast geometric
mode on the same loose packing for comparison, and writes into this
directory, through :func:`refdem.samples.characterise.write_report`:

- ``hot_press_necks.png``, ``hot_press_trends.png``, ``hot_press_psd.png``,
  ``hot_press_numbers.json`` (the shipped snapshots);
- ``geometric_necks.png``, ``geometric_trends.png``, ``geometric_numbers.json``;
- ``modes_medians.png``: median a / r_min against porosity for both modes.
"""

import pathlib
import time

import numpy as np
from matplotlib.figure import Figure

from refdem.samples import compact_geometric
from refdem.samples.characterise import neck_statistics, write_report
from refdem.samples.snapshots import paper_loose, paper_snapshots, recipe_psd

HERE = pathlib.Path(__file__).resolve().parent


def main() -> None:
    """Write every figure and the numbers (about two minutes for the geometric run)."""
    loose, pressed = paper_loose(), paper_snapshots()
    psd = recipe_psd(loose.metadata["recipe"])
    start = time.perf_counter()
    geometric = compact_geometric(loose, [s.metadata["porosity_target"] for s in pressed])
    print(f"geometric mode: {time.perf_counter() - start:.1f} s")
    write_report(pressed, HERE, psd=psd, prefix="hot_press_", start=loose)
    write_report(geometric, HERE, prefix="geometric_")
    figure = Figure(figsize=(5.0, 3.6), dpi=110)
    axes = figure.add_subplot()
    for name, snapshots, marker in (("hot press (DEM)", pressed, "o-"), ("geometric", geometric, "s--")):
        porosity = [s.porosity() for s in snapshots]
        for correction, fill in ((False, "none"), (True, "full")):
            medians = [neck_statistics(s, correction=correction).median for s in snapshots]
            label = f"{name}, {'corrected' if correction else 'capped only'}"
            axes.plot(porosity, medians, marker, fillstyle=fill, label=label)
    axes.invert_xaxis()
    axes.set_xlabel("porosity (sum of spheres)")
    axes.set_ylabel("median a / r_min")
    axes.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(HERE / "modes_medians.png")
    for name, snapshots in (("hot_press", pressed), ("geometric", geometric)):
        for s in snapshots:
            raw = neck_statistics(s, correction=False)
            print(f"{name} porosity {s.porosity():.3f}: median a/r_min {np.median(raw.ratios):.3f} "
                  f"(capped only)")


if __name__ == "__main__":
    main()
