r"""The multicontact model solved exactly: every particle's body field is an unknown.

:mod:`refdem.multicontact` gives each particle a body with a linear field
``V_i + E_i . (x - c_i)`` and a port per neck, and eliminates ``E_i`` by its
mean-field response to the macroscopic gradient, so that the network stays
one conductance per contact.  That elimination fixes every body's field to
what a locally affine neighbourhood imposes; it is exact on a lattice (every
particle alike) and too stiff on a random packing (8-12 % above the exact
minimum on the comparison cases of docs/continuum.md).  Here the model is
solved as it stands: the unknowns are ``V_i`` and ``E_i`` of every particle
(4 per particle), and the energy

.. math::

    W = \sum_k K_{c,k} \left[(V_i + \ell_{ik}\, n_k \cdot E_i)
                              - (V_j - \ell_{jk}\, n_k \cdot E_j)\right]^2
        + \sum_i \beta \kappa V_i |E_i|^2

is minimised with ``V`` fixed on the electrodes (``K_c`` the port pair with
the grain-boundary layer in series, ``ell`` the lever arms, ``n_k`` the unit
normal from i to j: :class:`refdem.multicontact.Geometry`).  The stationarity
conditions are Kirchhoff's law at every free particle (the ``V`` rows) and
the dipole balance of every body (the ``E`` rows); the matrix is symmetric
positive definite on the free unknowns.

``beta`` (:data:`BODY_STIFFNESS`) is the model's one calibrated constant.
The chain (two opposite necks) fixes the sum of a body's and its ports'
resistance (two FEM half-particles in series) but not how it is split
between them; beta sets the split (a body ``beta kappa V``, the ports the
rest of the chain's resistance).  It was fitted on single-particle cells
with several necks (simple-cubic, BCC and FCC lattice cells, where this
model and the mean field coincide) against the continuum, and validated on
random packings that played no part in the fit (docs/continuum.md, "The
exact multicontact model").

Cost: 4 unknowns per particle and 16 matrix entries per contact end pair
(about 16x the star network's entries); solved by a sparse Cholesky
factorisation (CHOLMOD when installed, else SuperLU).  Meant for packings of
up to some 10^5 particles; the star network of :mod:`refdem.multicontact` is
the scalable model.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import multicontact
from .conductance import GrainBoundary, check_conductivity
from .effective import PorosityBounds, interior_value
from .errors import ConvergenceError, InputError
from .packing import Packing
from .scene import Scene, check_layer, prepare

__all__ = ["BODY_STIFFNESS", "ExactResult", "solve", "effective_conductivity"]

#: beta: the body stiffness ``beta kappa V_i`` of the exact model [-], fitted on the 11
#: lattice cells (simple cubic r/s 0.52-0.7, BCC 0.44-0.48, FCC 0.37-0.44) against the
#: continuum (``calibration`` in scripts/continuum_comparison.py, its grid and rms in
#: docs/multicontact_calibration.json; docs/continuum.md).
BODY_STIFFNESS = 1.3

#: Largest relative imbalance the solution check accepts (Kirchhoff, I_top + I_bottom,
#: power against I dV) for a direct solve [-].
CHECK_TOLERANCE = 1e-8


@dataclasses.dataclass(frozen=True, eq=False)
class ExactResult(PorosityBounds):
    """The exact multicontact model's solution.

    Attributes
    ----------
    value : float
        kappa_eff = I L / (A dV), electrode to electrode [S/m].
    value_interior : float
        kappa_eff by the interior estimator of :mod:`refdem.continuum.interior`
        (nan if the window holds too few particles) [S/m].
    interior_window : (float, float)
        The interior window along the axis [m].
    current : float
        I through the sample (the mean of I_top and -I_bottom) [A].
    voltage : float
        dV between the electrodes [V].
    potentials : (n,) ndarray
        V_i; nan for particles that carry no current [V].
    fields : (n, 3) ndarray
        E_i, the gradient of each body's field; nan where ``potentials`` is [V/m].
    contact_currents : (m,) ndarray
        Current from ``pairs[:, 0]`` to ``pairs[:, 1]`` of every contact [A].
    body_stiffness : float
        beta [-].
    check : dict
        Relative imbalances: ``kirchhoff`` (largest free-row residual over I),
        ``currents`` (|I_top + I_bottom| / I), ``power`` (|P - I dV| / P) [-].
    unknowns, nonzeros : int
        Size of the system solved [-].
    seconds : float
        Assembly and solve time [s].
    conductivity : float
        Bulk conductivity kappa [S/m].
    scene : Scene or None
        The prepared scene solved (for the porosity behind :attr:`bounds`).

    Notes
    -----
    :attr:`bounds` and :attr:`warnings` are those of :class:`refdem.Effective`
    (the Hashin-Shtrikman and parallel upper bounds at the union porosity of
    the spheres, the bulk): on the paper's necks (constant volume with the
    correction) this model exceeds the Hashin-Shtrikman bound on dense
    snapshots (docs/continuum.md), and :attr:`warnings` says so.
    """

    value: float
    value_interior: float
    interior_window: tuple[float, float]
    current: float
    voltage: float
    potentials: np.ndarray
    fields: np.ndarray
    contact_currents: np.ndarray
    body_stiffness: float
    check: dict
    unknowns: int
    nonzeros: int
    seconds: float
    conductivity: float = float("nan")
    scene: Scene | None = dataclasses.field(default=None, repr=False)

    BOUND_LABEL = "kappa_eff (exact multicontact model)"

    def __repr__(self) -> str:
        return (f"ExactResult(value={self.value:.6g} S/m, value_interior="
                f"{self.value_interior:.6g} S/m, beta={self.body_stiffness}, "
                f"{self.unknowns} unknowns)")


def _system(geo: multicontact.Geometry, k_c: np.ndarray, kappa: float, n: int) -> sp.csr_matrix:
    """The energy's matrix on (V_0..V_n-1, E_0x, E_0y, E_0z, ...): B^T diag(K_c) B + bodies."""
    pairs, normal, arms = geo.pairs, geo.normals, geo.arms
    m = len(k_c)
    rows = np.repeat(np.arange(m), 8)
    cols = np.column_stack([pairs[:, 0], pairs[:, 1]]
                           + [n + 3 * pairs[:, 0] + a for a in range(3)]
                           + [n + 3 * pairs[:, 1] + a for a in range(3)])
    vals = np.column_stack([np.ones(m), -np.ones(m)]
                           + [arms[:, 0] * normal[:, a] for a in range(3)]
                           + [arms[:, 1] * normal[:, a] for a in range(3)])
    jump = sp.csr_matrix((vals.ravel(), (rows, cols.ravel())), shape=(m, 4 * n))
    bodies = sp.diags(np.concatenate([np.zeros(n), np.repeat(kappa * geo.volumes, 3)]))
    return (jump.T @ sp.diags(k_c) @ jump + bodies).tocsr(), jump


def _factor(matrix: sp.csr_matrix):
    from .solvers import has_cholmod

    if has_cholmod():
        from sksparse.cholmod import cholesky

        return cholesky(matrix.tocsc())
    lu = spla.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    return lu.solve


def solve(scene: Scene, *, conductivity: float, voltage: float = 1.0,
          grain_boundary: GrainBoundary | None = None,
          body_stiffness: float = BODY_STIFFNESS) -> ExactResult:
    """Solve the exact multicontact model on a prepared scene.

    Parameters
    ----------
    scene : Scene
        Geometry, electrodes and the floating/dead-end reduction
        (:func:`refdem.prepare`); removed particles carry no current in this
        model either.
    conductivity : float
        Bulk conductivity kappa [S/m].
    voltage : float
        dV between the electrodes [V], finite and > 0.
    grain_boundary : GrainBoundary, optional
        Grain-boundary layer (Eq. 26), in series with the ports of each contact.
    body_stiffness : float
        beta [-] (:data:`BODY_STIFFNESS`).

    Returns
    -------
    ExactResult

    Raises
    ------
    ConvergenceError
        If the solution fails its check (:data:`CHECK_TOLERANCE`).
    """
    start = time.perf_counter()
    kappa = check_conductivity(conductivity)
    if not (isinstance(voltage, (int, float)) and np.isfinite(voltage) and voltage > 0):
        raise InputError(f"voltage must be a finite number > 0, got {voltage!r}")
    check_layer(grain_boundary, scene.packing.radii)
    p = scene.packing
    n = p.n
    contacts = scene.reduction.branches
    pairs = scene.contacts.pairs
    geo = multicontact.geometry(pairs, p.centers[pairs[:, 1]] - p.centers[pairs[:, 0]], p.radii,
                                scene.necks.neck_radii, body_stiffness=body_stiffness)
    geo = dataclasses.replace(geo, pairs=pairs[contacts], distances=geo.distances[contacts],
                              normals=geo.normals[contacts], arms=geo.arms[contacts],
                              ports=geo.ports[contacts], neck_radii=geo.neck_radii[contacts])
    resistance = 1.0 / (kappa * geo.ports[:, 0]) + 1.0 / (kappa * geo.ports[:, 1])
    if grain_boundary is not None:
        resistance = resistance + 1.0 / grain_boundary.conductances(geo.neck_radii, kappa)
    k_c = 1.0 / resistance
    matrix, jump = _system(geo, k_c, kappa, n)

    active = scene.reduction.active
    top, bottom = scene.top, scene.bottom
    fixed = np.zeros(4 * n, dtype=bool)
    fixed[top] = fixed[bottom] = True
    keep = np.concatenate([active, np.repeat(active, 3)])
    free = np.flatnonzero(keep & ~fixed)
    x = np.zeros(4 * n)
    x[top] = float(voltage)
    block = matrix[free]
    rhs = -(block[:, fixed] @ x[fixed])
    a_ff = block[:, free]
    apply = _factor(a_ff)
    x[free] = apply(rhs)
    x[free] += apply(rhs - a_ff @ x[free])
    flows = matrix @ x
    i_top, i_bottom = float(flows[top].sum()), float(flows[bottom].sum())
    current = 0.5 * (i_top - i_bottom)
    power = float(x @ flows)
    check = {
        "kirchhoff": float(np.max(np.abs(flows[free]), initial=0.0) / abs(current)),
        "currents": abs(i_top + i_bottom) / abs(current),
        "power": abs(power - current * voltage) / power,
    }
    if not (current > 0 and all(v <= CHECK_TOLERANCE for v in check.values())):
        raise ConvergenceError(f"the exact multicontact solution fails its check: {check} "
                               f"(tolerance {CHECK_TOLERANCE:g}, I = {current:.3g} A)")
    potentials = np.where(active, x[:n], np.nan)
    fields = np.where(active[:, None], x[n:].reshape(n, 3), np.nan)
    branch = np.zeros(len(pairs))
    branch[contacts] = k_c * (jump @ x)
    value = current * scene.length / (scene.area * voltage)
    interior, window = interior_value(scene, potentials, current, scene.area)
    return ExactResult(value=float(value), value_interior=interior, interior_window=window,
                       current=current, voltage=float(voltage), potentials=potentials,
                       fields=fields, contact_currents=branch, body_stiffness=float(body_stiffness),
                       check=check, unknowns=int(free.size), nonzeros=int(a_ff.nnz),
                       seconds=time.perf_counter() - start, conductivity=kappa, scene=scene)


def effective_conductivity(packing: Packing, *, conductivity: float,
                           neck: str = "constant_volume", correction: bool = True, axis: int = 2,
                           grain_boundary: GrainBoundary | None = None, voltage: float = 1.0,
                           body_stiffness: float = BODY_STIFFNESS) -> ExactResult:
    """kappa_eff of a packing in the exact multicontact model (:func:`refdem.prepare`, then :func:`solve`).

    Parameters as :func:`refdem.effective_conductivity` and :func:`solve`.
    """
    scene = prepare(packing, neck=neck, correction=correction, axis=axis)
    return solve(scene, conductivity=conductivity, voltage=voltage,
                 grain_boundary=grain_boundary, body_stiffness=body_stiffness)
