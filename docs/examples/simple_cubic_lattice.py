"""Worked example: the effective conductivity of a simple-cubic lattice of sintered spheres.

A 4 x 4 x 8 simple-cubic lattice of equal NiAl spheres (radius r = 5.6 um,
spacing s = 10 um, so every nearest-neighbour pair overlaps by h = 2r - s)
between two electrode layers.  The network solution is exact: the potential
is uniform on each layer, each of the 16 columns is a chain of 7 equal
branches, and kappa_eff = K_ij / s (MODEL.md 4).

The expected value below does not use refdem: the constant-volume neck
radius is found by bisection on the literal volume balance of MODEL.md 2
(scipy's brentq), and the branch is two hemisphere conductances
1.08 pi kappa a in series (Eqs. 18-19).
"""

import numpy as np
from scipy.optimize import brentq

import refdem

KAPPA = 9.8e5  # bulk NiAl [S/m]
s, r = 10e-6, 5.6e-6

lattice = refdem.gallery.simple_cubic((4, 4, 8), spacing=s, radius=r)
result = refdem.effective_conductivity(lattice.packing, conductivity=KAPPA).value


# --- the independent expectation -------------------------------------------
def lens_volume(r1, r2, h):
    d = r1 + r2 - h
    return np.pi * h**2 * (d**2 + 2 * d * (r1 + r2) - 3 * (r1**2 + r2**2) + 6 * r1 * r2) / (12 * d)


def fill_volume(r1, r2, h, a):
    d = r1 + r2 - h
    x1 = (d**2 + r1**2 - r2**2) / (2 * d)
    x2 = d - x1
    a_c2 = r1**2 - x1**2
    return np.pi * d * (a**2 - a_c2) - 2 * np.pi / 3 * sum(
        x**3 - (rk**2 - a**2) ** 1.5 for x, rk in ((x1, r1), (x2, r2)))


h = 2 * r - s
d = 2 * r - h
a_c = np.sqrt(r**2 - (d / 2) ** 2)
a = brentq(lambda a: fill_volume(r, r, h, a) - lens_volume(r, r, h), a_c, r, xtol=1e-20,
           rtol=1e-15)
k_branch = 1.0 / (2.0 / (1.08 * np.pi * KAPPA * a))
expected = k_branch / s

# The naive volume balance loses ~1e-12 relative to cancellation at this
# overlap (h/r = 0.14); the network solve itself is exact to round-off.
RTOL = 1e-10


def visualize():
    """Potential of every particle against its height."""
    import matplotlib.pyplot as plt

    full = refdem.effective_conductivity(lattice.packing, conductivity=KAPPA)
    figure, axes = plt.subplots(figsize=(4, 3))
    axes.plot(lattice.packing.centers[:, 2] * 1e6, full.potentials * 1e6, "o")
    axes.set_xlabel("height z [um]")
    axes.set_ylabel("potential [uV]")
    axes.set_title(f"kappa_eff = {full.value:.4e} S/m")
    figure.tight_layout()
    return figure
