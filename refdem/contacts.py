"""Contact detection (MODEL.md section 1).

Two particles are in contact when their centre distance is smaller than the
sum of their radii; the overlap is ``h = r_i + r_j - d > 0``.  Tangent pairs
(``h == 0``) have no neck and are not contacts.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from .errors import CoincidentCentresError
from .packing import Packing

__all__ = ["Contacts", "find_contacts"]


@dataclasses.dataclass(frozen=True)
class Contacts:
    """Overlapping pairs of a packing, one row per contact.

    Attributes
    ----------
    pairs : (m, 2) int64 ndarray
        Particle indices with ``pairs[:, 0] < pairs[:, 1]``, sorted
        lexicographically [-].
    distances : (m,) ndarray
        Centre distances ``d`` [m].
    overlaps : (m,) ndarray
        Overlaps ``h = r_i + r_j - d > 0`` [m].
    n_particles : int
        Number of particles of the packing [-].
    """

    pairs: np.ndarray
    distances: np.ndarray
    overlaps: np.ndarray
    n_particles: int

    def __post_init__(self) -> None:
        for name in ("pairs", "distances", "overlaps"):
            getattr(self, name).flags.writeable = False

    def __len__(self) -> int:
        return int(self.pairs.shape[0])

    def coordination(self) -> np.ndarray:
        """Return the number of contacts of each particle, shape (n,) [-]."""
        return np.bincount(self.pairs.ravel(), minlength=self.n_particles)


def _candidate_pairs(centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Return all pairs whose centre distance is below ``r_i + r_j`` (superset allowed)."""
    n = radii.shape[0]
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    tree = cKDTree(centers)
    # Size classes keep the search radius tight for polydisperse packings:
    # spheres are split at radius r_max / 2, small-small pairs are searched
    # with 2 * (r_max / 2) and every pair involving a large sphere with the
    # full 2 r_max.  For a ratio r_max / r_min of 15 this avoids most of the
    # candidate pairs a single cut-off of 2 r_max would produce.
    r_max = float(np.max(radii))
    large = radii > 0.5 * r_max
    if np.count_nonzero(large) > 0.5 * n:
        return tree.query_pairs(2.0 * r_max, output_type="ndarray").astype(np.int64, copy=False)
    small_index = np.flatnonzero(~large)
    large_index = np.flatnonzero(large)
    small_tree = cKDTree(centers[small_index])
    small_r = float(np.max(radii[small_index]))
    small_pairs = small_tree.query_pairs(2.0 * small_r, output_type="ndarray")
    blocks = [small_index[small_pairs]]
    # Pairs with at least one large sphere: query each large sphere's ball.
    neighbours = tree.query_ball_point(centers[large_index], radii[large_index] + r_max)
    counts = np.fromiter((len(item) for item in neighbours), dtype=np.int64, count=len(neighbours))
    if counts.sum():
        others = np.concatenate([np.asarray(item, dtype=np.int64) for item in neighbours if item])
        owners = np.repeat(large_index, counts)
        keep = (others != owners) & (~large[others] | (others > owners))
        blocks.append(np.column_stack([owners[keep], others[keep]]))
    pairs = np.concatenate(blocks).astype(np.int64)
    return np.sort(pairs, axis=1)


def find_contacts(packing: Packing) -> Contacts:
    """Find every overlapping pair of spheres.

    Parameters
    ----------
    packing : Packing
        The spheres.

    Returns
    -------
    Contacts
        Pairs with ``i < j`` in lexicographic order, their centre distances
        [m] and overlaps ``h = r_i + r_j - d > 0`` [m].

    Raises
    ------
    CoincidentCentresError
        If two particles share a centre (no neck geometry exists).

    Notes
    -----
    Uses :class:`scipy.spatial.cKDTree` with two size classes so that
    polydisperse packings do not pay for a cut-off set by the largest sphere.
    """
    centers, radii = packing.centers, packing.radii
    pairs = _candidate_pairs(centers, radii)
    i, j = pairs[:, 0], pairs[:, 1]
    # Squared distances one coordinate at a time (no (m, 3) temporaries), a
    # slightly generous pre-filter on them, then the exact test h > 0.
    squared = np.zeros(i.shape[0])
    for axis in range(3):
        column = np.ascontiguousarray(centers[:, axis])
        squared += (column[i] - column[j]) ** 2
    reach = radii[i] + radii[j]
    near = squared <= reach * reach * (1.0 + 8.0 * np.finfo(float).eps)
    i, j, squared, reach = i[near], j[near], squared[near], reach[near]
    distances = np.sqrt(squared)
    overlaps = reach - distances
    keep = overlaps > 0
    i, j, distances, overlaps = i[keep], j[keep], distances[keep], overlaps[keep]
    coincident = np.flatnonzero(distances == 0)
    if coincident.size:
        a, b = i[coincident[0]], j[coincident[0]]
        raise CoincidentCentresError(
            f"{coincident.size} pair(s) of particles share a centre, first: particles {a} and {b} "
            f"at {centers[a].tolist()}"
        )
    order = np.argsort(i * np.int64(packing.n) + j)
    pairs = np.column_stack([i[order], j[order]])
    return Contacts(pairs, distances[order], overlaps[order], packing.n)
