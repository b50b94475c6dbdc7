r"""A multigrid preconditioner for the exact multicontact model: affine aggregation.

The exact multicontact system (:mod:`refdem.multicontact_exact`) has four
unknowns per particle, its potential ``V_i`` and its body field ``E_i``,
stored here interleaved (``4 i + 0`` is ``V_i``, ``4 i + 1..3`` is ``E_i``), so
that its matrix is a block matrix of 4 x 4 blocks, one block row per particle.
Its near null space is not the constant alone (as for a conductance matrix)
but the affine potentials ``V_i = v + g . c_i``, ``E_i = g``: they make every
port jump zero and cost only the bodies' energy.  A scalar aggregation of
``V`` cannot represent them, which is why refdem's scalar aggregation and
Jacobi need 100-200 CG iterations on this system.

Each level groups its blocks into aggregates (pyamg's standard aggregation
of the block graph) with a centre ``c_a`` (the mean of its members' centres)
and four coarse unknowns ``(V_a, E_a)``; the prolongation interpolates
affinely::

    V_i = V_a + (c_i - c_a) . E_a,     E_i = E_a,

one 4 x 4 block ``T_i`` per fine block row, so that the affine potentials of
the fine level are exactly those of the coarse one (``V_a = v + g . c_a``,
``E_a = g``) at every depth.  The Galerkin operator ``A_c = P^T A P`` is the
blocks ``T_i^T A_ij T_j`` summed over the aggregates of ``i`` and ``j``.
Unknowns held fixed (the electrodes' ``V``) are zero rows of ``P`` and of
the smoother, and so is the ``V`` of an aggregate of fixed particles only,
on every level below.

The smoother is damped block Jacobi ``S = omega D^{-1}``, ``D`` the 4 x 4
diagonal blocks.  Every contact couples two blocks and every body one, so
``A <= 2 D`` (each contact's 8 x 8 positive semidefinite element matrix
``[[X, Y], [Y^T, Z]]`` is at most twice ``diag(X, Z)``), at every level
(a Galerkin product keeps the element structure) and on every principal
submatrix: ``lambda_max(D^{-1} A) <= 2``, and any ``omega < 1`` makes
``2 S - S A S`` positive definite.  The cycle is that of
:mod:`refdem.aggregation`,

.. math::

    B = 2 S - S A S + (I - S A) P B_c P^T (I - A S),

symmetric positive definite at every depth, with a dense Cholesky factor at
the coarsest level (at most :data:`COARSEST` unknowns): the fixed SPD
operator the PCG stopping rule of :mod:`refdem.solvers` needs.  Every
Galerkin matrix is stored averaged with its transpose (symmetric to the
bit; the product is only to round-off).

The set-up is split in two (:func:`hierarchy`): the aggregates, the blocks
``T_i`` and every level's pattern depend on the block graph and the centres
alone, and the exact model computes them once per scene geometry
(:mod:`refdem.models.exact`); the values (diagonal blocks, Galerkin
matrices, the coarsest factor) are each solve's.  The finest level enters
by its products only (:meth:`AffineAggregationCycle.from_parts`): the exact
model applies ``J^T K J`` with its port jumps ``J`` and never assembles its
matrix.  The CG around the cycle is refdem's (:mod:`refdem.solvers.krylov`),
in double precision, and so is the cycle (a single-precision cycle has not
been measured: docs/performance.md, "The exact model at scale").
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..parallel import row_block_matvec, sparse_kernel, transpose_matvec
from .aggregation import aggregates

__all__ = ["AffineAggregationCycle", "AffineHierarchy", "COARSEST", "CORRECTION_SCALE", "DAMPING",
           "MIN_REDUCTION", "Shape", "block_coo", "block_matrix", "diagonal_blocks", "hierarchy"]

#: Levels are coarsened until at most this many unknowns remain (dense Cholesky) [-].
COARSEST = 2_000
#: Block-Jacobi damping omega [-]; any value below 1 keeps the cycle SPD (``A <= 2 D``).
DAMPING = 0.9
#: Scale alpha of the coarse correction at every level [-] (any alpha > 0 keeps it SPD).
CORRECTION_SCALE = 1.5
#: Stop coarsening when a level keeps more than this fraction of its blocks [-].
MIN_REDUCTION = 0.8
#: Stored entries of a product's left factor per chunk (:func:`_product`) [-].
_PRODUCT_ENTRIES = 1 << 19
#: Blocks inverted at a time by the smoother's set-up (bounds its temporaries) [-].
_CHUNK = 1 << 14
#: Products with fewer stored entries run in one thread: below, waking a second one costs
#: more than it saves (measured at 17k particles: 1.5 ms a cycle for the first coarse level) [-].
THREAD_ENTRIES = 1 << 20


def block_matrix(rows: np.ndarray, cols: np.ndarray, blocks: np.ndarray,
                 nb: int) -> sp.bsr_matrix:
    """The (4 nb x 4 nb) BSR matrix of 4 x 4 ``blocks`` at block positions (rows, cols), summed."""
    order = np.lexsort((cols, rows))
    rows, cols, blocks = rows[order], cols[order], blocks[order]
    keys = rows.astype(np.int64) * nb + cols
    first = np.ones(keys.size, dtype=bool)
    first[1:] = keys[1:] != keys[:-1]
    starts = np.flatnonzero(first)
    data = np.add.reduceat(blocks, starts, axis=0) if keys.size else blocks
    rows, cols = rows[starts], cols[starts]
    indptr = np.zeros(nb + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=nb), out=indptr[1:])
    return sp.bsr_matrix((data, cols, indptr), shape=(4 * nb, 4 * nb))


def block_coo(matrix: sp.bsr_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Block row and column of every stored 4 x 4 block of ``matrix``, and the blocks (a view)."""
    nb = matrix.shape[0] // 4
    rows = np.repeat(np.arange(nb), np.diff(matrix.indptr))
    return rows, matrix.indices.astype(np.int64), matrix.data


def diagonal_blocks(matrix: sp.spmatrix) -> np.ndarray:
    """The 4 x 4 diagonal blocks of a matrix with interleaved blocks of four, (nb, 4, 4).

    By chunks of rows of about :data:`_PRODUCT_ENTRIES` stored entries of
    its canonical CSR form (a copy only if it has duplicates or unsorted
    rows): the temporaries are the chunk's, not the matrix's.
    """
    nb = matrix.shape[0] // 4
    if matrix.format == "bsr" and matrix.blocksize == (4, 4):  # the stored diagonal blocks
        bsr = matrix
        if not bsr.has_canonical_format:
            bsr = bsr.copy()
            bsr.sum_duplicates()
        rows = np.repeat(np.arange(nb, dtype=bsr.indices.dtype), np.diff(bsr.indptr))
        on = np.flatnonzero(bsr.indices == rows)
        out = np.zeros((nb, 4, 4))
        out[rows[on]] = bsr.data[on]
        return out
    csr = sp.csr_matrix(matrix)
    if not csr.has_canonical_format:
        csr = csr.copy()
        csr.sum_duplicates()
    out = np.zeros((nb, 4, 4))
    indptr = csr.indptr
    # the row of every _PRODUCT_ENTRIES-th stored entry starts a chunk (none if none stored)
    cuts = np.unique(np.searchsorted(indptr, np.arange(0, csr.nnz, _PRODUCT_ENTRIES), "right") - 1)
    edges = [*cuts.tolist(), 4 * nb] if cuts.size else []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        start, stop = int(indptr[lo]), int(indptr[hi])
        rows = np.repeat(np.arange(lo, hi), np.diff(indptr[lo:hi + 1]))
        columns = csr.indices[start:stop]
        on = columns // 4 == rows // 4
        rows, columns = rows[on], columns[on]
        out[rows // 4, rows % 4, columns % 4] = csr.data[start:stop][on]
    return out


def _smoother(diagonal: np.ndarray, keep: np.ndarray, omega: float) -> np.ndarray:
    """``omega D^{-1}`` on the kept unknowns (zero rows and columns elsewhere), symmetric.

    Computed in place: ``diagonal`` is overwritten and returned.
    """
    index = np.arange(4)
    for lo in range(0, diagonal.shape[0], _CHUNK):  # in place, a chunk at a time
        block, kept = diagonal[lo:lo + _CHUNK], keep[lo:lo + _CHUNK]
        outer = kept[:, :, None] * kept[:, None, :]
        block *= outer
        block[:, index, index] += 1.0 - kept   # the identity's rows for the others
        inverse = np.linalg.inv(block)
        inverse *= outer
        block[:] = inverse
        block += inverse.transpose(0, 2, 1)
        block *= 0.5 * omega
    return diagonal


def _pattern(matrix: sp.spmatrix) -> sp.csr_matrix:
    """The sparsity pattern of ``matrix`` as a canonical CSR matrix of ones."""
    out = sp.csr_matrix(matrix, copy=True)
    out.sum_duplicates()
    out.sort_indices()
    out.data = np.ones(out.indices.size)
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class Shape:
    """One level's geometry-only part: its aggregates and its interpolation.

    Attributes
    ----------
    labels : (nb,) int ndarray
        Aggregate of each block [-].
    count : int
        Blocks of the next level [-].
    keep : (nb, 4) bool ndarray
        True for the unknowns of this level, False for those held fixed (in
        arithmetic, 1 and 0) [-].
    offsets : (nb, 3) ndarray
        ``c_i - c_a`` of each block [m]: ``T_i = [[k, (c_i - c_a)^T k], [0, I]]``
        with ``k`` the block's ``keep`` of ``V``.
    interpolation : scipy.sparse.csr_matrix
        ``P`` (4 nb x 4 count), one block ``T_i`` at ``(i, labels[i])``.
    graph : scipy.sparse.csr_matrix
        The block pattern of the next level (count x count, canonical, ones):
        ``L^T G L`` of this level's pattern ``G`` and aggregates ``L``.
    """

    labels: np.ndarray
    count: int
    keep: np.ndarray
    offsets: np.ndarray
    interpolation: sp.csr_matrix
    graph: sp.csr_matrix

    @property
    def restriction(self) -> sp.csr_matrix:
        """``P^T`` as a CSR matrix, formed on demand (the cycle restricts with ``P`` itself)."""
        return self.interpolation.T.tocsr()


@dataclasses.dataclass(frozen=True, eq=False)
class AffineHierarchy:
    """The geometry-only part of the cycle: every level's :class:`Shape`, and the coarsest's keep."""

    shapes: tuple[Shape, ...]
    coarsest_keep: np.ndarray

    @property
    def sizes(self) -> list[int]:
        """Unknowns per level, finest first [-]."""
        return [4 * shape.labels.size for shape in self.shapes] + [self.coarsest_keep.size]


def hierarchy(graph: sp.spmatrix, centres: np.ndarray, keep: np.ndarray, *,
              coarsest: int | None = None) -> AffineHierarchy:
    """Aggregates and interpolations of every level, from the block graph and the centres alone.

    Parameters
    ----------
    graph : (nb, nb) sparse matrix
        The block sparsity pattern of the finest matrix (its diagonal included).
    centres : (nb, 3) ndarray
        Centre of each block's particle [m] (any unit of length: ``T`` scales with it).
    keep : (nb, 4) ndarray
        1 (or True) for free unknowns, 0 for those held fixed [-]; stored as
        bool (a mask: an eighth of the float's bytes).
    coarsest : int, optional
        Coarsen until at most this many unknowns remain [-] (default :data:`COARSEST`).

    Notes
    -----
    Each level's graph is the structural pattern ``L^T G L`` of its Galerkin
    operator (``L`` the aggregates' indicator), so the hierarchy depends on
    the geometry alone, never on the values.  An aggregate keeps its ``V``
    if any member's is free.
    """
    coarsest = COARSEST if coarsest is None else int(coarsest)
    current = _pattern(graph)
    centres = np.asarray(centres, dtype=float)
    keep = np.asarray(keep)
    if keep.dtype != bool:
        if not np.all((keep == 0) | (keep == 1)):
            raise ValueError("keep must hold 0 and 1 only")
        keep = keep != 0
    shapes: list[Shape] = []
    while 4 * current.shape[0] > coarsest:
        nb = current.shape[0]
        labels, count = aggregates(current)
        if count > MIN_REDUCTION * nb:
            break
        sizes = np.bincount(labels, minlength=count)
        coarse_centres = np.column_stack([
            np.bincount(labels, weights=centres[:, d], minlength=count) / sizes for d in range(3)])
        offsets = centres - coarse_centres[labels]
        blocks = np.zeros((nb, 4, 4))
        blocks[:, 0, 0] = 1.0
        blocks[:, 0, 1:] = offsets
        blocks[:, 1:, 1:] = np.eye(3)
        blocks *= keep[:, :, None]  # fixed unknowns take nothing from the coarse level
        interpolation = _interpolation(blocks, labels, count)
        del blocks
        indicator = sp.csr_matrix((np.ones(nb), labels, np.arange(nb + 1)), shape=(nb, count))
        current = _pattern(_product(indicator.T.tocsr(), _product(current, indicator)))
        shapes.append(Shape(labels, count, keep, offsets, interpolation, current))
        next_keep = np.ones((count, 4), dtype=bool)
        next_keep[:, 0] = np.bincount(labels, weights=keep[:, 0], minlength=count) > 0
        centres, keep = coarse_centres, next_keep
    return AffineHierarchy(tuple(shapes), keep)


def _interpolation(blocks: np.ndarray, labels: np.ndarray, count: int) -> sp.csr_matrix:
    """``P`` as CSR: block ``i`` at block column ``labels[i]``, its zero entries not stored.

    Row ``4 i + r`` holds row ``r`` of block ``i`` in column order: the
    matrix that ``bsr_matrix(...).tocsr()`` and ``eliminate_zeros()`` give,
    entry for entry, without the sixteen stored entries per block between.
    """
    nb = labels.size
    values = blocks.reshape(4 * nb, 4)
    stored = values != 0
    kind = np.int32 if 16 * max(nb, count) < 2**31 else np.int64
    indptr = np.zeros(4 * nb + 1, dtype=kind)
    np.cumsum(stored.sum(axis=1), out=indptr[1:])
    columns = np.broadcast_to((4 * labels.astype(kind))[:, None, None] + np.arange(4, dtype=kind),
                              (nb, 4, 4)).reshape(4 * nb, 4)
    return sp.csr_matrix((values[stored], columns[stored], indptr), shape=(4 * nb, 4 * count))


_BSR_MATVEC = sparse_kernel("bsr_matvec")


def _block_diagonal(blocks: np.ndarray) -> sp.bsr_matrix:
    nb = blocks.shape[0]
    return sp.bsr_matrix((np.ascontiguousarray(blocks), np.arange(nb, dtype=np.int32),
                          np.arange(nb + 1, dtype=np.int32)), shape=(4 * nb, 4 * nb))


def _add_block_product(matrix: sp.bsr_matrix, x: np.ndarray, out: np.ndarray) -> None:
    """``out += matrix @ x`` for a BSR matrix, into ``out`` (scipy's kernel: no temporary)."""
    if _BSR_MATVEC is None:  # pragma: no cover - a scipy without its private kernels
        out += matrix @ x
        return
    rows, cols = matrix.blocksize
    _BSR_MATVEC(matrix.shape[0] // rows, matrix.shape[1] // cols, rows, cols, matrix.indptr,
                matrix.indices, matrix.data.ravel(), x, out)


def _product(a: sp.csr_matrix, b: sp.csr_matrix) -> sp.csr_matrix:
    """``a @ b`` for CSR matrices by chunks of rows of ``a``: the same entries in the same order.

    scipy allocates a product for an upper bound of its entries (``b``'s row
    lengths summed over ``a``'s entries, several times the true count here)
    and keeps that allocation; by chunks the bound is a chunk's, and the
    parts are copied to their size.  Each row of a product depends on that
    row of ``a`` alone, so the result is scipy's bit for bit.
    """
    b = sp.csr_matrix(b)
    step = a.blocksize[0] if a.format == "bsr" else 1  # a BSR ``a``: by block rows, each as CSR
    if step == 1:
        a = sp.csr_matrix(a)
    if a.nnz <= _PRODUCT_ENTRIES:
        out = sp.csr_matrix(_csr_rows(a, 0, a.shape[0]) @ b)
        return sp.csr_matrix((out.data[:out.nnz].copy(), out.indices[:out.nnz].copy(), out.indptr),
                             shape=out.shape)
    rows = max(step, int(a.shape[0] * _PRODUCT_ENTRIES // a.nnz) // step * step)
    data, indices, counts = [], [], []
    for lo in range(0, a.shape[0], rows):
        part = sp.csr_matrix(_csr_rows(a, lo, min(lo + rows, a.shape[0])) @ b)
        data.append(part.data[:part.nnz].copy())
        indices.append(part.indices[:part.nnz].copy())
        counts.append(np.diff(part.indptr))
        del part
    nnz = sum(piece.size for piece in data)
    kind = np.int32 if max(nnz, a.shape[0], b.shape[1]) < 2**31 else np.int64
    indptr = np.zeros(a.shape[0] + 1, dtype=kind)
    np.cumsum(np.concatenate(counts), out=indptr[1:])
    # the parts copied into the product one by one, each freed once copied: the pages of
    # the (uninitialised) output fill as the parts go, so about one copy is resident
    out_data, out_indices = np.empty(nnz, dtype=data[0].dtype), np.empty(nnz, dtype=kind)
    at = 0
    for k in range(len(data)):
        size = data[k].size
        out_data[at:at + size], out_indices[at:at + size] = data[k], indices[k]
        data[k] = indices[k] = None
        at += size
    return sp.csr_matrix((out_data, out_indices, indptr), shape=(a.shape[0], b.shape[1]))


def _csr_rows(a: sp.spmatrix, lo: int, hi: int) -> sp.csr_matrix:
    """Rows ``lo:hi`` of a CSR matrix, or of a BSR one (block-row aligned) as CSR.

    A BSR matrix's rows come out with every entry of its blocks stored (zeros
    too) and in column order: the CSR matrix of the same entries.
    """
    if a.format != "bsr":
        return a[lo:hi] if (lo, hi) != (0, a.shape[0]) else a
    rows, cols = a.blocksize
    first, last = lo // rows, hi // rows
    start, stop = int(a.indptr[first]), int(a.indptr[last])
    part = sp.bsr_matrix((a.data[start:stop], a.indices[start:stop],
                          a.indptr[first:last + 1] - a.indptr[first]), shape=(hi - lo, a.shape[1]))
    return part.tocsr()


def _symmetric(matrix: sp.spmatrix) -> sp.csr_matrix:
    """``(A + A^T) / 2``: symmetric to the bit (a Galerkin product is only to round-off)."""
    out = sp.csr_matrix(matrix + matrix.T)
    out.data *= 0.5
    out.sort_indices()
    return out


def _decoupled(matrix: sp.csr_matrix, keep: np.ndarray) -> sp.csr_matrix:
    """Identity rows for the unknowns no fine unknown interpolates from (an aggregate of fixed ``V``).

    Their rows and columns of ``P^T A P`` are zero; a 1 on the diagonal
    decouples them (the smoother and ``P`` of the level are zero there, so
    their residual never enters).
    """
    empty = keep.ravel() == 0
    if not empty.any():
        return matrix
    out = sp.csr_matrix(matrix + sp.diags(empty.astype(float)))
    out.sort_indices()
    return out


def _blocked(matrix: sp.csr_matrix) -> sp.bsr_matrix:
    """A coarse matrix as BSR of 4 x 4 blocks (one column index per block, not per entry).

    The entries a block lacks are stored as zeros: a product's sums gain
    ``+ 0 x`` terms only, so its values are the CSR matrix's.
    """
    out = sp.bsr_matrix(matrix, blocksize=(4, 4))
    out.sort_indices()
    return out


@dataclasses.dataclass(eq=False)
class _Level:
    product: Callable[[np.ndarray, np.ndarray], None]   # out[:] = A x
    smoothing: sp.bsr_matrix                             # omega D^{-1}, block diagonal
    prolongation: Callable[[np.ndarray, np.ndarray], None]  # out[:] = P x
    restriction: Callable[[np.ndarray, np.ndarray], None]   # out[:] = P^T x
    matrix: sp.bsr_matrix | None      # A (None for a finest level given by its products)
    buffers: tuple   # t of this level, the restricted residual, the next level's x (or None)


class AffineAggregationCycle:
    """The V-cycle ``B`` of the module docstring, a symmetric positive definite operator.

    Parameters
    ----------
    matrix : scipy.sparse matrix
        Symmetric positive definite with 4 x 4 blocks, unknowns interleaved
        (V, E_x, E_y, E_z) per block [S, S m, S m^2]: the exact model's element matrix.
    centres : (nb, 3) ndarray
        Centre of each block's particle [m].
    fixed : (4 nb,) bool ndarray, optional
        Unknowns held fixed: their rows and columns of ``matrix`` are not used
        (the identity's or the energy's); the cycle's rows and columns there
        are zero [-].
    coarsest : int, optional
        Coarsen until at most this many unknowns remain [-] (default :data:`COARSEST`).
    damping : float, optional
        omega of the block-Jacobi smoother, in (0, 1) (default :data:`DAMPING`).
    scale : float, optional
        alpha of the coarse correction, > 0 (default :data:`CORRECTION_SCALE`).

    Notes
    -----
    ``cycle(r)`` returns ``B r`` for a residual ``r``; ``sizes`` lists the
    unknowns per level, finest first.  :meth:`from_parts` builds the same
    cycle from a cached :class:`AffineHierarchy` and the finest level's
    products.
    """

    def __init__(self, matrix: sp.spmatrix, centres: np.ndarray, *,
                 fixed: np.ndarray | None = None, coarsest: int | None = None,
                 damping: float | None = None, scale: float | None = None) -> None:
        nb = matrix.shape[0] // 4
        if getattr(matrix, "blocksize", (4, 4)) != (4, 4) or matrix.shape[0] != 4 * nb:
            raise ValueError(f"the matrix must have 4 x 4 blocks, got "
                             f"{getattr(matrix, 'blocksize', matrix.shape)}")
        _check_options(damping, scale)
        keep = np.ones((nb, 4)) if fixed is None else \
            (~np.asarray(fixed, dtype=bool)).reshape(-1, 4).astype(float)
        csr = sp.csr_matrix(matrix)
        bsr = sp.bsr_matrix(csr, blocksize=(4, 4))
        graph = sp.csr_matrix((np.ones(bsr.indices.size), bsr.indices, bsr.indptr), shape=(nb, nb))
        shape = hierarchy(graph, centres, keep, coarsest=coarsest)
        galerkin = None
        if shape.shapes:
            below = shape.shapes[1].keep if len(shape.shapes) > 1 else shape.coarsest_keep
            first = shape.shapes[0]
            galerkin = _blocked(_decoupled(_symmetric(_product(
                first.restriction, _product(csr, first.interpolation))), below))
        self._build(shape, row_block_matvec(csr, minimum=THREAD_ENTRIES), diagonal_blocks(csr), galerkin, csr,
                    damping=damping, scale=scale)

    @classmethod
    def from_parts(cls, shape: AffineHierarchy, product: Callable[[np.ndarray, np.ndarray], None],
                   diagonal: np.ndarray, galerkin: sp.spmatrix | None, *,
                   damping: float | None = None, scale: float | None = None,
                   finest: sp.spmatrix | None = None,
                   work: np.ndarray | None = None) -> AffineAggregationCycle:
        """The cycle of ``shape`` with its finest level given by products.

        Parameters
        ----------
        shape : AffineHierarchy
            From :func:`hierarchy` on the finest block graph.
        product : callable
            ``product(x, out)``: ``out[:] = A x`` for the finest ``A``.
        diagonal : (nb, 4, 4) ndarray
            The finest level's diagonal blocks of ``A`` (overwritten).
        galerkin : sparse matrix or None
            ``P^T A P`` for the finest level's ``P``, symmetric to the bit and with
            the identity's rows for the unknowns of the next level that no fine
            one interpolates from (None if ``shape`` has no level: ``finest`` is
            then factorised densely).
        damping, scale
            As for the constructor.
        finest : sparse matrix, optional
            ``A`` itself, needed only when ``shape`` has no level.
        work : ndarray, optional
            The finest level's work vector (default its own): any array of its
            size whose contents are dead between applications of the cycle
            (the CG's product buffer, :func:`refdem.solvers.registry._pcg`).
        """
        _check_options(damping, scale)
        cycle = cls.__new__(cls)
        cycle._build(shape, product, diagonal, galerkin, finest, damping=damping, scale=scale,
                     work=work)
        return cycle

    def _build(self, shape: AffineHierarchy, product: Callable, diagonal: np.ndarray,
               galerkin: sp.spmatrix | None, finest: sp.spmatrix | None, *,
               damping: float | None, scale: float | None,
               work: np.ndarray | None = None) -> None:
        omega = DAMPING if damping is None else float(damping)
        self.scale = CORRECTION_SCALE if scale is None else float(scale)
        self.hierarchy = shape
        self.levels: list[_Level] = []
        current = None
        if not shape.shapes:
            if finest is None:
                raise ValueError("a hierarchy without levels needs the finest matrix")
            current = sp.csr_matrix(finest)
        for depth, level in enumerate(shape.shapes):
            nb = level.labels.size
            below = (shape.shapes[depth + 1].keep if depth + 1 < len(shape.shapes)
                     else shape.coarsest_keep)
            if depth == 0:
                matrix, blocks, level_product = None, diagonal, product
                current = galerkin if galerkin.format == "bsr" else sp.csr_matrix(galerkin)
                diagonal = galerkin = None  # consumed: the smoother overwrites the blocks
            else:
                matrix, blocks = current, diagonal_blocks(current)
                level_product = row_block_matvec(current, minimum=THREAD_ENTRIES)
                current = _blocked(_decoupled(_symmetric(_product(
                    level.restriction, _product(current, level.interpolation))), below))
            # t (A x, then r - A x, then P x) and the restricted residual; the next level's
            # x (the caller gives the finest's; the coarsest solve returns its own)
            deeper = depth + 1 < len(shape.shapes)
            t = work if depth == 0 and work is not None else np.empty(4 * nb)
            if t.shape != (4 * nb,) or t.dtype != np.float64:
                raise ValueError(f"the work vector must be {4 * nb} float64 numbers")
            buffers = (t, np.empty(4 * level.count), np.empty(4 * level.count) if deeper else None)
            smoothing = _block_diagonal(_smoother(blocks, level.keep, omega))
            del blocks
            self.levels.append(_Level(level_product, smoothing,
                                      row_block_matvec(level.interpolation,
                                                       minimum=THREAD_ENTRIES),
                                      transpose_matvec(level.interpolation,
                                                       minimum=THREAD_ENTRIES), matrix, buffers))
        self.coarsest = current
        try:
            self._factor = sla.cho_factor(current.toarray(), lower=True, check_finite=False)
            self._coarse_smoothing = None
        except np.linalg.LinAlgError:
            # round-off made the coarsest Galerkin matrix indefinite: block Jacobi there
            # keeps B symmetric positive definite
            self._factor = None
            self._coarse_smoothing = _block_diagonal(
                _smoother(diagonal_blocks(current), shape.coarsest_keep, omega))

    @property
    def sizes(self) -> list[int]:
        """Unknowns per level, finest first [-]."""
        return self.hierarchy.sizes

    def __call__(self, residual: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Return ``B r`` for the residual ``r`` of the finest level: a new array, or ``out``.

        ``out`` (a float array like ``r``, not sharing its memory) is
        overwritten and returned: a CG that keeps one preconditioned residual
        allocates nothing per iteration.
        """
        r = np.asarray(residual, dtype=float)
        if out is not None and (out.shape != r.shape or out.dtype != r.dtype
                                or np.may_share_memory(out, r)):
            raise ValueError("out must be a float array of the residual's shape, apart from it")
        if not self.levels:
            z = self._cycle(0, r, None)
            if out is None:
                return z
            out[:] = z
            return out
        return self._cycle(0, r, np.empty_like(r) if out is None else out)

    def _cycle(self, depth: int, r: np.ndarray, x: np.ndarray | None) -> np.ndarray:
        """``x = B_depth r`` (``x`` a buffer of the level above, or the caller's), returned."""
        if depth == len(self.levels):
            if self._factor is None:
                return self._coarse_smoothing @ r
            return sla.cho_solve(self._factor, r, check_finite=False)
        level = self.levels[depth]
        t, coarse_r, coarse_x = level.buffers
        x.fill(0.0)
        _add_block_product(level.smoothing, r, x)
        level.product(x, t)
        np.subtract(r, t, out=t)
        level.restriction(t, coarse_r)
        coarse = self._cycle(depth + 1, coarse_r, coarse_x)
        coarse *= self.scale
        level.prolongation(coarse, t)
        x += t
        level.product(x, t)
        np.subtract(r, t, out=t)
        _add_block_product(level.smoothing, t, x)
        return x


def _check_options(damping: float | None, scale: float | None) -> None:
    if damping is not None and not 0 < damping < 1:
        raise ValueError(f"the block-Jacobi damping must be in (0, 1), got {damping!r}")
    if scale is not None and not scale > 0:
        raise ValueError(f"the coarse-correction scale must be > 0, got {scale!r}")
