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

Nothing of size ``J`` is formed: :class:`PortGalerkin` finds the slot of
every contact's blocks in the coarse block pattern once per geometry (two
integers per contact), and each set of conductances scatters its weighted
outer products into them by scipy's compiled kernel, chunk by chunk.  The
contributions to a slot ``(a, b)`` and to ``(b, a)`` are transposes of each
other added in the same order, and every diagonal contribution is
symmetric, so the matrix is symmetric to the bit, as the cycle needs.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..parallel import chunk_bounds, csc_scatter
from .affine_aggregation import Shape

__all__ = ["PortGalerkin"]

#: Contacts per chunk of the scatter (bounds its temporaries: 4 blocks of 16 per contact) [-].
_CHUNK = 1 << 15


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
    first, second : (m,) int ndarray
        Fine block of each contact's two ends [-].
    below : (count, 4) ndarray
        The next level's keep: 0 for the ``V`` of an aggregate of fixed unknowns only.
    """

    def __init__(self, shape: Shape, graph: sp.csr_matrix, ends: np.ndarray, first: np.ndarray,
                 second: np.ndarray, below: np.ndarray) -> None:
        count = shape.count
        self.shape, self.ends, self.first, self.second = shape, ends, first, second
        self.indptr, self.indices = graph.indptr, graph.indices
        self.index = np.int32 if graph.nnz < 2**31 else np.int64
        keys = np.repeat(np.arange(count, dtype=np.int64), np.diff(graph.indptr)) * count \
            + graph.indices
        self.diagonal = np.searchsorted(keys, np.arange(count, dtype=np.int64) * (count + 1)) \
            .astype(self.index)
        if not np.array_equal(keys[self.diagonal], np.arange(count, dtype=np.int64) * (count + 1)):
            raise ValueError("the coarse block pattern must hold every diagonal block")
        self.cross = np.full((first.size, 2), -1, dtype=self.index)  # slots (a, b), (b, a)
        for lo, hi in chunk_bounds(first.size, 16 * _CHUNK):  # bounds the temporaries
            a, b = shape.labels[first[lo:hi]], shape.labels[second[lo:hi]]
            apart = np.flatnonzero(a != b)
            for column, (row, col) in enumerate(((a, b), (b, a))):
                wanted = row[apart].astype(np.int64) * count + col[apart]
                slots = np.searchsorted(keys, wanted)
                if np.any(slots >= keys.size) or not np.array_equal(keys[slots], wanted):
                    raise ValueError("a contact joins two aggregates the coarse pattern does not")
                self.cross[lo + apart, column] = slots
        self.empty = np.flatnonzero(below[:, 0] == 0)

    def __call__(self, conductances: np.ndarray, bodies: np.ndarray) -> sp.csr_matrix:
        """The coarse matrix (CSR, sorted, symmetric to the bit) for ``K`` and ``b``.

        Parameters
        ----------
        conductances : (m,) ndarray
            ``K`` of every contact, in ``J``'s units.
        bodies : (4 nb,) ndarray
            ``b``, zero on the ``V`` unknowns.
        """
        shape = self.shape
        labels, keep, offsets = shape.labels, shape.keep, shape.offsets
        body = np.asarray(bodies, dtype=float).reshape(-1, 4)
        if np.any(body[:, 0]):
            raise ValueError("the bodies must be zero on the V unknowns")
        data = np.zeros((self.indices.size, 4, 4))
        flat = data.reshape(-1, 16)
        for lo, hi in chunk_bounds(self.first.size, _CHUNK):
            i, j = self.first[lo:hi], self.second[lo:hi]
            w = np.empty((hi - lo, 2, 4))
            for end, block in ((0, i), (1, j)):
                u, k = self.ends[lo:hi, end], keep[block]
                w[:, end, 0] = k[:, 0] * u[:, 0]
                w[:, end, 1:] = offsets[block] * w[:, end, :1] + k[:, 1:] * u[:, 1:]
            cross = self.cross[lo:hi]
            apart = cross[:, 0] >= 0
            together = ~apart
            weight = conductances[lo:hi]
            # one block per contact within an aggregate: w = T_i^T u_i + T_j^T u_j on it
            inside = w[together, 0] + w[together, 1]
            _add(flat, self.diagonal[labels[i[together]]], weight[together],
                 (inside[:, :, None] * inside[:, None, :]).reshape(-1, 16))
            # four per contact between two: (a, a), (a, b), (b, a), (b, b), each contact's in turn
            wa, wb = w[apart, 0], w[apart, 1]
            ab = wa[:, :, None] * wb[:, None, :]
            blocks = np.stack([wa[:, :, None] * wa[:, None, :], ab, ab.transpose(0, 2, 1),
                               wb[:, :, None] * wb[:, None, :]], axis=1)
            where = np.column_stack([self.diagonal[labels[i[apart]]], cross[apart, 0],
                                     cross[apart, 1], self.diagonal[labels[j[apart]]]])
            _add(flat, where.ravel(), np.repeat(weight[apart], 4), blocks.reshape(-1, 16))
        diagonal = data[self.diagonal]
        for d in range(1, 4):
            diagonal[:, d, d] += np.bincount(labels, weights=keep[:, d] * keep[:, d] * body[:, d],
                                             minlength=shape.count)
        diagonal[self.empty, 0, 0] += 1.0
        data[self.diagonal] = diagonal
        count = shape.count
        out = sp.bsr_matrix((data, self.indices, self.indptr), shape=(4 * count, 4 * count)).tocsr()
        out.eliminate_zeros()
        out.sort_indices()
        return out


def _add(flat: np.ndarray, slots: np.ndarray, weights: np.ndarray, values: np.ndarray) -> None:
    """``flat[slots[c]] += weights[c] * values[c]`` for every ``c`` in order (compiled)."""
    if not slots.size:
        return
    index = slots.dtype
    csc_scatter(flat.shape[0], slots.size, 16, np.arange(slots.size + 1, dtype=index), slots,
                np.ascontiguousarray(weights, dtype=float), np.ascontiguousarray(values), flat)
