r"""The multicontact model solved exactly: every particle's body field is an unknown.

:mod:`refdem.models.star` gives each particle a body with a linear field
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
normal from i to j: :class:`refdem.models.star.Geometry`).  The stationarity
conditions are Kirchhoff's law at every free particle (the ``V`` rows) and
the dipole balance of every body (the ``E`` rows); the matrix is symmetric
positive definite on the free unknowns.

``beta`` (:data:`BODY_STIFFNESS`) is the model's one calibrated constant.
The chain (two opposite necks) fixes the sum of a body's and its ports'
resistance (two FEM half-particles in series) but not how it is split
between them; beta sets the split (a body ``beta kappa V``, the ports the
rest of the chain's resistance).  It was fitted on the four snapshot boxes
(both solids: the union of the spheres, and the union with constant-volume
fills) against the continuum, and validated on random packings that played
no part in the fit (docs/continuum.md, "The exact multicontact model"); the
lattice cells alone would give 1.5, which the random packings do not
support.

A neck fill overlaps other spheres and fills in a dense packing; the bodies
count only the share of the fills' volume that is new solid
(:attr:`refdem.models.scene.Geometry.fill_return`, a Monte Carlo estimate for
the whole packing), and the ports keep the isolated pair's whole fill (the FEM
configuration of their half-particle law).

The model is :class:`ExactModel` behind the protocol of
:mod:`refdem.models.base`: its block system goes to the solvers of
:data:`refdem.solvers.SOLVERS` ("direct", "cg", "amg", "petsc") or to CG
preconditioned by the affine-aggregation V-cycle of
:mod:`refdem.solvers.affine_aggregation` ("affine-aggregation", the
default above :data:`AUTO_DIRECT_LIMIT` unknowns), and its result is an
:class:`refdem.models.results.ExactEffective`.  On a periodic cell the same
energy with a potential jump across the faces gives the homogenised tensor
(:class:`ExactPeriodic`).  Cost: 4 unknowns per particle and 16 matrix
entries per contact end pair (about 16x the star network's entries).

The iterative solve never assembles the matrix: it is ``J^T K J`` plus the
bodies, ``J`` the port jumps (8 entries per contact, :class:`PortOperator`),
and everything that does not depend on the conductivity (``J``, the
electrodes' rows, the multigrid hierarchy, the bodies) is a
:class:`Pattern` computed once per scene geometry and cached with it
(:func:`pattern`), so that sweeps over the grain boundary or the bulk
conductivity pay only the conductances, the cycle's values and the CG
(docs/performance.md, "The exact model at scale").  The direct, Jacobi, AMG
and PETSc methods get the assembled matrix (``J^T diag(K) J``, one sparse
product); :func:`block_system` is the block-by-block reference assembly the
tests hold it to.  (About 900 lines: the model, its assembly, its solve,
its solution check and its periodic energy are one model.)
"""

from __future__ import annotations

import copy
import dataclasses
import numbers
import time
import weakref
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError, InputError
from ..parallel import (
    add_halves,
    chunk_bounds,
    csc_scatter,
    for_chunks,
    one_blas_thread,
    release_freed_memory,
    row_block_matvec,
    transpose_matvec,
)
from ..solvers.affine_aggregation import (
    THREAD_ENTRIES,
    AffineAggregationCycle,
    AffineHierarchy,
    block_coo,
    block_matrix,
    hierarchy,
)
from ..solvers.check import SolutionCheck
from ..solvers.explicit import ExplicitOptions
from ..solvers.forms import ElectrodeForms
from ..solvers.port_galerkin import PortGalerkin
from ..solvers.registry import SOLVERS, Problem, SolverReport, _pcg
from . import star as multicontact
from .base import Assembly, Model, PeriodicSystem, stage_seconds, start_states
from .conductance import GrainBoundary
from .results import ExactEffective, interior_value

if TYPE_CHECKING:
    from .scene import Geometry, Scene

__all__ = ["AUTO_DIRECT_LIMIT", "BODY_STIFFNESS", "BODY_STIFFNESS_RANGE", "CHECK_TOLERANCE",
           "BlockForms", "BlockSystem", "ExactAssembly", "ExactModel", "ExactPeriodic", "Pattern",
           "PortOperator", "block_system", "clear_cache", "pattern"]

#: beta: the body stiffness ``beta kappa V_i`` of the exact model [-], fitted on the four
#: snapshot boxes (the union of the spheres and the union plus constant-volume fills)
#: against the continuum extrapolated to zero voxel size (``calibration`` in
#: scripts/continuum_comparison.py, its grid and rms in docs/multicontact_calibration.json;
#: validated on the held-out packings, docs/continuum.md).
BODY_STIFFNESS = 1.25

#: ``solver="auto"`` factorises up to this many unknowns and runs "affine-aggregation"
#: above [-] (docs/continuum.md, "The exact multicontact model": the cross-over measured).
AUTO_DIRECT_LIMIT = 10_000

#: Largest relative imbalance the solution check accepts of a direct solve (Kirchhoff at
#: every free particle, the dipole balance of every body, the agreement of I_top, -I_bottom
#: and P / dV) [-]; an iterative solve is held to 4 rtol on the agreement.
CHECK_TOLERANCE = 1e-8

#: Accepted beta [-]: a calibrated factor of order one.  Above 1e6 the bodies are rigid
#: (kappa_eff moves by 3e-7 from 1e6 to 1e12); below 1e-3 they carry no field cost,
#: kappa_eff falls towards 0 and the solvers cannot resolve the system (1e-6: every solver
#: fails its check or budget; 1e-300: a singular factor).
BODY_STIFFNESS_RANGE = (1e-3, 1e6)

#: Budget of "affine-aggregation" without max_iterations: max(200, unknowns / 100) [-].
AFFINE_BUDGET = (200, 100)


class ExactModel(Model):
    """The exact multicontact model (module docstring) behind the model protocol.

    Parameters
    ----------
    body_stiffness : float
        beta [-] (:data:`BODY_STIFFNESS`), a real number in :data:`BODY_STIFFNESS_RANGE`.
    """

    name = "multicontact-exact"
    title = "the exact multicontact model (every body's field an unknown)"
    sweep_method = "affine-aggregation"
    methods = ("auto", "direct", "direct-cholmod", "direct-superlu", "cg", "amg",
               "affine-aggregation", "petsc")

    def __init__(self, body_stiffness: float = BODY_STIFFNESS) -> None:
        if isinstance(body_stiffness, bool) or not isinstance(body_stiffness, numbers.Real) \
                or not (np.isfinite(body_stiffness) and body_stiffness > 0):
            raise InputError(f"body_stiffness must be a finite number > 0 [-], got "
                             f"{body_stiffness!r}")
        low, high = BODY_STIFFNESS_RANGE
        if not low <= body_stiffness <= high:
            raise InputError(f"body_stiffness must lie in [{low:g}, {high:g}] (a calibrated "
                             f"factor of order one, {BODY_STIFFNESS} by default), got "
                             f"{body_stiffness!r}")
        self.body_stiffness = float(body_stiffness)

    def parameters(self) -> dict[str, Any]:
        """``body_stiffness`` (beta) [-]."""
        return {"body_stiffness": self.body_stiffness}

    def bodies(self, geometry: Geometry) -> multicontact.Geometry:
        """Ports, lever arms and bodies of every contact and particle of ``geometry``.

        Computed on the whole packing (the bodies of a part cut out of it keep
        all their necks and the whole packing's fill share) and restricted.
        """
        whole, particles, contacts = geometry.origin()
        geo = multicontact.geometry(whole.contacts.pairs, whole.separations, whole.packing.radii,
                                    whole.necks.neck_radii, body_stiffness=self.body_stiffness,
                                    fill_fraction=whole.fill_return[0])
        if contacts is None:
            return geo
        return dataclasses.replace(geo, pairs=geometry.contacts.pairs,
                                   distances=geo.distances[contacts],
                                   normals=geo.normals[contacts], arms=geo.arms[contacts],
                                   ports=geo.ports[contacts], neck_radii=geo.neck_radii[contacts],
                                   volumes=geo.volumes[particles])

    def assemble(self, scene: Scene, *, conductivity: float,
                 grain_boundary: GrainBoundary | None, voltage: float) -> ExactAssembly:
        """The block system on the scene's current-carrying particles (:class:`ExactAssembly`).

        Its geometry-only part (:class:`Pattern`: the port-jump matrix, the
        multigrid hierarchy, the bodies) is computed once per scene geometry
        and reused (:func:`pattern`); the conductances are this call's.
        """
        return ExactAssembly(self, scene, pattern(scene, self), conductivity, grain_boundary,
                             voltage)

    def periodic(self, geometry: Geometry, *, conductivity: float,
                 grain_boundary: GrainBoundary | None) -> ExactPeriodic:
        """The energy of the cell's bodies and ports with a jump across the faces."""
        return ExactPeriodic(self.bodies(geometry), conductivity, grain_boundary)


def _port_pairs(geo: multicontact.Geometry, kappa: float,
                grain_boundary: GrainBoundary | None) -> np.ndarray:
    """``K_c``: the two ports of each contact and the grain-boundary layer in series [S]."""
    return multicontact.port_pairs(multicontact.ports_in_series(geo.ports), kappa,
                                   grain_boundary, geo.neck_radii)


def _jump_vectors(geo: multicontact.Geometry) -> tuple[np.ndarray, np.ndarray]:
    """``u_i = (1, ell_i n)`` and ``u_j = (-1, ell_j n)``, shape (m, 4) each.

    The port jump of contact k is ``u_i . X_i + u_j . X_j`` with ``X = (V, E)``
    of its two particles.
    """
    ones = np.ones(geo.pairs.shape[0])
    return (np.column_stack([ones, geo.arms[:, :1] * geo.normals]),
            np.column_stack([-ones, geo.arms[:, 1:] * geo.normals]))


def _blocks(geo: multicontact.Geometry, k_c: np.ndarray, kappa: float, number: np.ndarray,
            count: int) -> sp.bsr_matrix:
    """The energy's matrix, 4 x 4 blocks per particle (V_i, E_i) interleaved: J^T diag(K_c) J + bodies.

    ``number`` is each particle's block (-1 where removed); the port jumps are
    those of :func:`_jump_vectors`.
    """
    bi, bj = number[geo.pairs[:, 0]], number[geo.pairs[:, 1]]
    u_i, u_j = _jump_vectors(geo)
    weighted = k_c[:, None] * u_i
    bodies = np.zeros((count, 4, 4))
    inside = number >= 0
    bodies[number[inside], np.arange(1, 4)[:, None], np.arange(1, 4)[:, None]] = \
        kappa * geo.volumes[inside]
    rows = np.concatenate([bi, bj, bi, bj, np.arange(count)])
    cols = np.concatenate([bi, bj, bj, bi, np.arange(count)])
    blocks = np.concatenate([weighted[:, :, None] * u_i[:, None, :],
                             (k_c[:, None] * u_j)[:, :, None] * u_j[:, None, :],
                             weighted[:, :, None] * u_j[:, None, :],
                             (k_c[:, None] * u_j)[:, :, None] * u_i[:, None, :], bodies])
    return block_matrix(rows, cols, blocks, count)


def _dirichlet(matrix: sp.bsr_matrix, fixed: np.ndarray) -> sp.bsr_matrix:
    """``matrix`` with the rows and columns of the ``fixed`` unknowns replaced by the identity's."""
    nb = matrix.shape[0] // 4
    rows, cols, blocks = block_coo(matrix)
    keep = (~fixed).reshape(nb, 4).astype(float)
    data = blocks * keep[rows][:, :, None] * keep[cols][:, None, :]
    diagonal = np.flatnonzero(rows == cols)
    on = fixed.reshape(nb, 4)[rows[diagonal]]
    block, component = np.nonzero(on)
    data[diagonal[block], component, component] = 1.0
    return sp.bsr_matrix((data, matrix.indices, matrix.indptr), shape=matrix.shape)


@dataclasses.dataclass(frozen=True, eq=False)
class BlockSystem:
    """``matrix @ x = rhs``: the exact model's padded system (identity rows on the electrodes' V).

    ``matrix`` is a sparse matrix, or the :class:`PortOperator` of the
    affine-aggregation solve (``matrix @ x`` only).
    """

    matrix: sp.csr_matrix | PortOperator
    rhs: np.ndarray
    voltage: float


class BlockForms(ElectrodeForms):
    """Electrode currents and power of an iterate of the block system (:class:`ElectrodeForms`).

    With ``X = x + x_p`` (``x`` zero on the fixed unknowns), ``I_top`` is the
    sum of ``(A X)`` over the top electrode's ``V`` rows, ``c + w . x``, and
    ``P = X . A X = P_0 - x . (b + r)`` with ``b = -(A x_p)`` off the fixed
    unknowns and ``r = b - A x``.  The weights ``w`` are nonzero next to the
    electrodes only and are kept as such (a dot product of a few thousand
    entries per iteration, not of the whole vector).

    Parameters
    ----------
    full : matrix or operator
        ``A`` on every unknown (``full @ x``).
    prescribed : ndarray
        ``x_p``: the electrodes' potentials on their ``V`` rows, 0 elsewhere [V].
    fixed : bool ndarray
        The unknowns held fixed [-].
    top_rows, bottom_rows : int ndarray
        The electrodes' ``V`` rows [-].
    system : BlockSystem
        The system solved.
    flows : ndarray, optional
        ``A x_p`` if the caller has it [A].
    """

    def __init__(self, full, prescribed: np.ndarray, fixed: np.ndarray, top_rows: np.ndarray,
                 bottom_rows: np.ndarray, system: BlockSystem,
                 flows: np.ndarray | None = None) -> None:
        flows = full @ prescribed if flows is None else flows
        self.power_offset = float(prescribed @ flows)
        self.system = system
        self.size = prescribed.size
        for side, rows in (("top", top_rows), ("bottom", bottom_rows)):
            indicator = np.zeros(prescribed.size)
            indicator[rows] = 1.0
            weights = full @ indicator
            weights[fixed] = 0.0
            unknowns = np.flatnonzero(weights)
            setattr(self, f"{side}_constant", float(flows[rows].sum()))
            setattr(self, f"{side}_unknowns", unknowns)
            setattr(self, f"{side}_weights", weights[unknowns])

    def _currents(self, x: np.ndarray) -> tuple[float, float]:
        return (self.top_constant + float(self.top_weights @ x[self.top_unknowns]),
                self.bottom_constant + float(self.bottom_weights @ x[self.bottom_unknowns]))

    def _scaled_weights(self, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (self.top_weights * scale[self.top_unknowns],
                self.bottom_weights * scale[self.bottom_unknowns])

    def linear(self) -> tuple[float, np.ndarray, float, np.ndarray]:
        """``(c_top, w_top, c_bottom, w_bottom)`` with ``I = c + w . x`` [A, S]."""
        top, bottom = np.zeros(self.size), np.zeros(self.size)
        top[self.top_unknowns] = self.top_weights
        bottom[self.bottom_unknowns] = self.bottom_weights
        return self.top_constant, top, self.bottom_constant, bottom

    def restricted(self, free: np.ndarray) -> BlockForms:
        """The same forms on the free unknowns alone (``x`` of the free system)."""
        out = copy.copy(self)
        number = np.cumsum(free) - 1
        out.size = int(np.count_nonzero(free))
        for side in ("top", "bottom"):
            unknowns = getattr(self, f"{side}_unknowns")
            inside = free[unknowns]
            setattr(out, f"{side}_unknowns", number[unknowns[inside]])
            setattr(out, f"{side}_weights", getattr(self, f"{side}_weights")[inside])
        return out


@dataclasses.dataclass(frozen=True, eq=False)
class Blocks:
    """The exact model's system on the active particles (block ``number[i]`` of particle i)."""

    geo: multicontact.Geometry   # of the active contacts
    k_c: np.ndarray              # port pair (and grain boundary) of each active contact [S]
    particles: np.ndarray        # the active particles, in block order
    number: np.ndarray           # block of every particle, -1 where removed
    full: sp.bsr_matrix          # the energy's matrix, every unknown
    padded: sp.bsr_matrix        # the same with identity rows for the fixed unknowns
    fixed: np.ndarray            # the electrodes' V [-]
    prescribed: np.ndarray       # their potentials, 0 elsewhere [V]
    rhs: np.ndarray              # -(A x_p) off the fixed unknowns, 0 on them
    top_rows: np.ndarray         # the electrodes' V rows
    bottom_rows: np.ndarray
    volumes: np.ndarray          # beta V of every particle (all of them) [m^3]
    voltage: float               # dV [V]


def block_system(scene: Scene, *, bodies: multicontact.Geometry, kappa: float,
                 grain_boundary: GrainBoundary | None, voltage: float) -> Blocks:
    """Assemble the exact model's system on a scene's current-carrying particles.

    ``bodies`` are the scene geometry's ports and bodies (:meth:`ExactModel.bodies`).
    """
    n = scene.packing.n
    contacts = scene.reduction.branches
    geo = dataclasses.replace(bodies, pairs=bodies.pairs[contacts],
                              distances=bodies.distances[contacts],
                              normals=bodies.normals[contacts], arms=bodies.arms[contacts],
                              ports=bodies.ports[contacts], neck_radii=bodies.neck_radii[contacts])
    k_c = _port_pairs(geo, kappa, grain_boundary)
    particles = np.flatnonzero(scene.reduction.active)
    count = particles.size
    number = np.full(n, -1, dtype=np.int64)
    number[particles] = np.arange(count)
    full = _blocks(geo, k_c, kappa, number, count)
    # Electrode particles removed by the reduction (floating) hold no block.
    top_rows, bottom_rows = (4 * number[side][number[side] >= 0]
                             for side in (scene.top, scene.bottom))
    fixed = np.zeros(4 * count, dtype=bool)
    fixed[top_rows] = fixed[bottom_rows] = True
    prescribed = np.zeros(4 * count)
    prescribed[top_rows] = float(voltage)
    rhs = -(full @ prescribed)
    rhs[fixed] = 0.0
    padded = _dirichlet(full, fixed)
    return Blocks(geo, k_c, particles, number, full, padded, fixed, prescribed, rhs,
                  top_rows, bottom_rows, bodies.volumes, float(voltage))


#: Patterns kept per geometry (the latest scenes; one is what a sweep reuses) [-].
PATTERNS_PER_GEOMETRY = 2
#: Contacts per chunk of the per-contact passes (:meth:`PortOperator.diagonal_blocks`, the
#: rows of the port jumps in :class:`Pattern`; bounds their temporaries) [-].
_CONTACT_CHUNK = 1 << 13
#: Contacts from which the diagonal blocks' two halves are summed on two threads [-].
_THREADED_CONTACTS = 1 << 16
#: The upper triangle of a 4 x 4 block, rows and columns.
_UPPER = np.triu_indices(4)

_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def clear_cache() -> None:
    """Forget every cached :class:`Pattern` (they also go with their geometry)."""
    _CACHE.clear()


def _scene_key(scene: Scene) -> tuple:
    return (scene.axis, scene.top, scene.bottom, scene.reduction.active,
            scene.reduction.branches)


def _same_key(a: tuple, b: tuple) -> bool:
    return a[0] == b[0] and all(np.array_equal(x, y) for x, y in zip(a[1:], b[1:], strict=True))


def pattern(scene: Scene, model: ExactModel) -> Pattern:
    """The scene's :class:`Pattern`, cached with its geometry (``weakref``: it goes with it).

    A pattern is matched by the scene's axis, electrodes and reduction, so
    another :class:`~refdem.models.scene.Scene` object of the same geometry
    and electrodes finds it too; the bodies of each ``body_stiffness`` are
    added to it on first use.  At most :data:`PATTERNS_PER_GEOMETRY` are
    kept per geometry.
    """
    records = _CACHE.setdefault(scene.geometry, [])
    key = _scene_key(scene)
    for index, (other, found) in enumerate(records):
        if _same_key(key, other):
            records.append(records.pop(index))  # the latest use last
            found.add_bodies(model, scene)
            return found
    built = Pattern(scene, model)
    records.append((key, built))
    del records[:-PATTERNS_PER_GEOMETRY]
    return built


def _power_of_two(value: float) -> float:
    if not (np.isfinite(value) and value > 0):
        return 1.0
    return float(2.0 ** np.round(np.log2(value)))


class PortOperator:
    r"""``A x = J^T (K \circ J x) + b \circ x``: the energy's matrix as products with ``J``.

    ``J`` (m x 4 nb, CSR) holds each contact's port jump ``u_i . X_i + u_j
    . X_j`` (:func:`_jump_vectors`), ``K`` the port pairs and ``b = (0, f_i,
    f_i, f_i)`` per particle the bodies, ``f`` given (one number per particle:
    a body acts on the three ``E`` unknowns alike); the product gathers by row blocks and scatters
    by the two fixed halves of :func:`refdem.parallel.transpose_matvec` on
    every thread (the same result bit for bit for any number of threads).
    With ``fixed`` given it is the padded matrix: identity rows and columns
    for those unknowns.  Per stored entry of the assembled matrix it moves
    about a third of the bytes (8 entries of ``J`` per contact, against 32
    of the two off-diagonal 4 x 4 blocks and the diagonal ones).
    """

    def __init__(self, jumps: Jumps, conductances: np.ndarray, fields: np.ndarray,
                 fixed: np.ndarray | None = None, *, buffer: np.ndarray | None = None) -> None:
        self.jumps = jumps
        dtype = jumps.matrix.dtype
        self.k = np.asarray(conductances, dtype=dtype)
        self.fields = np.asarray(fields, dtype=dtype)
        self.y = np.empty(self.k.size, dtype=dtype) if buffer is None else buffer
        self.fixed = None if fixed is None else np.flatnonzero(fixed)
        size = jumps.matrix.shape[1]
        self.shape, self.dtype = (size, size), dtype

    def __call__(self, x: np.ndarray, out: np.ndarray) -> None:
        """``out[:] = A x``."""
        held = None
        if self.fixed is not None and self.fixed.size:
            held = x[self.fixed]
            if held.any():
                x = x.copy()
                x[self.fixed] = 0.0
        self.jumps.gather(x, self.y)
        self.y *= self.k
        out4 = out.reshape(-1, 4)  # b x: f x on every unknown, then 0 on the V ones
        np.multiply(x.reshape(-1, 4), self.fields[:, None], out=out4)
        out4[:, 0] = 0.0
        self.jumps.scatter(self.y, out, accumulate=True)
        if held is not None:
            out[self.fixed] = held

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        out = np.empty(self.shape[0], dtype=np.result_type(self.dtype, x.dtype))
        self(np.asarray(x, dtype=out.dtype), out)
        return out

    @property
    def b(self) -> np.ndarray:
        """``b``: the bodies on every unknown, 0 on the ``V`` ones (a new array)."""
        out = np.zeros((self.fields.size, 4), dtype=self.dtype)
        out[:, 1:] = self.fields[:, None]
        return out.ravel()

    def diagonal_blocks(self) -> np.ndarray:
        """The 4 x 4 diagonal blocks of ``A`` (the padded identity's where fixed).

        ``D_i = sum_k K_k u u^T`` over the ports of particle i plus its body:
        the products ``u u^T`` of a chunk of contacts in their order, scattered
        onto their particles with the weights ``K`` by scipy's kernel (no
        gather of ``J``'s rows); from :data:`_THREADED_CONTACTS` contacts on,
        the two halves of them on two threads (:func:`refdem.parallel.add_halves`:
        the same bits on any number).
        """
        jumps = self.jumps
        nb, m = self.shape[0] // 4, self.k.size
        u = jumps.matrix.data.reshape(-1, 4)

        def add(start: int, stop: int, upper: np.ndarray) -> None:
            for lo, hi in chunk_bounds(stop, _CONTACT_CHUNK, start=start):
                ends = u[2 * lo:2 * hi]
                products = ends[:, _UPPER[0]] * ends[:, _UPPER[1]]
                weights = np.repeat(self.k[lo:hi].astype(float), 2)
                blocks = jumps.end_blocks(lo, hi)
                pointers = np.arange(2 * (hi - lo) + 1, dtype=blocks.dtype)
                csc_scatter(nb, 2 * (hi - lo), 10, pointers, blocks, weights, products, upper)

        upper = np.zeros((nb, 10))
        add_halves(add, m, upper, minimum=_THREADED_CONTACTS)
        out = np.empty((nb, 4, 4))
        out[:, _UPPER[0], _UPPER[1]] = upper
        out[:, _UPPER[1], _UPPER[0]] = upper
        out[:, np.arange(1, 4), np.arange(1, 4)] += self.fields[:, None]
        if self.fixed is not None:
            block, component = np.divmod(self.fixed, 4)
            out[block, component, :] = 0.0
            out[block, :, component] = 0.0
            out[block, component, component] = 1.0
        return out

    def assembled(self) -> sp.csr_matrix:
        """``A`` as a CSR matrix (one sparse product ``J^T diag(K) J``)."""
        matrix = self.jumps.matrix.astype(float)
        weighted = sp.csr_matrix((matrix.data * np.repeat(self.k.astype(float), 8),
                                  matrix.indices, matrix.indptr), shape=matrix.shape)
        out = sp.csr_matrix(matrix.T @ weighted + sp.diags(self.b.astype(float)))
        if self.fixed is not None:
            keep = np.ones(self.shape[0])
            keep[self.fixed] = 0.0
            out = sp.csr_matrix(sp.diags(keep) @ out @ sp.diags(keep) + sp.diags(1.0 - keep))
        out.sort_indices()
        return out


@dataclasses.dataclass(eq=False)
class Jumps:
    """The port-jump matrix ``J``, with its threaded products.

    Row ``k`` holds ``u_i`` on the columns ``4 first[k] + (0..3)`` and
    ``u_j`` on ``4 second[k] + (0..3)``; the blocks of the ends are read off
    those columns (:attr:`columns`), not stored again.
    """

    matrix: sp.csr_matrix    # (m, 4 nb): u_i on block first[k], u_j on block second[k]

    def __post_init__(self) -> None:
        # the products of every level thread from the same size (the port-jump matrix
        # of the 17k-particle snapshot has 4.4e5 stored entries and runs in one thread)
        self.gather = row_block_matvec(self.matrix, minimum=THREAD_ENTRIES)
        self.scatter = transpose_matvec(self.matrix, minimum=THREAD_ENTRIES)

    @property
    def columns(self) -> np.ndarray:
        """``(m, 2, 4)`` column indices of every row (a view of ``J``'s)."""
        return self.matrix.indices.reshape(-1, 2, 4)

    @property
    def first(self) -> np.ndarray:
        """Block of each contact's first particle (a new array)."""
        return self.columns[:, 0, 0] // 4

    @property
    def second(self) -> np.ndarray:
        """Block of each contact's second particle (a new array)."""
        return self.columns[:, 1, 0] // 4

    def end_blocks(self, lo: int, hi: int) -> np.ndarray:
        """The blocks of the ends of contacts ``lo:hi``: the first particle's, then the second's."""
        return self.columns[lo:hi, :, 0].ravel() // 4


class Pattern:
    """What the exact model's solves on one scene share: everything but the conductances.

    The active particles and contacts, the port-jump matrix ``J`` (the ``E``
    unknowns in units of a power-of-two length ``ell``: the system is ``S A
    S`` with ``S = diag(1, 1/ell, 1/ell, 1/ell)`` per particle, exact in
    floating point, and its 4 x 4 blocks of one order of magnitude), the
    electrodes' rows, the affine-aggregation hierarchy with the slots of its
    first coarse matrix (built on the first iterative solve) and, per body
    stiffness, the ports in series and the bodies.  :func:`pattern` caches it per geometry.
    """

    def __init__(self, scene: Scene, model: ExactModel) -> None:
        n = scene.packing.n
        self.contacts = scene.reduction.branches
        self.particles = np.flatnonzero(scene.reduction.active)
        count = self.particles.size
        self.count = count
        self.number = np.full(n, -1, dtype=np.int64)
        self.number[self.particles] = np.arange(count)
        self.bodies: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        geo = self.add_bodies(model, scene)
        arms, normals = geo.arms[self.contacts], geo.normals[self.contacts]
        pairs = geo.pairs[self.contacts]
        first, second = self.number[pairs[:, 0]], self.number[pairs[:, 1]]
        m = first.size
        self.length = _power_of_two(float(np.median(arms)) if m else 1.0)
        index = np.int32 if 4 * count < 2**31 and 8 * m < 2**31 else np.int64
        first, second = first.astype(index), second.astype(index)
        # the rows of J: (u_i, u_j) of _jump_vectors with E in units of the length, and
        # their columns; by chunks of contacts on every thread (elementwise: the same bits)
        data, columns = np.empty((m, 2, 4)), np.empty((m, 2, 4), dtype=index)
        four = np.arange(4, dtype=index)

        def rows(lo: int, hi: int) -> None:
            data[lo:hi, 0, 0], data[lo:hi, 1, 0] = 1.0, -1.0
            data[lo:hi, 0, 1:] = arms[lo:hi, :1] * normals[lo:hi]
            data[lo:hi, 1, 1:] = arms[lo:hi, 1:] * normals[lo:hi]
            data[lo:hi, :, 1:] /= self.length
            columns[lo:hi, 0] = 4 * first[lo:hi, None] + four
            columns[lo:hi, 1] = 4 * second[lo:hi, None] + four

        for_chunks(rows, m, _CONTACT_CHUNK)
        matrix = sp.csr_matrix((data.ravel(), columns.ravel(),
                                np.arange(0, 8 * m + 1, 8, dtype=index)), shape=(m, 4 * count))
        self.jumps = Jumps(matrix)
        self.arm = np.zeros(count)
        np.maximum.at(self.arm, first, arms[:, 0])
        np.maximum.at(self.arm, second, arms[:, 1])
        self._necks = geo.neck_radii  # the scene geometry's own (a view): see neck_radii
        self.top_rows, self.bottom_rows = (4 * self.number[side][self.number[side] >= 0]
                                           for side in (scene.top, scene.bottom))
        self.fixed = np.zeros(4 * count, dtype=bool)
        self.fixed[self.top_rows] = self.fixed[self.bottom_rows] = True
        self._centers = scene.packing.centers  # the packing's own: see centres
        self.axis = scene.axis
        # stored 4 x 4 blocks of the assembled matrix: the diagonal and both ends of every
        # contact (a scene's pairs are distinct)
        self.nonzeros = 16 * (count + 2 * m)
        self._hierarchy: AffineHierarchy | None = None
        self._galerkin: PortGalerkin | None = None

    @property
    def centres(self) -> np.ndarray:
        """Centre of every active particle, in block order [m] (gathered on use)."""
        return self._centers[self.particles]

    @property
    def neck_radii(self) -> np.ndarray:
        """Neck radius of every active contact [m] (gathered on use: only a grain boundary needs it)."""
        return self._necks[self.contacts]

    @property
    def positions(self) -> np.ndarray:
        """Position of every unknown along the current [m] (the slabs of ``solver="petsc"``)."""
        return np.repeat(self.centres[:, self.axis], 4)

    def scaled(self, x: np.ndarray) -> np.ndarray:
        """``S^{-1} x``: unknowns in the pattern's units (``E`` times ``ell``) [V]."""
        out = np.array(x, dtype=float).reshape(-1, 4)
        out[:, 1:] *= self.length
        return out.ravel()

    def unscaled(self, x: np.ndarray) -> np.ndarray:
        """``S x``: unknowns back in [V, V/m] (of the rows: [A, A m])."""
        out = np.array(x, dtype=float).reshape(-1, 4)
        out[:, 1:] /= self.length
        return out.ravel()

    def add_bodies(self, model: ExactModel, scene: Scene) -> multicontact.Geometry | None:
        """The ports in series and the bodies for ``model``'s body stiffness (once per stiffness)."""
        beta = model.body_stiffness
        if beta in self.bodies:
            return None
        geo = model.bodies(scene.geometry)
        volumes = geo.volumes[self.particles]
        self.bodies[beta] = (multicontact.ports_in_series(geo.ports[self.contacts]), volumes,
                             geo.volumes)
        return geo

    def hierarchy(self) -> tuple[AffineHierarchy, PortGalerkin | None]:
        """The affine-aggregation hierarchy and its first coarse level's assembly (built once).

        The second is a :class:`~refdem.solvers.port_galerkin.PortGalerkin`:
        the slots of every contact's blocks in the first coarse matrix ``T^T A
        T``, which each solve fills with its conductances and bodies
        (:meth:`ExactAssembly.cycle`).
        """
        if self._hierarchy is None:
            count, first, second = self.count, self.jumps.first, self.jumps.second
            graph = sp.csr_matrix((np.ones(2 * first.size + count),
                                   (np.concatenate([first, second, np.arange(count)]),
                                    np.concatenate([second, first, np.arange(count)]))),
                                  shape=(count, count))
            keep = (~self.fixed).reshape(-1, 4)
            self._hierarchy = hierarchy(graph, self.centres / self.length, keep)
            del graph
            if self._hierarchy.shapes:
                shape = self._hierarchy.shapes[0]
                below = (self._hierarchy.shapes[1].keep if len(self._hierarchy.shapes) > 1
                         else self._hierarchy.coarsest_keep)
                ends = self.jumps.matrix.data.reshape(-1, 2, 4)
                self._galerkin = PortGalerkin(shape, shape.graph, ends, self.jumps.columns, below)
        return self._hierarchy, self._galerkin


class ExactAssembly(Assembly):
    """The exact model's system on a scene (:meth:`solve`): a :class:`Pattern` and the conductances.

    Attributes
    ----------
    k_c : (m,) ndarray
        The port pair (and grain boundary) of every active contact [S].
    full, padded : PortOperator
        ``S A S`` on every unknown, and with identity rows for the fixed ones.
    """

    def __init__(self, model: ExactModel, scene: Scene, pattern: Pattern, conductivity: float,
                 grain_boundary: GrainBoundary | None, voltage: float) -> None:
        self.model, self.scene, self.pattern, self.conductivity = model, scene, pattern, conductivity
        self.voltage = float(voltage)
        pairs, volumes, self.volumes = pattern.bodies[model.body_stiffness]
        self.k_c = multicontact.port_pairs(pairs, conductivity, grain_boundary,
                                           None if grain_boundary is None else pattern.neck_radii)
        fields = conductivity * volumes / pattern.length**2  # each particle's body on its E
        self.full = PortOperator(pattern.jumps, self.k_c, fields)
        self.padded = PortOperator(pattern.jumps, self.k_c, fields, pattern.fixed,
                                   buffer=self.full.y)
        self.flows = self.full @ self.prescribed
        self.rhs = -self.flows
        self.rhs[pattern.fixed] = 0.0

    @property
    def prescribed(self) -> np.ndarray:
        """``x_p``: the top electrode's potential on its ``V`` rows, 0 elsewhere [V] (a new array)."""
        out = np.zeros(4 * self.pattern.count)
        out[self.pattern.top_rows] = self.voltage
        return out

    @property
    def body_terms(self) -> np.ndarray:
        """``b``: the bodies on every unknown (0 on ``V``) in the scaled units [S] (a new array)."""
        return self.full.b

    def solve(self, *, method: str | ExplicitOptions, rtol: float, x0: np.ndarray | None,
              max_iterations: int | None, start: float) -> ExactEffective:
        """Solve by ``method`` and return an :class:`refdem.models.results.ExactEffective`.

        "direct" is a sparse Cholesky factorisation with one refinement step,
        "affine-aggregation" CG preconditioned by the affine-aggregation V-cycle
        (the rule of :mod:`refdem.solvers.krylov`); "cg", "amg" and "petsc"
        the solvers of :data:`refdem.solvers.SOLVERS` on the block system;
        "auto" "direct" up to :data:`AUTO_DIRECT_LIMIT` unknowns, else
        "affine-aggregation".  Every method solves the system in the scaled
        unknowns of :class:`Pattern` (``E`` times a power of two: the same
        numbers) and returns them unscaled.

        Raises
        ------
        ConvergenceError
            If an iterative method does not meet ``rtol``, or the solution
            fails its check (:data:`CHECK_TOLERANCE` for "direct", ``4 rtol``
            for the iterative methods; Kirchhoff's law for "direct" only).
        """
        scene, a = self.scene, self.pattern
        unknowns = int(np.count_nonzero(~a.fixed))
        name = method
        if method == "auto":
            name = "direct" if unknowns <= AUTO_DIRECT_LIMIT else "affine-aggregation"
        guess = None
        states = start_states(x0, scene.packing.n, 4)
        if states is not None:
            guess = a.scaled(states[a.particles].ravel())
            guess[a.fixed] = 0.0
        if name == "affine-aggregation" or name.startswith("direct"):
            # the padded system: identity rows on the electrodes' V, which the
            # affine-aggregation cycle and a factorisation keep at 0
            matrix = self.padded if name == "affine-aggregation" else self.padded.assembled()
            system = BlockSystem(matrix=matrix, rhs=self.rhs, voltage=self.voltage)
            forms = BlockForms(self.full, self.prescribed, a.fixed, a.top_rows, a.bottom_rows,
                               system, flows=self.flows)
            self.flows = None  # in the forms now
            problem = Problem(system=system, rtol=rtol, x0=guess, max_iterations=max_iterations,
                              given_forms=forms, m_matrix=False, block=4)
            if name == "affine-aggregation":
                report = self._affine_aggregation(problem)
            else:
                report = SOLVERS[name](problem)
        else:
            # any other preconditioner (Jacobi, AMG, PETSc's) on the free unknowns alone
            free = ~a.fixed
            system = BlockSystem(matrix=self.padded.assembled()[free][:, free], rhs=self.rhs[free],
                                 voltage=self.voltage)
            forms = BlockForms(self.full, self.prescribed, a.fixed, a.top_rows, a.bottom_rows,
                               system, flows=self.flows).restricted(free)
            problem = Problem(system=system, rtol=rtol,
                              x0=None if guess is None else guess[free],
                              max_iterations=max_iterations, given_forms=forms, m_matrix=False,
                              positions=a.positions[free])
            report = SOLVERS[name](problem)
            full = np.zeros(a.fixed.size)
            full[free] = report.x
            report = dataclasses.replace(report, x=full)
        return self._result(report, name, rtol, unknowns, start)

    def cycle(self, work: np.ndarray | None = None) -> AffineAggregationCycle:
        """The affine-aggregation V-cycle of this system (the pattern's hierarchy, these values).

        The finest level is :attr:`full` by its products; the first coarse
        matrix ``T^T A T`` is assembled contact by contact into the slots the
        pattern found (:meth:`Pattern.hierarchy`,
        :class:`~refdem.solvers.port_galerkin.PortGalerkin`), symmetric to the bit.
        ``work`` is the finest level's work vector, if the caller has one
        (:meth:`AffineAggregationCycle.from_parts`).
        """
        a = self.pattern
        with one_blas_thread():
            shape, contacts = a.hierarchy()
            release_freed_memory()  # the set-up's temporaries, between its stages
            galerkin = None if contacts is None else contacts(self.k_c, self.body_terms)
            release_freed_memory()
            diagonal = self.padded.diagonal_blocks()
            release_freed_memory()
            return AffineAggregationCycle.from_parts(
                shape, self.full, diagonal, galerkin,
                finest=None if shape.shapes else self.padded.assembled(), work=work)

    def _affine_aggregation(self, problem: Problem) -> SolverReport:
        """CG preconditioned by :meth:`cycle` (:class:`AffineAggregationCycle`)."""
        start = time.perf_counter()
        size = problem.system.rhs.size
        work = np.empty(size)  # the CG's A p and the cycle's work vector, dead in turn
        cycle = self.cycle(work)
        low, share = AFFINE_BUDGET
        budget = problem.max_iterations or max(low, size // share)
        z = np.empty(size)  # the one preconditioned residual CG keeps
        release_freed_memory()
        return _pcg(problem, lambda r: cycle(r, out=z), "affine-aggregation", budget, start,
                    problem.x0, matvec=self.padded, product=work)

    def _result(self, report: SolverReport, name: str, rtol: float, unknowns: int,
                start: float) -> ExactEffective:
        scene, a = self.scene, self.pattern
        n, voltage = scene.packing.n, self.voltage
        scaled = np.asarray(report.x) + self.prescribed
        flows = self.full @ scaled          # S A S x: the V rows are A x's, the E rows / ell
        i_top, i_bottom = float(flows[a.top_rows].sum()), float(flows[a.bottom_rows].sum())
        current = 0.5 * (i_top - i_bottom)
        power = float(scaled @ flows)
        state = a.unscaled(scaled)
        report = dataclasses.replace(report, x=a.unscaled(report.x))
        check = _check(a, state, a.scaled(flows), current, power, voltage, report, name, rtol)
        if not (current / voltage > 0 and check.passed):
            problems = "; ".join(check.violations) or f"no current along dV (I = {current:.3g} A)"
            raise ConvergenceError(f"the exact multicontact solution ({report.name}) fails its "
                                   f"check: {problems}", report)
        blocks = state.reshape(a.count, 4)
        potentials = np.full(n, np.nan)
        potentials[a.particles] = blocks[:, 0]
        fields = np.full((n, 3), np.nan)
        fields[a.particles] = blocks[:, 1:]
        jumps = np.empty(self.k_c.size)
        a.jumps.gather(scaled, jumps)
        m = len(scene.contacts)
        branch = np.zeros(m)
        branch[a.contacts] = self.k_c * jumps
        ports = np.zeros(m)
        ports[a.contacts] = self.k_c
        bodies = np.zeros(n)
        bodies[a.particles] = (self.conductivity * self.volumes[a.particles]
                               * np.einsum("ka,ka->k", blocks[:, 1:], blocks[:, 1:]))
        value = current * scene.length / (scene.area * voltage)
        interior, window = interior_value(scene, potentials, current, scene.area)
        return ExactEffective(
            value=float(value), conductivity=self.conductivity, length=scene.length,
            area=scene.area, voltage=voltage, current=current, current_top=i_top,
            current_bottom=i_bottom, power=power, potentials=potentials, contact_currents=branch,
            top=scene.top, bottom=scene.bottom, reduction=scene.reduction, check=check,
            solver=report, model=self.model, scene=scene,
            seconds=stage_seconds(scene, start, report.seconds), value_interior=interior,
            interior_window=window, fields=fields, port_conductances=ports, body_power=bodies,
            body_stiffness=self.model.body_stiffness, fill_fraction=float(scene.fill_return[0]),
            unknowns=unknowns, nonzeros=a.nonzeros)


def _check(a: Pattern, state: np.ndarray, flows: np.ndarray, current: float, power: float,
           voltage: float, report: SolverReport, name: str, rtol: float) -> SolutionCheck:
    """The figures of :class:`refdem.solvers.check.SolutionCheck` for the block system.

    ``kirchhoff``: the largest residual of a free particle's current balance
    (its V row) over I, and of a body's dipole balance (its E rows) over I
    times the body's longest lever arm; ``agreement``: the largest difference
    of I_top, -I_bottom and P / dV over I.  ``excursion`` is measured (how far
    a body-centre potential lies outside the electrode range) but not
    limited: the centre value of an affine body is not bound by the maximum
    principle that holds for the continuum's field.
    """
    rows = np.arange(state.size)
    free = ~a.fixed
    potential_rows = free & (rows % 4 == 0)
    field_rows = free & (rows % 4 != 0)
    magnitude = abs(current) if current != 0 else np.inf
    arms = np.repeat(np.maximum(a.arm, np.finfo(float).tiny), 4)
    kirchhoff = max(float(np.max(np.abs(flows[potential_rows]), initial=0.0)),
                    float(np.max(np.abs(flows[field_rows]) / arms[field_rows], initial=0.0))
                    ) / magnitude
    i_top, i_bottom = float(flows[a.top_rows].sum()), float(flows[a.bottom_rows].sum())
    energy = power / voltage
    agreement = max(abs(i_top + i_bottom), abs(i_top - energy), abs(-i_bottom - energy)) \
        / magnitude
    potentials = state.reshape(-1, 4)[:, 0]
    low, high = min(0.0, voltage), max(0.0, voltage)
    excursion = max(0.0, float(np.max(low - potentials, initial=0.0)),
                    float(np.max(potentials - high, initial=0.0))) / abs(voltage)
    direct = name.startswith("direct")
    tolerance = CHECK_TOLERANCE if direct else 4.0 * rtol
    return SolutionCheck(
        current=energy, excursion=excursion, kirchhoff=kirchhoff, agreement=agreement,
        excursion_limit=np.inf, kirchhoff_limit=CHECK_TOLERANCE if direct else np.inf,
        agreement_limit=tolerance, roundoff=np.nan,
        basis=(f"round-off ({report.name})" if direct else f"rtol {rtol:g} ({report.name})")
        + "; body-centre potentials are not bound by the maximum "
        "principle (excursion measured, not limited)")


class ExactPeriodic(PeriodicSystem):
    """The exact model's energy on a periodic cell: ports with the jump, and the bodies."""

    def __init__(self, geo: multicontact.Geometry, kappa: float,
                 grain_boundary: GrainBoundary | None) -> None:
        n = geo.volumes.size
        self.geo, self.kappa = geo, kappa
        self.k_c = _port_pairs(geo, kappa, grain_boundary)
        self.full = _blocks(geo, self.k_c, kappa, np.arange(n), n)
        self.matrix = self.full.tocsr()
        self.potential_unknowns = 4 * np.arange(n)
        self.u_i, self.u_j = _jump_vectors(geo)

    def rhs(self, jump: np.ndarray) -> np.ndarray:
        """``sum_k K_c c_k (u_i e_i + u_j e_j)`` [A, A m]."""
        n, pairs = self.geo.volumes.size, self.geo.pairs
        weight = self.k_c * jump
        out = np.zeros((n, 4))
        for c in range(4):
            out[:, c] = (np.bincount(pairs[:, 0], weights=weight * self.u_i[:, c], minlength=n)
                         + np.bincount(pairs[:, 1], weights=weight * self.u_j[:, c], minlength=n))
        return out.ravel()

    def flows(self, x: np.ndarray, jump: np.ndarray) -> np.ndarray:
        """``K_c (u_i . X_i + u_j . X_j - c_k)`` [A]."""
        states, pairs = x.reshape(-1, 4), self.geo.pairs
        drops = (np.einsum("ki,ki->k", self.u_i, states[pairs[:, 0]])
                 + np.einsum("ki,ki->k", self.u_j, states[pairs[:, 1]]))
        return self.k_c * (drops - jump)

    def power(self, x: np.ndarray, jump: np.ndarray, flows: np.ndarray) -> float:
        """Ports ``sum q^2 / K_c`` plus bodies ``kappa sum beta V |E|^2`` [W]."""
        fields = x.reshape(-1, 4)[:, 1:]
        return float(np.sum(flows**2 / self.k_c)
                     + self.kappa * np.sum(self.geo.volumes * np.einsum("ka,ka->k", fields, fields)))
