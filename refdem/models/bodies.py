"""The bodies of the multicontact models: each particle's solid volume, and the neck fills' share.

A particle's body is its sphere minus the caps beyond its contact planes,
plus its share of any neck fill (:func:`particle_volumes`); in a dense
packing part of a fill lies inside other spheres or fills, and
:func:`fill_return` measures (Monte Carlo) the share of the fills' volume that
is new solid, which the exact multicontact model's bodies count.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["FILL_SAMPLES", "fill_return", "particle_volumes"]


def _cap(r: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Volume of the cap of height h of a sphere of radius r [m^3]."""
    h = np.clip(h, 0.0, 2.0 * r)
    return np.pi * h * h * (3.0 * r - h) / 3.0


def _fill_share(r: np.ndarray, x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Volume of a neck fill on one particle's side of the contact plane [m^3].

    The region ``a_c <= rho <= a`` between the sphere and the plane at
    distance x (MODEL.md 2's fill, one term of its sum); zero for ``a <= a_c``.
    """
    ac2 = np.clip(r * r - x * x, 0.0, None)
    a2 = np.maximum(a * a, ac2)
    xp = np.clip(x, 0.0, None)
    share = np.pi * xp * (a2 - ac2) - (2.0 * np.pi / 3.0) * (xp**3 - np.clip(r * r - a2, 0.0, None) ** 1.5)
    return np.maximum(share, 0.0)


def _contact_geometry(pairs, distances, radii):
    r_i, r_j = radii[pairs[:, 0]], radii[pairs[:, 1]]
    d = np.asarray(distances, dtype=float)
    # intersection-plane distances; a centre inside the other sphere's cap is clipped
    x_i = np.clip((d * d + r_i * r_i - r_j * r_j) / (2.0 * d), 1e-3 * r_i, None)
    x_j = np.clip(d - x_i, 1e-3 * r_j, None)
    return r_i, r_j, d, x_i, x_j


def particle_volumes(pairs, distances, radii, neck_radii, *, fill_fraction: float = 1.0) -> np.ndarray:
    """Solid volume of every particle: sphere minus the caps beyond its contact planes plus fills.

    Parameters
    ----------
    pairs : (m, 2) int ndarray
        Contacts [-].
    distances : (m,) ndarray
        Centre distances [m].
    radii : (n,) ndarray
        Particle radii [m].
    neck_radii : (m,) ndarray
        Neck radii [m]; a neck wider than the intersection circle adds its fill.
    fill_fraction : float
        The share of every fill's volume that is counted, in [0, 1] (1: all of
        it; :func:`fill_return` measures the share that no sphere or other
        fill already holds) [-].

    Returns
    -------
    (n,) ndarray
        Volumes [m^3], at least 5 % of the sphere's (caps that overlap one
        another are counted twice; the floor keeps a strongly overlapped
        particle's body finite).
    """
    check_fill_fraction(fill_fraction)
    radii = np.asarray(radii, dtype=float)
    r_i, r_j, d, x_i, x_j = _contact_geometry(pairs, distances, radii)
    a = np.asarray(neck_radii, dtype=float)
    return volumes_from_losses(pairs, np.column_stack(
        volume_losses(r_i, r_j, x_i, x_j, a, fill_fraction)), radii)


def check_fill_fraction(fill_fraction: float) -> None:
    """Refuse a ``fill_fraction`` outside [0, 1] (:func:`particle_volumes`)."""
    if not (np.isfinite(fill_fraction) and 0.0 <= fill_fraction <= 1.0):
        raise InputError(f"fill_fraction must be in [0, 1], got {fill_fraction!r}")


def volume_losses(r_i, r_j, x_i, x_j, a, fill_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """What each side of every contact loses: its cap beyond the plane less its share of the fill [m^3].

    Elementwise per contact (:func:`particle_volumes` sums them per particle).
    """
    f = float(fill_fraction)
    return (_cap(r_i, r_i - x_i) - f * _fill_share(r_i, x_i, a),
            _cap(r_j, r_j - x_j) - f * _fill_share(r_j, x_j, a))


def volumes_from_losses(pairs: np.ndarray, lost: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """:func:`particle_volumes` from the losses ``(m, 2)`` of :func:`volume_losses` [m^3]."""
    n = radii.size
    sphere = 4.0 / 3.0 * np.pi * radii**3
    total = (np.bincount(pairs[:, 0], weights=lost[:, 0], minlength=n)
             + np.bincount(pairs[:, 1], weights=lost[:, 1], minlength=n))
    return np.maximum(sphere - total, 0.05 * sphere)


#: Monte Carlo points of :func:`fill_return` (standard error <= 0.5 / sqrt(samples), about
#: 0.002 on the snapshots: a body's volume to ~3e-4; 0.27 s on a snapshot) [-].
FILL_SAMPLES = 30_000


#: Contacts per chunk of :func:`_fill_cylinders` (its temporaries stay in the cache) [-].
_CYLINDER_CHUNK = 1 << 16


def _fill_cylinders(pairs, centers, radii, neck_radii):
    """The cylinder of every neck fill: start, axis, length, radius; and which contacts have one.

    A fill is the cylinder of radius a about the contact axis between the
    points where the two spheres' surfaces are at distance a from the axis,
    less the two spheres (MODEL.md 2; the body of
    :func:`refdem.continuum.voxelize`'s fills).  Elementwise per contact, by
    chunks on every thread (the same bits as one pass).
    """
    from ..parallel import for_chunks

    m = pairs.shape[0]
    a = np.asarray(neck_radii, dtype=float)
    start, axis = np.empty((m, 3)), np.empty((m, 3))
    length, has = np.empty(m), np.empty(m, dtype=bool)

    def chunk(lo: int, hi: int) -> None:
        start[lo:hi], axis[lo:hi], length[lo:hi], _, has[lo:hi] = _fill_cylinders_of(
            pairs[lo:hi], centers, radii, a[lo:hi])

    for_chunks(chunk, m, _CYLINDER_CHUNK)
    return start, axis, length, a, has


def _fill_cylinders_of(pairs, centers, radii, neck_radii):
    """:func:`_fill_cylinders` of some contacts, in one pass."""
    separation = centers[pairs[:, 1]] - centers[pairs[:, 0]]
    d = np.sqrt(np.einsum("ka,ka->k", separation, separation))
    a = np.asarray(neck_radii, dtype=float)
    r_i, r_j, _, x_i, x_j = _contact_geometry(pairs, d, radii)
    t0 = np.sqrt(np.clip(r_i * r_i - a * a, 0.0, None))
    t1 = d - np.sqrt(np.clip(r_j * r_j - a * a, 0.0, None))
    axis = separation / d[:, None]
    share = _fill_share(r_i, x_i, a) + _fill_share(r_j, x_j, a)
    # a neck at the intersection circle has none (t1 - t0 is then round-off)
    has = (t1 > t0) & (share > 1e-9 * np.pi * a * a * d)
    return centers[pairs[:, 0]] + t0[:, None] * axis, axis, t1 - t0, a, has


def fill_return(centers: np.ndarray, radii: np.ndarray, pairs: np.ndarray,
                neck_radii: np.ndarray, *, samples: int = FILL_SAMPLES, seed: int = 0,
                among: np.ndarray | None = None) -> tuple[float, float]:
    r"""The fraction of the neck fills' volume that is solid the spheres and other fills lack.

    A neck fill (a neck wider than the intersection circle) adds the volume
    of :func:`_fill_share` on each side of its contact plane to the bodies of
    :func:`particle_volumes`; in a dense packing part of it lies inside other
    spheres or other fills, and the solid the fills add (the continuum's union
    of spheres and fills less the union of spheres) is only a fraction ``f``
    of their summed volume.  Estimated by Monte Carlo: points uniform in the
    fills (a contact drawn in proportion to its cylinder's volume, a point
    uniform in the cylinder, kept if outside the contact's two spheres), each
    weighted ``1/m`` if no sphere covers it and it lies in ``m`` fills, 0 if a
    sphere does; ``f`` is the mean weight (unbiased: the points' density is
    proportional to ``m``).

    Parameters
    ----------
    centers, radii : ndarray
        The spheres [m].
    pairs : (m, 2) int ndarray
        Contacts [-].
    neck_radii : (m,) ndarray
        Neck radii [m].
    samples : int
        Monte Carlo points [-].
    seed : int
        Seed of the random generator [-].
    among : (m,) bool ndarray, optional
        Draw the points from these contacts' fills only (the others still
        count as covering) [-].

    Returns
    -------
    fraction, standard_error : float
        ``f`` in [0, 1] (1 when no contact has a fill) and its standard error [-].
    """
    from scipy.spatial import cKDTree

    from ..geometry.packing import PARALLEL_SEARCH, covered_by_spheres
    from ..parallel import map_parts

    centers = np.asarray(centers, dtype=float)
    radii = np.asarray(radii, dtype=float)
    pairs = np.asarray(pairs)
    start, axis, length, a, has = _fill_cylinders(pairs, centers, radii, neck_radii)
    source = has if among is None else has & np.asarray(among, dtype=bool)
    if not source.any():
        return 1.0, 0.0
    rng = np.random.default_rng(seed)
    volume = np.where(source, np.pi * a * a * length, 0.0)  # the cylinders' volumes
    # rng.choice(volume.size, size, p=volume / volume.sum()) with its cumulative
    # distribution built once instead of every round (the same draws, the same bits)
    cdf = (volume / volume.sum()).cumsum()
    cdf /= cdf[-1]
    points = []
    kept = 0
    for _ in range(64):  # each round keeps about half of its points or more
        if kept >= samples:
            break
        k = cdf.searchsorted(rng.random(2 * (samples - kept) + 64), side="right")
        u = axis[k]
        # an orthonormal frame about each axis
        helper = np.where(np.abs(u[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        e1 = np.cross(u, helper)
        e1 /= np.linalg.norm(e1, axis=1)[:, None]
        e2 = np.cross(u, e1)
        rho = a[k] * np.sqrt(rng.random(k.size))
        phi = 2.0 * np.pi * rng.random(k.size)
        x = (start[k] + (length[k] * rng.random(k.size))[:, None] * u
             + (rho * np.cos(phi))[:, None] * e1 + (rho * np.sin(phi))[:, None] * e2)
        outside = np.ones(k.size, dtype=bool)
        for end in (0, 1):
            offset = x - centers[pairs[k, end]]
            outside &= np.einsum("ka,ka->k", offset, offset) > radii[pairs[k, end]] ** 2
        take = np.flatnonzero(outside)[: samples - kept]
        points.append(x[take])
        kept += take.size
    x = np.concatenate(points)
    if x.shape[0] == 0:
        return 1.0, 0.0
    weight = (~covered_by_spheres(x, centers, radii)).astype(float)
    # m: the cylinders holding each uncovered point (its own among them), one tree
    # search per class of reach (half-length plus radius, a factor 2 each)
    free = np.flatnonzero(weight > 0.0)
    fills = np.flatnonzero(has)
    reach = 0.5 * length[fills] + a[fills]
    middle = start[fills] + 0.5 * length[fills, None] * axis[fills]
    count = np.zeros(free.size)
    if free.size:
        tree = cKDTree(x[free])
        classes = np.floor(np.log2(float(reach.max()) / reach)).astype(np.int64)
        for c in np.unique(classes):
            members, centres = fills[classes == c], middle[classes == c]
            class_reach = float(reach[classes == c].max())

            def search(lo: int, hi: int, members=members, centres=centres,
                       class_reach=class_reach) -> np.ndarray:
                # one part of the class's fills per thread: integer counts, summed exactly
                found = tree.sparse_distance_matrix(cKDTree(centres[lo:hi]), class_reach,
                                                    output_type="ndarray")
                q, fill = found["i"], members[lo:hi][found["j"]]
                offset = x[free[q]] - start[fill]
                t = np.einsum("ka,ka->k", offset, axis[fill])
                rho2 = np.einsum("ka,ka->k", offset, offset) - t * t
                inside = (t >= 0.0) & (t <= length[fill]) & (rho2 <= a[fill] ** 2)
                return np.bincount(q[inside], minlength=free.size)

            for part in map_parts(search, members.size, minimum=PARALLEL_SEARCH):
                count += part
    weight[free] /= np.maximum(count, 1.0)
    return float(np.mean(weight)), float(np.std(weight) / np.sqrt(weight.size))
