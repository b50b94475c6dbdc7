"""The resistor network as a graph, with no physics in it (MODEL.md section 4).

Nodes are particle indices, branches are rows of ``pairs`` with a
conductance each.  This module builds the conductance-weighted graph
Laplacian (Eq. 4), finds connected components, removes what carries no
current, condenses the Dirichlet (electrode) nodes out of the system without
overwriting rows (Eqs. 7-9), and evaluates electrode currents (Eq. 16) and
the dissipated power.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .errors import ElectrodeError, InputError, NonFiniteError, NoPathError, ShapeError

__all__ = [
    "laplacian",
    "components",
    "Reduction",
    "reduce_network",
    "CondensedSystem",
    "condense",
    "node_currents",
    "branch_currents",
    "dissipated_power",
]


def _adjacency(pairs: np.ndarray, weights: np.ndarray, n: int) -> sp.csr_matrix:
    rows = np.concatenate([pairs[:, 0], pairs[:, 1]])
    cols = np.concatenate([pairs[:, 1], pairs[:, 0]])
    data = np.concatenate([weights, weights])
    return sp.csr_matrix((data, (rows, cols)), shape=(n, n))


def laplacian(pairs: np.ndarray, conductances: np.ndarray, n: int) -> sp.csr_matrix:
    r"""Conductance-weighted graph Laplacian K of Eq. 4.

    .. math:: K_{ii} = \sum_j K_{ij}, \qquad K_{ij} = -K_{ij}^{branch}

    Parameters
    ----------
    pairs : (m, 2) int ndarray
        Branch end nodes [-].
    conductances : (m,) ndarray
        Branch conductances [S].
    n : int
        Number of nodes [-].

    Returns
    -------
    (n, n) scipy.sparse.csr_matrix
        Symmetric, singular (its rows sum to zero) [S].
    """
    adjacency = _adjacency(pairs, conductances, n)
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    return (sp.diags(degree) - adjacency).tocsr()


def components(pairs: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    """Connected components of the graph.

    Parameters
    ----------
    pairs : (m, 2) int ndarray
        Branch end nodes [-].
    n : int
        Number of nodes [-].

    Returns
    -------
    count : int
        Number of components (isolated nodes count as components) [-].
    labels : (n,) int ndarray
        Component label of each node [-].
    """
    graph = _adjacency(pairs, np.ones(pairs.shape[0]), n)
    count, labels = connected_components(graph, directed=False)
    return int(count), labels


@dataclasses.dataclass(frozen=True)
class Reduction:
    """What remains of a network once the nodes that carry no current are gone.

    Attributes
    ----------
    active : (n,) bool ndarray
        Nodes kept for the solve [-].
    floating : (n,) bool ndarray
        Nodes in components that do not join the two electrodes: their
        potential is undefined (NaN in results) [-].
    pruned_nodes : (k,) int ndarray
        Dead-end nodes removed in pruning order (trees hanging from the
        network by one branch carry no current) [-].
    pruned_parents : (k,) int ndarray
        The node each pruned node hangs from: it takes that node's potential [-].
    pruned_rounds : (k,) int ndarray
        The pruning round that removed each pruned node [-].
    branches : (m_active,) int ndarray
        Indices of the branches between active nodes [-].
    largest_floating_cluster : int
        Size of the largest floating component [-].
    """

    active: np.ndarray
    floating: np.ndarray
    pruned_nodes: np.ndarray
    pruned_parents: np.ndarray
    pruned_rounds: np.ndarray
    branches: np.ndarray
    largest_floating_cluster: int

    @property
    def n_floating(self) -> int:
        """Number of floating (removed) nodes [-]."""
        return int(np.count_nonzero(self.floating))

    @property
    def n_pruned(self) -> int:
        """Number of dead-end nodes pruned [-]."""
        return int(self.pruned_nodes.shape[0])

    def fill_potentials(self, potentials: np.ndarray) -> np.ndarray:
        """Return potentials with pruned nodes set to their parent's and floating ones to NaN.

        Parameters
        ----------
        potentials : (n,) ndarray
            Potentials valid at the active nodes [V].

        Returns
        -------
        (n,) ndarray
            A new array [V].
        """
        filled = np.array(potentials, dtype=float)
        # Undo the pruning round by round, last round first; within a round
        # no parent is itself pruned, so one vector assignment per round is exact.
        for round_ in range(int(self.pruned_rounds.max(initial=-1)), -1, -1):
            this = self.pruned_rounds == round_
            filled[self.pruned_nodes[this]] = filled[self.pruned_parents[this]]
        filled[self.floating] = np.nan
        return filled


def _check_electrode(name: str, index: np.ndarray, n: int) -> np.ndarray:
    index = np.unique(np.asarray(index).reshape(-1))
    if index.size == 0:
        raise ElectrodeError(f"the {name} electrode holds no particle")
    if not np.issubdtype(index.dtype, np.integer):
        raise ElectrodeError(f"{name} electrode indices must be integers, got dtype {index.dtype}")
    if index[0] < 0 or index[-1] >= n:
        raise ElectrodeError(
            f"{name} electrode index out of range 0..{n - 1}: {index[0] if index[0] < 0 else index[-1]}"
        )
    return index


def reduce_network(pairs: np.ndarray, n: int, top: np.ndarray, bottom: np.ndarray, *,
                   prune: bool = True) -> Reduction:
    """Find the nodes that can carry current between the two electrodes.

    A node carries current only if its component holds a node of each
    electrode; the others float.  With ``prune``, trees hanging from the
    network by a single branch (repeatedly removing free nodes of degree
    one) are removed too: no current flows in them and each takes the
    potential of the node it hangs from.

    Parameters
    ----------
    pairs : (m, 2) int ndarray
        Branch end nodes [-].
    n : int
        Number of nodes [-].
    top, bottom : int ndarray
        Electrode node indices [-], disjoint and non-empty.
    prune : bool
        Remove dead-end trees as well.

    Returns
    -------
    Reduction

    Raises
    ------
    ElectrodeError
        If an electrode set is empty, out of range, or the two overlap.
    NoPathError
        If no component holds nodes of both electrodes.
    """
    top = _check_electrode("top", top, n)
    bottom = _check_electrode("bottom", bottom, n)
    both = np.intersect1d(top, bottom)
    if both.size:
        raise ElectrodeError(
            f"{both.size} particle(s) belong to both electrodes, first: {both[0]}"
        )
    _, labels = components(pairs, n)
    conducting = np.intersect1d(labels[top], labels[bottom])
    if conducting.size == 0:
        raise NoPathError(
            f"no chain of contacts joins the top electrode ({top.size} particles) to the bottom "
            f"electrode ({bottom.size} particles)"
        )
    active = np.isin(labels, conducting)
    floating = ~active
    largest = 0
    if floating.any():
        largest = int(np.max(np.bincount(labels[floating])))
    fixed = np.zeros(n, dtype=bool)
    fixed[top] = True
    fixed[bottom] = True
    branch_mask = active[pairs[:, 0]] & active[pairs[:, 1]]
    pruned_nodes: list[np.ndarray] = []
    pruned_parents: list[np.ndarray] = []
    pruned_rounds: list[np.ndarray] = []
    if prune:
        degree = np.bincount(pairs[branch_mask].ravel(), minlength=n)
        while True:
            leaves = active & ~fixed & (degree == 1)
            if not leaves.any():
                break
            live = np.flatnonzero(branch_mask)
            ends = pairs[live]
            leaf_end = leaves[ends]
            hit = leaf_end.any(axis=1)
            # Two leaves joined to each other form an isolated pair, which a
            # component check would have removed unless it holds no electrode
            # node; that cannot happen in an active component, so each hit
            # branch has exactly one leaf end.
            rows = live[hit]
            ends, leaf_end = ends[hit], leaf_end[hit]
            nodes = np.where(leaf_end[:, 0], ends[:, 0], ends[:, 1])
            parents = np.where(leaf_end[:, 0], ends[:, 1], ends[:, 0])
            pruned_nodes.append(nodes)
            pruned_parents.append(parents)
            pruned_rounds.append(np.full(nodes.size, len(pruned_rounds), dtype=np.int64))
            active[nodes] = False
            branch_mask[rows] = False
            np.subtract.at(degree, nodes, 1)
            np.subtract.at(degree, parents, 1)
    return Reduction(
        active=active,
        floating=floating,
        pruned_nodes=np.concatenate(pruned_nodes) if pruned_nodes else np.empty(0, dtype=np.int64),
        pruned_parents=(np.concatenate(pruned_parents) if pruned_parents
                        else np.empty(0, dtype=np.int64)),
        pruned_rounds=(np.concatenate(pruned_rounds) if pruned_rounds
                       else np.empty(0, dtype=np.int64)),
        branches=np.flatnonzero(branch_mask),
        largest_floating_cluster=largest,
    )


@dataclasses.dataclass(frozen=True)
class CondensedSystem:
    r"""The network with its prescribed potentials eliminated, Eqs. 7-9.

    ``matrix @ x = rhs`` is :math:`K_{uu} V_u = I_{res} = -K_{up} V_p`.  The
    electrode currents are affine in ``x``:
    ``I_top = top_constant - top_weights @ x[top_unknowns]`` and likewise for the bottom;
    the dissipated power is ``power_offset - x @ (rhs + residual)``.

    Attributes
    ----------
    matrix : scipy.sparse.csr_matrix
        K_uu, symmetric positive definite [S].
    rhs : ndarray
        I_res [A].
    free : ndarray
        Node index of each unknown [-].
    fixed_potentials : ndarray
        Potential of every node, NaN where free [V].
    top_unknowns, bottom_unknowns : ndarray
        Unknowns joined to the top (bottom) electrode by a branch [-].
    top_weights, bottom_weights : ndarray
        Their coefficients in the electrode currents [S].
    top_constant, bottom_constant : float
        Electrode currents at ``x = 0`` [A].
    power_offset : float
        Power dissipated in branches between prescribed nodes plus
        ``sum K_up V_p^2`` [W].
    voltage : float
        Potential difference between the electrodes [V].
    """

    matrix: sp.csr_matrix
    rhs: np.ndarray
    free: np.ndarray
    fixed_potentials: np.ndarray
    top_unknowns: np.ndarray
    bottom_unknowns: np.ndarray
    top_weights: np.ndarray
    bottom_weights: np.ndarray
    top_constant: float
    bottom_constant: float
    power_offset: float
    voltage: float

    def electrode_currents(self, x: np.ndarray) -> tuple[float, float]:
        """Return (I_top, I_bottom) [A] for unknowns ``x`` [V]; positive into the network."""
        return (float(self.top_constant - self.top_weights @ x[self.top_unknowns]),
                float(self.bottom_constant - self.bottom_weights @ x[self.bottom_unknowns]))

    def power(self, x: np.ndarray, residual: np.ndarray | None = None) -> float:
        """Return the dissipated power sum K_ij (V_i - V_j)^2 [W] for unknowns ``x`` [V]."""
        if residual is None:
            residual = self.rhs - self.matrix @ x
        return float(self.power_offset - (x @ self.rhs + x @ residual))

    def potentials(self, x: np.ndarray) -> np.ndarray:
        """Return the potential of every node [V], free nodes from ``x``."""
        full = self.fixed_potentials.copy()
        full[self.free] = x
        return full


def condense(pairs: np.ndarray, conductances: np.ndarray, n: int, top: np.ndarray,
             bottom: np.ndarray, *, voltage: float, active: np.ndarray | None = None
             ) -> CondensedSystem:
    """Eliminate the electrode nodes (Eqs. 7-9), assembling K_uu directly.

    The top electrode is held at ``voltage``, the bottom one at 0 V.  Rows
    of prescribed nodes are not overwritten: they are never assembled.

    Parameters
    ----------
    pairs : (m, 2) int ndarray
        Branch end nodes [-].
    conductances : (m,) ndarray
        Branch conductances [S], finite and > 0.
    n : int
        Number of nodes [-].
    top, bottom : int ndarray
        Electrode node indices [-].
    voltage : float
        Top electrode potential [V]; the bottom one is at 0 V.
    active : (n,) bool ndarray, optional
        Nodes to keep; branches touching other nodes are dropped.

    Returns
    -------
    CondensedSystem
    """
    pairs = np.asarray(pairs)
    conductances = np.asarray(conductances, dtype=float)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or conductances.shape != (pairs.shape[0],):
        raise ShapeError(
            f"pairs must be (m, 2) and conductances (m,), got {pairs.shape} and {conductances.shape}"
        )
    if not np.all(np.isfinite(conductances)):
        raise NonFiniteError("branch conductances must be finite")
    if np.any(conductances <= 0):
        raise InputError("branch conductances must be > 0")
    if not (np.isfinite(voltage) and voltage != 0):
        raise InputError(f"voltage must be finite and non-zero, got {voltage}")
    if active is None:
        active = np.ones(n, dtype=bool)
    keep = active[pairs[:, 0]] & active[pairs[:, 1]]
    pairs, conductances = pairs[keep], conductances[keep]
    potentials = np.full(n, np.nan)
    potentials[bottom] = 0.0
    potentials[top] = float(voltage)
    is_fixed = ~np.isnan(potentials)
    free = np.flatnonzero(active & ~is_fixed)
    number = np.full(n, -1, dtype=np.int64)
    number[free] = np.arange(free.size)
    i, j = pairs[:, 0], pairs[:, 1]
    fi, fj = number[i], number[j]
    both_free = (fi >= 0) & (fj >= 0)
    nu = free.size
    # K_uu: off-diagonal entries from free-free branches, the diagonal from
    # every branch touching a free node (including those to electrodes).
    diagonal = (np.bincount(fi[fi >= 0], weights=conductances[fi >= 0], minlength=nu)
                + np.bincount(fj[fj >= 0], weights=conductances[fj >= 0], minlength=nu))
    ff_i, ff_j, ff_k = fi[both_free], fj[both_free], conductances[both_free]
    rows = np.concatenate([ff_i, ff_j, np.arange(nu)])
    cols = np.concatenate([ff_j, ff_i, np.arange(nu)])
    data = np.concatenate([-ff_k, -ff_k, diagonal])
    matrix = sp.csr_matrix((data, (rows, cols)), shape=(nu, nu))
    matrix.sum_duplicates()
    # Branches with one free and one prescribed end feed I_res and the
    # electrode currents; branches with two prescribed ends only the latter.
    mixed_i = (fi >= 0) & (fj < 0)
    mixed_j = (fj >= 0) & (fi < 0)
    free_end = np.concatenate([fi[mixed_i], fj[mixed_j]])
    fixed_end = np.concatenate([j[mixed_i], i[mixed_j]])
    k_mixed = np.concatenate([conductances[mixed_i], conductances[mixed_j]])
    v_fixed = potentials[fixed_end]
    rhs = np.bincount(free_end, weights=k_mixed * v_fixed, minlength=nu)
    top_mask = np.zeros(n, dtype=bool)
    top_mask[top] = True
    on_top = top_mask[fixed_end]
    top_unknowns, top_slot = np.unique(free_end[on_top], return_inverse=True)
    top_weights = np.bincount(top_slot, weights=k_mixed[on_top], minlength=top_unknowns.size)
    bottom_unknowns, bottom_slot = np.unique(free_end[~on_top], return_inverse=True)
    bottom_weights = np.bincount(bottom_slot, weights=k_mixed[~on_top],
                                 minlength=bottom_unknowns.size)
    top_constant = float(np.sum(k_mixed[on_top] * v_fixed[on_top]))
    bottom_constant = float(np.sum(k_mixed[~on_top] * v_fixed[~on_top]))
    both_fixed = (fi < 0) & (fj < 0)
    drop = potentials[i[both_fixed]] - potentials[j[both_fixed]]
    k_fixed = conductances[both_fixed]
    i_top_direct = np.where(top_mask[i[both_fixed]], k_fixed * drop, -k_fixed * drop)
    top_constant += float(np.sum(i_top_direct[drop != 0]))
    bottom_constant -= float(np.sum(i_top_direct[drop != 0]))
    power_offset = float(np.sum(k_mixed * v_fixed**2) + np.sum(k_fixed * drop**2))
    return CondensedSystem(
        matrix=matrix,
        rhs=rhs,
        free=free,
        fixed_potentials=potentials,
        top_unknowns=top_unknowns,
        bottom_unknowns=bottom_unknowns,
        top_weights=top_weights,
        bottom_weights=bottom_weights,
        top_constant=top_constant,
        bottom_constant=bottom_constant,
        power_offset=power_offset,
        voltage=float(voltage),
    )


def node_currents(pairs: np.ndarray, conductances: np.ndarray, potentials: np.ndarray
                  ) -> np.ndarray:
    """Net current leaving each node into its branches, ``(K V)_i`` [A].

    Parameters
    ----------
    pairs : (m, 2) int ndarray
        Branch end nodes [-].
    conductances : (m,) ndarray
        Branch conductances [S].
    potentials : (n,) ndarray
        Node potentials [V]; NaN nodes must not appear in ``pairs``.

    Returns
    -------
    (n,) ndarray
        Zero at free nodes of an exact solution (Kirchhoff, Eq. 1); the
        electrode currents of Eq. 16 at prescribed nodes [A].
    """
    flow = branch_currents(pairs, conductances, potentials)
    n = potentials.shape[0]
    return (np.bincount(pairs[:, 0], weights=flow, minlength=n)
            - np.bincount(pairs[:, 1], weights=flow, minlength=n))


def branch_currents(pairs: np.ndarray, conductances: np.ndarray, potentials: np.ndarray
                    ) -> np.ndarray:
    """Current in each branch from ``pairs[:, 0]`` to ``pairs[:, 1]``, Eq. 3 [A]."""
    return conductances * (potentials[pairs[:, 0]] - potentials[pairs[:, 1]])


def dissipated_power(pairs: np.ndarray, conductances: np.ndarray, potentials: np.ndarray
                     ) -> float:
    """Total Joule power ``sum K_ij (V_i - V_j)^2`` [W]."""
    drop = potentials[pairs[:, 0]] - potentials[pairs[:, 1]]
    return float(np.sum(conductances * drop**2))
