"""Builders and bookkeeping for the stress tests (verification/test_stress.py)."""

from __future__ import annotations

import dataclasses

import numpy as np

import refdem
from refdem.errors import RefdemError

#: Radius of the spheres of the hand-built packings [m].
R = 1e-6


def chain(overlaps, radii=None, *, x=0.0, y=0.0, z0=None):
    """Centres and radii of spheres in a row along z with the given pair overlaps [m]."""
    overlaps = np.asarray(overlaps, dtype=float)
    radii = np.full(overlaps.size + 1, R) if radii is None else np.asarray(radii, dtype=float)
    z = np.empty(radii.size)
    z[0] = radii[0] if z0 is None else z0
    for k, h in enumerate(overlaps):
        z[k + 1] = z[k] + radii[k] + radii[k + 1] - h
    centers = np.c_[np.full(radii.size, x), np.full(radii.size, y), z]
    return centers, radii


def box_for(centers, radii, half_width):
    """A box whose z planes touch the lowest and the highest sphere of ``centers``."""
    low = float(np.min(centers[:, 2] - radii))
    high = float(np.max(centers[:, 2] + radii))
    return refdem.Box([-half_width, -half_width, low], [half_width, half_width, high])


def cubic_block(shape, spacing, origin):
    """Centres of a simple-cubic block of ``shape`` sites, spacing ``spacing`` [m]."""
    grid = np.stack(np.meshgrid(*(np.arange(s) for s in shape), indexing="ij"), -1)
    return grid.reshape(-1, 3) * spacing + np.asarray(origin, dtype=float)


def series_current(conductances, voltage):
    """Current through branches in series [A]."""
    return voltage / float(np.sum(1.0 / np.asarray(conductances, dtype=float)))


@dataclasses.dataclass
class Outcome:
    """What one solver did on one stress case."""

    solver: str
    kind: str  # "right", "typed", "wrong", "untyped"
    error: float = float("nan")
    conservation: float = float("nan")
    residual: float = float("nan")
    message: str = ""


def classify(solver: str, run, reference: float, tolerance: float) -> Outcome:
    """Run ``run()`` -> (I_top, I_bottom, relative residual, I) and classify it.

    I is the current refdem reports (its dissipated power over dV, summed
    branch by branch).  "right": I is within ``tolerance`` (relative) of
    ``reference``; "typed": a RefdemError was raised; "wrong": a result
    outside the tolerance; "untyped": any other exception.
    """
    try:
        i_top, i_bottom, residual, current = run()
    except RefdemError as error:
        return Outcome(solver, "typed", message=f"{type(error).__name__}: {error}")
    except Exception as error:  # the point: catch the untyped ones
        return Outcome(solver, "untyped", message=f"{type(error).__module__}."
                       f"{type(error).__name__}: {error}")
    error = abs(current - reference) / abs(reference)
    conservation = abs(i_top + i_bottom) / abs(reference)
    kind = "right" if error <= tolerance else "wrong"
    return Outcome(solver, kind, error, conservation, residual)
