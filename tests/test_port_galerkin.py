"""The first coarse matrix assembled contact by contact (refdem.solvers.port_galerkin).

The reference is the formula itself by sparse products: ``P^T (J^T diag(K)
J + diag(b)) P`` with the level's interpolation ``P``, plus the identity on
the ``V`` of the aggregates of fixed unknowns only; and, independently of
the exact model's matrices, the block system of ``block_system`` (4 x 4
blocks summed contact by contact) restricted by the same ``P``.
"""

import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose

import refdem
from refdem.models import exact as multicontact_exact
from refdem.solvers.port_galerkin import PortGalerkin

#: Relative round-off of two summation orders of the same sums (tens of terms) [-].
SUMS = 1e-13


def _reference(assembly, shape, below):
    """``P^T A P`` + identity rows, by scipy's products of the assembled operator."""
    a = assembly.full.assembled()
    coarse = shape.restriction @ a @ shape.interpolation
    empty = (below[:, 0] == 0).astype(float)
    decoupled = np.zeros((below.shape[0], 4))
    decoupled[:, 0] = empty
    return sp.csr_matrix(coarse + sp.diags(decoupled.ravel())), empty


@pytest.mark.parametrize("seed, grain_boundary", [
    (2, None), (5, refdem.GrainBoundary(thickness=2e-7, factor=0.2))])
def test_the_contact_assembly_is_the_galerkin_product(seed, grain_boundary):
    scene = refdem.prepare(refdem.gallery.random_packing(6000, seed=seed))
    assembly = multicontact_exact.ExactModel().assemble(
        scene, conductivity=3.0e5, grain_boundary=grain_boundary, voltage=1.0)
    shapes, contacts = assembly.pattern.hierarchy()
    shape = shapes.shapes[0]
    below = shapes.shapes[1].keep if len(shapes.shapes) > 1 else shapes.coarsest_keep
    mine = contacts(assembly.k_c, assembly.body_terms)
    expected, empty = _reference(assembly, shape, below)
    # the cases the assembly tells apart all occur: contacts within one aggregate and
    # between two, fixed particles, aggregates of fixed V only
    labels = shape.labels
    inside = labels[assembly.pattern.jumps.first] == labels[assembly.pattern.jumps.second]
    assert 0 < inside.sum() < inside.size
    assert empty.sum() > 0 and assembly.pattern.fixed.any()
    assert_allclose(mine.toarray(), expected.toarray(), rtol=0,
                    atol=SUMS * np.abs(expected).max())
    assert (mine != mine.T).nnz == 0  # symmetric to the bit
    assert mine.has_sorted_indices
    unsorted = mine.copy()
    unsorted.has_sorted_indices = False
    unsorted.sort_indices()
    assert np.array_equal(unsorted.indices, mine.indices)  # the flag tells the truth
    assert set(zip(*mine.nonzero(), strict=True)) <= set(zip(*expected.nonzero(), strict=True))
    # the layout is shared by every solve's matrix and cannot be written through it
    other = contacts(2.0 * assembly.k_c, 2.0 * assembly.body_terms)
    assert np.shares_memory(other.indices, mine.indices) and not mine.indices.flags.writeable
    identity = np.zeros((below.shape[0], 4))
    identity[:, 0] = empty
    doubled = 2.0 * expected.toarray() - np.diag(identity.ravel())
    assert_allclose(other.toarray(), doubled, rtol=0, atol=2 * SUMS * np.abs(doubled).max())
    assert_allclose(mine.toarray(), expected.toarray(), rtol=0,
                    atol=SUMS * np.abs(expected).max())  # the second solve left the first alone


def test_the_contact_assembly_restricts_the_block_systems_matrix():
    # against the reference assembly of block_system (no port-jump matrix involved): the
    # first coarse matrix of the pattern's units is S P^T A S P with S = diag(1, 1/ell, ...)
    packing = refdem.gallery.random_packing(2500, seed=8)
    scene = refdem.prepare(packing)
    model = multicontact_exact.ExactModel()
    system = multicontact_exact.block_system(scene, bodies=model.bodies(scene.geometry),
                                             kappa=7.0e5, grain_boundary=None, voltage=1.0)
    assembly = model.assemble(scene, conductivity=7.0e5, grain_boundary=None, voltage=1.0)
    pattern = assembly.pattern
    shapes, contacts = pattern.hierarchy()
    shape = shapes.shapes[0]
    below = shapes.shapes[1].keep if len(shapes.shapes) > 1 else shapes.coarsest_keep
    scale = sp.diags(pattern.unscaled(np.ones(pattern.fixed.size)))
    fine = scale @ system.full.tocsr() @ scale
    empty = np.zeros((below.shape[0], 4))
    empty[:, 0] = below[:, 0] == 0
    expected = (shape.restriction @ fine @ shape.interpolation + sp.diags(empty.ravel())).toarray()
    assert_allclose(contacts(assembly.k_c, assembly.body_terms).toarray(), expected, rtol=0,
                    atol=SUMS * np.abs(expected).max())


def test_bodies_on_the_potentials_are_refused():
    scene = refdem.prepare(refdem.gallery.random_packing(1500, seed=1))
    assembly = multicontact_exact.ExactModel().assemble(scene, conductivity=1.0,
                                                        grain_boundary=None, voltage=1.0)
    _, contacts = assembly.pattern.hierarchy()
    bodies = assembly.body_terms.copy()
    bodies[0] = 1.0
    with pytest.raises(ValueError, match="zero on the V unknowns"):
        contacts(assembly.k_c, bodies)


def test_a_contact_outside_the_coarse_pattern_is_refused():
    scene = refdem.prepare(refdem.gallery.random_packing(1500, seed=1))
    assembly = multicontact_exact.ExactModel().assemble(scene, conductivity=1.0,
                                                        grain_boundary=None, voltage=1.0)
    shapes, contacts = assembly.pattern.hierarchy()
    shape = shapes.shapes[0]
    count = shape.count
    diagonal_only = sp.identity(count, format="csr")
    with pytest.raises(ValueError, match="coarse pattern does not"):
        PortGalerkin(shape, diagonal_only, contacts.ends, contacts.columns, np.ones((count, 4)))


def test_fields_held_fixed_take_nothing_from_the_coarse_level():
    # the general interpolation T_i = diag(keep_i) [[1, o^T], [0, I]] with some E unknowns
    # not kept (the exact model keeps every E; PortGalerkin's general branch): against
    # P^T A P by scipy's products, with P from the hierarchy of that keep
    from refdem.solvers.affine_aggregation import hierarchy

    scene = refdem.prepare(refdem.gallery.random_packing(3000, seed=4))
    assembly = multicontact_exact.ExactModel().assemble(scene, conductivity=2.0e5,
                                                        grain_boundary=None, voltage=1.0)
    pattern = assembly.pattern
    first, second = pattern.jumps.first, pattern.jumps.second
    count = pattern.count
    graph = sp.csr_matrix((np.ones(2 * first.size + count),
                           (np.concatenate([first, second, np.arange(count)]),
                            np.concatenate([second, first, np.arange(count)]))),
                          shape=(count, count))
    keep = (~pattern.fixed).reshape(-1, 4).astype(float)
    keep[::5, 2] = 0.0
    keep[1::7, 1:] = 0.0
    shapes = hierarchy(graph, pattern.centres / pattern.length, keep)
    shape = shapes.shapes[0]
    below = shapes.shapes[1].keep if len(shapes.shapes) > 1 else shapes.coarsest_keep
    contacts = PortGalerkin(shape, shape.graph, pattern.jumps.matrix.data.reshape(-1, 2, 4),
                            pattern.jumps.columns, below)
    assert not contacts._fields
    expected, _ = _reference(assembly, shape, below)
    mine = contacts(assembly.k_c, assembly.body_terms)
    assert_allclose(mine.toarray(), expected.toarray(), rtol=0,
                    atol=SUMS * np.abs(expected).max())
    assert (mine != mine.T).nnz == 0


def test_the_summation_order_depends_on_neither_chunk_nor_threads(monkeypatch):
    # every contact between two aggregates first, then those within one, each in the
    # contacts' order: the same bits for any chunk size and on one or two threads
    from refdem.solvers import port_galerkin

    scene = refdem.prepare(refdem.gallery.random_packing(3000, seed=4))
    assembly = multicontact_exact.ExactModel().assemble(
        scene, conductivity=3.0e5, grain_boundary=None, voltage=1.0)
    shapes, contacts = assembly.pattern.hierarchy()
    first = contacts(assembly.k_c, assembly.body_terms).data
    monkeypatch.setattr(port_galerkin, "_THREADED", 1)  # the two halves
    for chunk in (1, 7, 1 << 20):
        monkeypatch.setattr(port_galerkin, "_CHUNK", chunk)
        halves = contacts(assembly.k_c, assembly.body_terms).data
        if chunk == 1:
            reference = halves
        assert np.array_equal(halves, reference)
    assert_allclose(reference, first, rtol=0, atol=SUMS * np.abs(first).max())
    monkeypatch.setattr(port_galerkin, "_THREADED", 1 << 30)  # one pass, any chunk
    for chunk in (3, 1 << 20):
        monkeypatch.setattr(port_galerkin, "_CHUNK", chunk)
        assert np.array_equal(contacts(assembly.k_c, assembly.body_terms).data, first)


def test_the_jump_matrix_columns_name_each_contacts_particles():
    # Jumps reads the blocks of the two ends off J's column indices (not stored again)
    scene = refdem.prepare(refdem.gallery.random_packing(1200, seed=2))
    pattern = multicontact_exact.pattern(scene, multicontact_exact.ExactModel())
    pairs = scene.geometry.contacts.pairs[pattern.contacts]
    first, second = pattern.number[pairs[:, 0]], pattern.number[pairs[:, 1]]
    jumps = pattern.jumps
    assert np.array_equal(jumps.first, first) and np.array_equal(jumps.second, second)
    assert np.array_equal(jumps.end_blocks(3, 11), np.column_stack([first, second])[3:11].ravel())
    assert np.shares_memory(jumps.columns, jumps.matrix.indices)
