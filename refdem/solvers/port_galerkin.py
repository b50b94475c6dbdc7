r"""The first coarse matrix of a port system, ``P^T A P``, assembled contact by contact.

The exact model's matrix is ``A = J^T diag(K) J + diag(b)``: row ``k`` of
``J`` is the port jump of contact ``k``, ``u_i . X_i + u_j . X_j`` on the
4-unknown blocks ``i`` and ``j`` of its two particles, ``K_k`` its port
pair and ``b`` the bodies (on the ``E`` unknowns only).  With the affine
interpolation ``P`` of a :class:`~refdem.solvers.affine_aggregation.Shape`
(one block ``T_i = diag(keep_i) [[1, o_i^T], [0, I]]`` per fine block,
``o_i = c_i - c_a``), the first coarse matrix is

.. math::

    P^T A P = \sum_k K_k\, w_k w_k^T + \sum_a \mathrm{diag}(0, B_a),
    \qquad w_k = T_i^T u_i \oplus T_j^T u_j,

``T_i^T u = (k_0 u_0,\; o\, k_0 u_0 + k_E u_E)`` on the aggregate ``a`` of
``i`` and ``b`` of ``j``: four 4 x 4 blocks per contact, ``(a, a)``,
``(a, b)``, ``(b, a)``, ``(b, b)``, or one, ``(a, a)`` with ``w = T_i^T
u_i + T_j^T u_j``, when both ends are in one aggregate; ``B_a`` sums its
members' bodies.  The aggregates whose ``V`` no fine unknown interpolates
from (every member held fixed) get a 1 on that diagonal, which decouples
them (:func:`~refdem.solvers.affine_aggregation.hierarchy`'s next level
leaves them out).

Nothing of size ``J`` is formed: :class:`PortGalerkin` finds the slots of
every contact's blocks in the coarse block pattern once per geometry (two
integers per contact: the slots of ``(a, b)`` and ``(b, a)``; the diagonal
ones follow from the aggregates) and lays the coarse matrix out as BSR of
4 x 4 blocks (one column index per block, the block pattern's own, shared
read-only by every solve); each set of conductances scatters the outer
products of its vectors scaled by ``sqrt(K)`` straight into the blocks by
scipy's compiled kernel (no block is formed first), from 65,536 contacts
on the two halves of them on two threads
(:func:`refdem.parallel.add_halves`: the same bits on any number).
The contributions to ``(a, b)`` and to ``(b, a)`` are transposes of each
other added in the same order, and every diagonal contribution is
symmetric, so the matrix is symmetric to the bit, as the cycle needs.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..parallel import add_halves, chunk_bounds, csc_scatter
from .affine_aggregation import Shape

__all__ = ["PortGalerkin"]

#: Contacts per chunk of the scatter (bounds its temporaries: about 50 numbers per contact) [-].
_CHUNK = 1 << 13
#: Contacts from which the two halves are scattered on two threads [-].
_THREADED = 1 << 16


class PortGalerkin:
    """``P^T (J^T diag(K) J + diag(b)) P`` for one level's :class:`Shape`, for any ``K`` and ``b``.

    Parameters
    ----------
    shape : Shape
        The finest level of the hierarchy (its aggregates, offsets and keep).
    graph : (count, count) scipy.sparse.csr_matrix
        The block pattern of the coarse matrix (canonical, the diagonal included):
        ``Shape.graph``.
    ends : (m, 2, 4) ndarray
        ``u_i`` and ``u_j`` of every contact (the rows of ``J``: kept as a view).
    columns : (m, 2, 4) int ndarray
        Their columns in ``J``, ``4 i + (0..3)`` and ``4 j + (0..3)`` (kept as a
        view: the fine blocks ``i`` and ``j`` of the two ends are read off them).
    below : (count, 4) ndarray
        The next level's keep: 0 for the ``V`` of an aggregate of fixed unknowns only.
    """

    def __init__(self, shape: Shape, graph: sp.csr_matrix, ends: np.ndarray, columns: np.ndarray,
                 below: np.ndarray) -> None:
        count = shape.count
        self.shape, self.ends, self.columns = shape, ends, columns
        self.size = columns.shape[0]
        blocks = graph.nnz
        self.index = np.int32 if 16 * blocks < 2**31 else np.int64
        keys = np.repeat(np.arange(count, dtype=np.int64), np.diff(graph.indptr)) * count \
            + graph.indices
        diagonal = np.searchsorted(keys, np.arange(count, dtype=np.int64) * (count + 1))
        if not np.array_equal(keys[diagonal], np.arange(count, dtype=np.int64) * (count + 1)):
            raise ValueError("the coarse block pattern must hold every diagonal block")
        # the layout of the coarse matrix: BSR of 4 x 4 blocks on the graph's pattern (one
        # column index per block), shared read-only by every solve's matrix; row r of block
        # slot s is the quad (four entries) 4 s + r of its data
        self.indices = np.array(graph.indices, dtype=self.index)
        self.indptr = np.array(graph.indptr, dtype=self.index)
        for array in (self.indices, self.indptr):
            array.flags.writeable = False
        # every contact's slots of the blocks (a, b) and (b, a), -1 when both ends are in one
        # aggregate; those of (a, a) and (b, b) are the diagonal's of a and b
        self.slots = np.full((self.size, 2), -1, dtype=self.index)
        for lo, hi in chunk_bounds(self.size, 16 * _CHUNK):  # bounds the temporaries
            a, b = shape.labels[self._block(slice(lo, hi), 0)], shape.labels[self._block(
                slice(lo, hi), 1)]
            apart = np.flatnonzero(a != b)
            for column, (row, col) in ((0, (a, b)), (1, (b, a))):
                wanted = row[apart].astype(np.int64) * count + col[apart]
                found = np.searchsorted(keys, wanted)
                if np.any(found >= keys.size) or not np.array_equal(keys[found], wanted):
                    raise ValueError("a contact joins two aggregates the coarse pattern does not")
                self.slots[lo + apart, column] = found
        self.diagonal = diagonal.astype(self.index)
        self.empty = np.flatnonzero(below[:, 0] == 0)
        self._free = np.ascontiguousarray(shape.keep[:, 0])  # keep of V, and are all E kept?
        self._fields = bool(np.all(shape.keep[:, 1:] == 1))
        # the scatter's column pointers: four entries per block slot, four slots per contact
        self._pointers = np.arange(0, 16 * _CHUNK + 1, 4, dtype=self.index)

    def __call__(self, conductances: np.ndarray, bodies: np.ndarray) -> sp.bsr_matrix:
        """The coarse matrix (BSR of 4 x 4 blocks, sorted, symmetric to the bit) for ``K`` and ``b``.

        Parameters
        ----------
        conductances : (m,) ndarray
            ``K`` of every contact, in ``J``'s units.
        bodies : (4 nb,) ndarray
            ``b``, zero on the ``V`` unknowns.

        Notes
        -----
        The matrix shares its block column indices and row pointers (read-only)
        with every other solve's; its blocks are its own.  Every entry of a
        stored block is stored, zero or not.
        """
        shape = self.shape
        keep = shape.keep
        body = np.asarray(bodies, dtype=float).reshape(-1, 4)
        if np.any(body[:, 0]):
            raise ValueError("the bodies must be zero on the V unknowns")
        data = np.zeros((self.indices.size, 4, 4))
        add_halves(lambda lo, hi, out: self._contacts(lo, hi, conductances, out), self.size,
                   data, minimum=_THREADED)
        for d in range(1, 4):
            data[self.diagonal, d, d] += np.bincount(
                shape.labels, weights=keep[:, d] * keep[:, d] * body[:, d], minlength=shape.count)
        data[self.diagonal[self.empty], 0, 0] += 1.0
        count = shape.count
        out = sp.bsr_matrix((data, self.indices, self.indptr), shape=(4 * count, 4 * count))
        out.has_sorted_indices = True
        return out

    def _contacts(self, start: int, stop: int, conductances: np.ndarray, data: np.ndarray) -> None:
        """The blocks of contacts ``start:stop`` added into ``data`` (the BSR blocks).

        Each contact's vectors are scaled by ``sqrt(K_k)``, so that every
        block is an outer product of two of them, each entry one product
        (``v v^T`` symmetric to the bit).  The contacts between two
        aggregates first and then those within one, each kind in the
        contacts' order, by chunks (the summation order depends on neither
        the chunk size nor the number of threads).
        """
        quads = data.reshape(-1, 4)
        for within in (False, True):
            for lo, hi in chunk_bounds(stop, _CHUNK, start=start):
                chunk = self.slots[lo:hi]
                picked = lo + np.flatnonzero((chunk[:, 0] < 0) == within)
                if not picked.size:
                    continue
                v = self._vectors(picked, conductances)
                labels = self.shape.labels
                if within:  # one block per contact, (a, a) with v = v_i + v_j on it
                    inside = v[:, 0] + v[:, 1]
                    self._add(quads, self.diagonal[labels[self._block(picked, 0)]], inside, inside)
                    continue
                # four blocks per contact between two aggregates, (a, a), (a, b), (b, a),
                # (b, b): row r of the block of (x, y) is x_r y, so the kernel's weights are
                # x_r and its vectors y, and no block is formed
                slots = np.empty((picked.size, 4), dtype=self.index)
                slots[:, 0] = self.diagonal[labels[self._block(picked, 0)]]
                slots[:, 1:3] = self.slots[picked]
                slots[:, 3] = self.diagonal[labels[self._block(picked, 1)]]
                pair = v.reshape(-1, 8)
                self._add(quads, slots.ravel(), np.repeat(v, 2, axis=1), np.tile(pair, 2))

    def _block(self, contacts, end: int) -> np.ndarray:
        """The fine block of end ``end`` (0: first, 1: second) of ``contacts`` (a slice or indices)."""
        return self.columns[contacts, end, 0] // 4

    def _vectors(self, picked: np.ndarray, conductances: np.ndarray) -> np.ndarray:
        """``sqrt(K_k) (T_i^T u_i, T_j^T u_j)`` of the contacts ``picked``, (k, 2, 4)."""
        keep, offsets = self.shape.keep, self.shape.offsets
        v = np.empty((picked.size, 2, 4))
        for end in (0, 1):
            block = self._block(picked, end)
            u = self.ends[picked, end]
            np.multiply(self._free[block], u[:, 0], out=v[:, end, 0])
            np.multiply(offsets[block], v[:, end, :1], out=v[:, end, 1:])
            v[:, end, 1:] += u[:, 1:] if self._fields else keep[block, 1:] * u[:, 1:]
        v *= np.sqrt(conductances[picked])[:, None, None]
        return v

    def _add(self, quads: np.ndarray, slots: np.ndarray, weights: np.ndarray,
             vectors: np.ndarray) -> None:
        """``weights[s, r] * vectors[s]`` added to row ``r`` of block slot ``slots[s]``, in order.

        scipy's compiled kernel: a column per slot, with the four rows of its
        block as its entries and the vector as its values.
        """
        if not slots.size:
            return
        rows = (4 * slots[:, None] + np.arange(4, dtype=self.index)).ravel()
        pointers = self._pointers
        if slots.size + 1 > pointers.size:  # a chunk larger than at construction
            pointers = np.arange(0, 4 * slots.size + 1, 4, dtype=self.index)
        csc_scatter(quads.shape[0], slots.size, 4, pointers[:slots.size + 1], rows,
                    np.ascontiguousarray(weights).reshape(-1),
                    np.ascontiguousarray(vectors).reshape(-1, 4), quads)
