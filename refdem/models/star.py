r"""The multicontact particle model: branch conductances that see each particle's whole neck set.

The paper's network gives every contact of a particle its own half-particle
conductance (Eq. 19, ``1.08 pi kappa a``), as if each neck had the whole
hemisphere behind it: a particle with Z large necks counts Z independent
half-particles joined at a perfectly conducting centre, and the network then
exceeds the bulk conductivity on dense packings (docs/paper.md,
docs/continuum.md).  This model keeps the star network (one node per
particle, one conductance per contact, the same cost per solve) but splits
each particle into two parts (docs/continuum.md, "A network model that meets
the continuum"):

- **The body**: the particle's solid, of volume ``V_i`` (the sphere minus
  the caps beyond its contact planes, plus its share of any neck fill), in
  which the potential is taken linear, ``V_i + E_i . (x - c_i)``; its
  dissipation is ``kappa V_i |E_i|^2``.  This is the dipole (l = 1) part of
  the particle's field, the one that carries current through it.
- **The ports**: at each neck, the part of the resistance that the linear
  field misses (the constriction into the neck), ``1 / g_c``.  It follows
  from the half-particle law ``g_h`` of an isolated neck (the FEM law of the
  neck's body: :func:`flat_cut` for a neck at the intersection circle,
  :func:`refdem.conductance.fem_table` for a neck with a fill) by taking out
  the body's share in that FEM configuration:

  .. math:: \frac{1}{g_c} = \frac{1}{g_h} - \frac{2 \ell^2}{\kappa V_{chain}},

  with ``ell`` the distance from the centre to the neck face and
  ``V_chain`` the volume of a particle with two such necks opposite each
  other.  So a chain of particles with two opposite necks is reproduced
  exactly: two half-particles in series.

Ports and body together give each particle an element with one node and a
linear field; the field is eliminated by its mean-field response to a
locally uniform macroscopic gradient ``G`` (the neighbours' potentials
affine in their positions).  With ``ell_ik`` the lever arm of contact k on
particle i, ``n_k`` its unit normal, ``K_c = 1/(1/g_ci + 1/g_cj [+ 1/K_gb])``
the port pair (with the grain-boundary layer of Eq. 26 when modelled) and
``d_k`` the centre distance, the dipole balance ``kappa V_i E_i = -sum_k q_k
ell_ik n_k`` gives ``E_i = A_i G`` with

.. math::

    A_i = \left(\kappa V_i I + S_2\right)^{-1} S_1, \quad
    S_1 = \sum_k K_c d_k \ell_{ik} n_k n_k^T, \quad
    S_2 = \sum_k K_c (\ell_{ik} + \ell_{jk}) \ell_{ik} n_k n_k^T,

and the branch conductance is the current per centre-to-centre drop,

.. math::

    K_{ij} = K_c \left[1 - \frac{\ell_{ik}\, n^T A_i n + \ell_{jk}\, n^T A_j n}{d}\right].

Limits: small necks (``K_c`` small against ``kappa V / ell^2``): ``A -> 0``
and ``K -> K_c``, the constriction; a chain: exactly the FEM series
``g_h / 2``; space-filling cells with large necks: ``K -> kappa V n^T S^-1 n
K_c ...``, the two-point flux of the cells (``kappa A / d`` for a cube).
Cost: the sums over contacts and one 3 x 3 solve per particle.

Validity: derived, no fitted parameter; checked against the continuum
(:mod:`refdem.continuum`) on the snapshot boxes, lattices and held-out
packings in docs/continuum.md, with the measured deviations.  The
half-particle law of a filled neck is the equal-sphere constant-volume table
(:data:`refdem.conductance.FEM_TABLE_K`) at ``a / r_i``, used for any fill
(Coble's fill differs; not separately calibrated).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from ..errors import InputError
from ..parallel import for_chunks
from .bodies import (
    _cap,
    _contact_geometry,
    _fill_share,
    check_fill_fraction,
    volume_losses,
    volumes_from_losses,
)
from .conductance import GrainBoundary, check_conductivity, fem_table, ratio_spline
from .network import NetworkModel

__all__ = [
    "FLAT_CUT_A_OVER_R",
    "FLAT_CUT_K",
    "flat_cut",
    "response_conductances",
    "Geometry",
    "geometry",
    "conductances",
    "ports_in_series",
    "port_pairs",
    "branch_conductances",
    "StarModel",
]

#: a/r of the flat-cut table [-].
FLAT_CUT_A_OVER_R = (0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 0.99)
#: K / (pi kappa r) of the flat-cut half particle at :data:`FLAT_CUT_A_OVER_R` [-]: the sphere
#: cut by the plane ``z = sqrt(r^2 - a^2)`` (face radius a, the intersection circle of a
#: geometric neck), the face and the equatorial disc at fixed potentials, all else insulated;
#: axisymmetric P2 FEM over four nested meshes, Richardson-extrapolated (verification/fem.py
#: ``flat_cut_body``; verification/test_multicontact.py recomputes every entry).
FLAT_CUT_K = (
    0.0125487834, 0.0248486337, 0.0608047148, 0.1189424440, 0.1761796158, 0.2335163005,
    0.3516125040, 0.4794577316, 0.6249757354, 0.8010542983, 1.0332279954, 1.3859404477,
    1.6643161988, 2.1115149629, 3.0807843338, 7.0384969188,
)


@functools.cache
def _flat_cut_spline():
    return ratio_spline(FLAT_CUT_A_OVER_R, FLAT_CUT_K)


def flat_cut(neck_radii: np.ndarray, radii: np.ndarray, conductivity: float) -> np.ndarray:
    r"""Half-particle conductance of a geometric neck: the sphere cut flat at the neck circle.

    .. math:: g_h = \frac{\pi \kappa a}{s(a / r)}

    with s a cubic spline of :math:`\pi \kappa a / K` through
    :data:`FLAT_CUT_K` and the exact small-neck limit ``s(0) = pi / 4``
    (the constriction ``4 kappa a``).

    Parameters
    ----------
    neck_radii : ndarray
        Neck radius a [m], ``0 < a < r`` (the table ends at a/r = 0.99).
    radii : ndarray
        Particle radius r [m].
    conductivity : float
        Bulk conductivity kappa [S/m].

    Returns
    -------
    ndarray
        Conductance between the cut face and the equatorial plane [S].
    """
    a = np.asarray(neck_radii, dtype=float)
    t = a / np.asarray(radii, dtype=float)
    if np.any(~((t > 0.0) & (t <= 1.0))):
        raise InputError("flat_cut needs 0 < a/r <= 1")
    return np.pi * conductivity * a / _flat_cut_spline()(np.minimum(t, FLAT_CUT_A_OVER_R[-1]))


def _port(a, r, x, conductivity, body_stiffness=1.0):
    """Half-particle law, lever arm and port conductance of one side of every contact.

    ``body_stiffness`` beta scales the body (``beta kappa V``); the port takes the rest of
    the FEM half-particle resistance, so a chain stays two FEM half-particles in series.
    """
    flat = a * a <= (r * r - x * x) * (1.0 + 1e-9)
    law = np.where(flat, flat_cut(np.minimum(a, r * FLAT_CUT_A_OVER_R[-1]), r, conductivity),
                   fem_table(np.minimum(a, r), r, conductivity))
    arm = np.where(flat, np.sqrt(np.clip(r * r - a * a, 0.0, None)), x)
    sphere = 4.0 / 3.0 * np.pi * r**3
    chain = sphere - 2.0 * _cap(r, r - arm) + np.where(flat, 0.0, 2.0 * _fill_share(r, x, a))
    inverse = 1.0 / law - 2.0 * arm * arm / (body_stiffness * conductivity * chain)
    # the body cannot take more than the whole half-particle resistance
    return np.where(inverse > 0.05 / law, 1.0 / np.maximum(inverse, 0.05 / law), law / 0.05), arm


_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
#: Contacts per chunk of :func:`geometry` (its temporaries stay in the cache) [-].
_CHUNK = 1 << 16


def _moment(pairs, normal, w_i, w_j, n):
    """``sum_k w_k n_k n_k^T`` per particle, from both ends of every contact: (n, 3, 3)."""
    out = np.empty((n, 3, 3))
    for p, q in _PAIRS:
        product = normal[:, p] * normal[:, q]
        value = (np.bincount(pairs[:, 0], weights=w_i * product, minlength=n)
                 + np.bincount(pairs[:, 1], weights=w_j * product, minlength=n))
        out[:, p, q] = value
        out[:, q, p] = value
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class Geometry:
    """What the multicontact conductances need that no conductivity parameter changes.

    Attributes
    ----------
    pairs : (m, 2) int ndarray
        Contacts [-].
    distances : (m,) ndarray
        Centre distances d [m].
    normals : (m, 3) ndarray
        Unit vectors from ``pairs[:, 0]`` to ``pairs[:, 1]`` [-].
    arms : (m, 2) ndarray
        Lever arms ``ell`` of the two ports [m].
    ports : (m, 2) ndarray
        Port conductances ``g_c`` per unit bulk conductivity [m] (``g_c = kappa ports``).
    neck_radii : (m,) ndarray
        Neck radii [m].
    volumes : (n,) ndarray
        Body stiffness per unit bulk conductivity, ``beta V_i`` [m^3] (V_i from
        :func:`particle_volumes`; beta = 1 unless :func:`geometry` was given another).
    """

    pairs: np.ndarray
    distances: np.ndarray
    normals: np.ndarray
    arms: np.ndarray
    ports: np.ndarray
    neck_radii: np.ndarray
    volumes: np.ndarray

    def __repr__(self) -> str:
        return f"multicontact.Geometry({len(self.distances)} contacts, {self.volumes.size} bodies)"


def geometry(pairs: np.ndarray, separations: np.ndarray, radii: np.ndarray,
             neck_radii: np.ndarray, *, body_stiffness: float = 1.0,
             fill_fraction: float = 1.0) -> Geometry:
    """Ports, lever arms and bodies of every contact and particle (computed once per scene).

    Parameters are those of :func:`branch_conductances`; ``body_stiffness`` beta scales
    every body to ``beta kappa V_i`` with the ports recalibrated so that a chain still
    gives two FEM half-particles in series (1 for the mean-field model of this module;
    :mod:`refdem.multicontact_exact` uses its calibrated value).  ``fill_fraction`` is
    the share of the neck fills' volume the bodies count (:func:`particle_volumes`; 1
    for the mean-field model, :func:`refdem.models.bodies.fill_return` for the exact one); the ports keep
    the isolated chain's whole fills, as in the FEM configuration they come from.
    """
    if not (np.isfinite(body_stiffness) and body_stiffness > 0.0):
        raise InputError(f"body_stiffness must be finite and > 0, got {body_stiffness!r}")
    check_fill_fraction(fill_fraction)
    pairs = np.asarray(pairs)
    radii = np.asarray(radii, dtype=float)
    a = np.asarray(neck_radii, dtype=float)
    separations = np.asarray(separations, dtype=float)
    m = pairs.shape[0]
    d, normals = np.empty(m), np.empty((m, 3))
    arms, ports, lost = np.empty((m, 2)), np.empty((m, 2)), np.empty((m, 2))

    def chunk(lo: int, hi: int) -> None:
        # every quantity is elementwise per contact: chunks give the bits of one pass
        sep = separations[lo:hi]
        r_i, r_j, dd, x_i, x_j = _contact_geometry(
            pairs[lo:hi], np.sqrt(np.einsum("ka,ka->k", sep, sep)), radii)
        d[lo:hi] = dd
        normals[lo:hi] = sep / dd[:, None]
        ports[lo:hi, 0], arms[lo:hi, 0] = _port(a[lo:hi], r_i, x_i, 1.0, body_stiffness)
        ports[lo:hi, 1], arms[lo:hi, 1] = _port(a[lo:hi], r_j, x_j, 1.0, body_stiffness)
        lost[lo:hi, 0], lost[lo:hi, 1] = volume_losses(r_i, r_j, x_i, x_j, a[lo:hi],
                                                       fill_fraction)

    for_chunks(chunk, m, _CHUNK)
    return Geometry(pairs, d, normals, arms, ports, a,
                    body_stiffness * volumes_from_losses(pairs, lost, radii))


def ports_in_series(ports: np.ndarray) -> np.ndarray:
    """``p_i p_j / (p_i + p_j)``: each contact's two ports in series, per unit conductivity [m]."""
    return ports[:, 0] * ports[:, 1] / (ports[:, 0] + ports[:, 1])


def port_pairs(series: np.ndarray, kappa: float, grain_boundary: GrainBoundary | None,
               neck_radii: np.ndarray | None) -> np.ndarray:
    """``K_c``: the ports in series (:func:`ports_in_series`) and the grain-boundary layer [S].

    ``kappa p_s``, with a layer ``1 / (1 / K + 1 / K_gb)`` (``neck_radii`` is
    read only then).  The star and the exact models share it.
    """
    k = kappa * series
    if grain_boundary is not None:
        k = 1.0 / (1.0 / k + 1.0 / grain_boundary.conductances(neck_radii, kappa))
    return k


def conductances(geo: Geometry, *, conductivity: float,
                 grain_boundary: GrainBoundary | None = None) -> np.ndarray:
    """Branch conductances of :func:`branch_conductances` from a precomputed :class:`Geometry` [S]."""
    kappa = check_conductivity(conductivity)
    pairs, d, normal = geo.pairs, geo.distances, geo.normals
    l_i, l_j = geo.arms[:, 0], geo.arms[:, 1]
    k_c = port_pairs(ports_in_series(geo.ports), kappa, grain_boundary, geo.neck_radii)
    n = geo.volumes.size
    both = l_i + l_j
    s1 = _moment(pairs, normal, k_c * d * l_i, k_c * d * l_j, n)
    s2 = _moment(pairs, normal, k_c * both * l_i, k_c * both * l_j, n)
    body = kappa * geo.volumes
    for k in range(3):
        s2[:, k, k] += body
    return response_conductances(geo, k_c, np.linalg.solve(s2, s1))


def response_conductances(geo: Geometry, k_c: np.ndarray, response: np.ndarray) -> np.ndarray:
    """Branch conductances for body fields ``E_i = A_i G`` (``response``: A, shape (n, 3, 3)) [S].

    The current per centre-to-centre drop of each contact for a gradient along its
    normal, ``K_c [1 - (ell_i n.A_i n + ell_j n.A_j n) / d]``, at least a thousandth of
    the port pair ``k_c`` (guards round-off).  :func:`conductances` passes the mean
    field's A.
    """
    pairs, normal = geo.pairs, geo.normals
    p_i = np.einsum("ka,kab,kb->k", normal, response[pairs[:, 0]], normal)
    p_j = np.einsum("ka,kab,kb->k", normal, response[pairs[:, 1]], normal)
    k = k_c * (1.0 - (geo.arms[:, 0] * p_i + geo.arms[:, 1] * p_j) / geo.distances)
    return np.maximum(k, 1e-3 * k_c)


def branch_conductances(pairs: np.ndarray, separations: np.ndarray, radii: np.ndarray,
                        neck_radii: np.ndarray, *, conductivity: float,
                        grain_boundary: GrainBoundary | None = None) -> np.ndarray:
    """Branch conductance of every contact in the multicontact model (module docstring).

    Parameters
    ----------
    pairs : (m, 2) int ndarray
        Contacts [-].
    separations : (m, 3) ndarray
        ``c_j - c_i`` of every contact (for a periodic packing, to the image of j) [m].
    radii : (n,) ndarray
        Particle radii [m].
    neck_radii : (m,) ndarray
        Neck radius of each contact [m].
    conductivity : float
        Bulk conductivity kappa [S/m].
    grain_boundary : GrainBoundary, optional
        Grain-boundary layer (Eq. 26), in series with the ports of each contact.

    Returns
    -------
    (m,) ndarray
        Branch conductances [S], finite and > 0.
    """
    return conductances(geometry(pairs, separations, radii, neck_radii),
                        conductivity=conductivity, grain_boundary=grain_boundary)


class StarModel(NetworkModel):
    """The multicontact star network as a model (module docstring): one branch per contact.

    Its branch conductances see each particle's whole set of necks
    (:func:`conductances` on the geometry's :attr:`refdem.models.scene.Geometry.multicontact`,
    computed once per geometry); everything else is :class:`NetworkModel`'s.
    """

    name = "multicontact"
    title = "the multicontact star network (linear bodies, mean-field response)"

    def __init__(self) -> None:
        self.law = None

    def _conductances(self, geometry, conductivity: float,
                      grain_boundary: GrainBoundary | None) -> np.ndarray:
        return conductances(geometry.multicontact, conductivity=conductivity,
                            grain_boundary=grain_boundary)
