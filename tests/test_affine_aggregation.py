"""The affine-aggregation preconditioner of the exact multicontact model, and its CG solve."""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from numpy.testing import assert_allclose

import refdem
from refdem.errors import InputError
from refdem.models import exact as multicontact_exact
from refdem.solvers import affine_aggregation
from refdem.solvers.affine_aggregation import AffineAggregationCycle, block_matrix


def _exact_system(packing):
    """The padded block system the exact model builds (its own assembly)."""
    scene = refdem.prepare(packing, neck="geometric", correction=False)
    model = multicontact_exact.ExactModel()
    system = multicontact_exact.block_system(scene, bodies=model.bodies(scene.geometry), kappa=1.0,
                                             grain_boundary=None, voltage=1.0)
    return system.padded, system.fixed, scene.packing.centers[system.particles]


def _solve(scene, **options):
    return multicontact_exact.ExactModel().effective_conductivity(scene, voltage=1.0, **options)


def _dense_operator(cycle, size):
    return np.column_stack([cycle(e) for e in np.eye(size)])


def test_block_matrix_sums_repeated_blocks():
    rng = np.random.default_rng(0)
    rows, cols = rng.integers(0, 5, 40), rng.integers(0, 5, 40)
    blocks = rng.normal(size=(40, 4, 4))
    dense = np.zeros((20, 20))
    for r, c, b in zip(rows, cols, blocks, strict=True):
        dense[4 * r:4 * r + 4, 4 * c:4 * c + 4] += b
    assert_allclose(block_matrix(rows, cols, blocks, 5).toarray(), dense, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("seed", range(3))
def test_block_jacobi_bound_and_cycle_spd(seed):
    # lambda_max(D^-1 A) <= 2 on the finest level and on every Galerkin level (the
    # module's element argument), and the cycle is a symmetric positive definite operator,
    # with zero rows and columns on the electrodes' V, over several levels.
    packing = refdem.gallery.random_packing(300, seed=seed, overlap=0.1)
    matrix, fixed, centres = _exact_system(packing)
    cycle = AffineAggregationCycle(matrix, centres, fixed=fixed, coarsest=40)
    assert len(cycle.levels) >= 2
    keeps = [shape.keep for shape in cycle.hierarchy.shapes] + [cycle.hierarchy.coarsest_keep]
    matrices = [matrix] + [level.matrix for level in cycle.levels[1:]] + [cycle.coarsest]
    for a, keep in zip(matrices, keeps, strict=True):
        free = keep.ravel() > 0
        a = a.toarray()[np.ix_(free, free)]
        blocks = a.shape[0]
        d = np.zeros_like(a)
        start = 0
        for k in keep:  # the diagonal blocks of the kept unknowns
            size = int(k.sum())
            d[start:start + size, start:start + size] = a[start:start + size, start:start + size]
            start += size
        assert start == blocks
        assert np.max(sla.eigh(a, d, eigvals_only=True)) <= 2.0 * (1 + 1e-10)
    for level in cycle.levels[1:]:  # every Galerkin matrix is stored symmetric to the bit
        assert (level.matrix != level.matrix.T).nnz == 0
    b = _dense_operator(cycle, matrix.shape[0])
    free = ~fixed
    b_free = b[np.ix_(free, free)]
    assert_allclose(b_free, b_free.T, rtol=0, atol=1e-10 * np.abs(b_free).max())
    assert np.min(np.linalg.eigvalsh(0.5 * (b_free + b_free.T))) > 0
    # A residual that is zero on the fixed unknowns gives a correction that is zero there.
    assert np.all(b[np.ix_(fixed, free)] == 0) and np.all(b[np.ix_(free, fixed)] == 0)


def test_interpolation_keeps_affine_potentials():
    # V = v + g.c, E = g on a coarse level interpolates to the same affine field on the
    # fine one, at every depth.
    packing = refdem.gallery.random_packing(300, seed=5, overlap=0.1)
    matrix, fixed, centres = _exact_system(packing)
    cycle = AffineAggregationCycle(matrix, centres, coarsest=40)
    g, v = np.array([0.3, -1.2, 2.0]), 0.7
    assert len(cycle.hierarchy.shapes) >= 2
    for shape in cycle.hierarchy.shapes:
        count = shape.count
        sizes = np.bincount(shape.labels, minlength=count)
        coarse_centres = np.column_stack([np.bincount(shape.labels, weights=centres[:, d],
                                                      minlength=count) / sizes for d in range(3)])
        coarse = np.column_stack([v + coarse_centres @ g, np.tile(g, (count, 1))])
        fine = (shape.interpolation @ coarse.ravel()).reshape(-1, 4)
        assert_allclose(fine[:, 0], v + centres @ g, rtol=1e-12)
        assert_allclose(fine[:, 1:], np.tile(g, (len(centres), 1)), rtol=1e-14)
        assert_allclose(shape.offsets, centres - coarse_centres[shape.labels], rtol=1e-14)
        centres = coarse_centres


@pytest.mark.parametrize("seed", range(3))
def test_cg_agrees_with_the_direct_solve(seed):
    packing = refdem.gallery.random_packing(3000, seed=seed)
    scene = refdem.prepare(packing)
    direct = _solve(scene, conductivity=3.0e6, solver="direct")
    for rtol in (1e-6, 1e-10):
        cg = _solve(scene, conductivity=3.0e6, solver="affine-aggregation", rtol=rtol)
        assert cg.solver.name == "affine-aggregation" and cg.solver.iterations > 1
        # The stopping rule bounds the error of the current by rtol.
        assert abs(cg.current / direct.current - 1) <= rtol
        assert cg.solver.error_estimate <= rtol
        active = np.isfinite(direct.potentials)
        assert_allclose(cg.potentials[active], direct.potentials[active], rtol=0,
                        atol=100 * np.sqrt(rtol))
    assert direct.solver.name.startswith("direct")


def test_auto_picks_by_size():
    small = refdem.prepare(refdem.gallery.random_packing(500, seed=1))
    result = _solve(small, conductivity=1.0)
    assert result.unknowns <= multicontact_exact.AUTO_DIRECT_LIMIT
    assert result.solver.name.startswith("direct")
    big = refdem.prepare(refdem.gallery.random_packing(
        multicontact_exact.AUTO_DIRECT_LIMIT // 4 + 2000, seed=1))
    result = _solve(big, conductivity=1.0)
    assert result.unknowns > multicontact_exact.AUTO_DIRECT_LIMIT
    assert result.solver.name == "affine-aggregation"


def test_bad_options_are_refused():
    scene = refdem.prepare(refdem.gallery.random_packing(200, seed=1))
    with pytest.raises(InputError, match="unknown solver"):
        _solve(scene, conductivity=1.0, solver="aggregation")
    for bad in (0.0, 1.0, -1e-3, float("nan"), "1e-6"):
        with pytest.raises(InputError, match="rtol"):
            _solve(scene, conductivity=1.0, rtol=bad)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(InputError, match="max_iterations"):
            _solve(scene, conductivity=1.0, solver="affine-aggregation", max_iterations=bad)
    with pytest.raises(refdem.errors.ConvergenceError, match="did not meet"):
        _solve(scene, conductivity=1.0, solver="affine-aggregation", rtol=1e-12,
               max_iterations=2)
    for bad in (0.0, 1.0):
        with pytest.raises(ValueError, match="damping"):
            AffineAggregationCycle(sp.bsr_matrix(np.eye(4), blocksize=(4, 4)), np.zeros((1, 3)),
                                   damping=bad)
    assert 0 < affine_aggregation.DAMPING < 1


def _assemblies(packing, *, conductivity=2.0e6, grain_boundary=None):
    """The exact model's matrix-free assembly and the reference assembly (4 x 4 blocks summed)."""
    scene = refdem.prepare(packing)
    model = multicontact_exact.ExactModel()
    reference = multicontact_exact.block_system(scene, bodies=model.bodies(scene.geometry),
                                                kappa=conductivity, grain_boundary=grain_boundary,
                                                voltage=1.0)
    assembly = model.assemble(scene, conductivity=conductivity, grain_boundary=grain_boundary,
                              voltage=1.0)
    return scene, reference, assembly


#: Relative round-off of two summation orders of the same sums of ~10 terms [-].
SUMS = 1e-13


def test_the_port_operator_is_the_assembled_matrix():
    # J^T K J + bodies, in the pattern's units S A S (E times a power of two), is the energy's
    # matrix that block_system assembles block by block: full, padded, diagonal blocks, rhs.
    packing = refdem.gallery.random_packing(800, seed=2)
    for grain_boundary in (None, refdem.GrainBoundary(thickness=2e-7, factor=0.2)):
        scene, reference, assembly = _assemblies(packing, grain_boundary=grain_boundary)
        pattern = assembly.pattern
        rng = np.random.default_rng(1)
        x = rng.normal(size=reference.fixed.size)
        for operator, matrix in ((assembly.full, reference.full),
                                 (assembly.padded, reference.padded)):
            expected = pattern.unscaled(matrix @ pattern.unscaled(x))
            assert_allclose(operator @ x, expected, rtol=0, atol=SUMS * np.abs(expected).max())
            scaled = sp.diags(pattern.unscaled(np.ones(x.size))) @ matrix.tocsr() \
                @ sp.diags(pattern.unscaled(np.ones(x.size)))
            if operator is assembly.padded:
                blocks = affine_aggregation.diagonal_blocks(scaled)
                assert_allclose(operator.diagonal_blocks(), blocks, rtol=0,
                                atol=SUMS * np.abs(blocks).max())
                assert_allclose(operator.assembled().toarray(), scaled.toarray(), rtol=0,
                                atol=SUMS * np.abs(scaled).max())
        assert_allclose(assembly.rhs, pattern.unscaled(reference.rhs), rtol=0,
                        atol=SUMS * np.abs(reference.rhs).max())
        assert np.array_equal(pattern.fixed, reference.fixed)
        assert pattern.nonzeros == reference.padded.nnz


def test_the_models_matrix_free_cycle_is_the_reference_cycle():
    # ExactAssembly.cycle (the hierarchy cached from the block graph, the finest level by its
    # products, the first coarse matrix assembled contact by contact) is the cycle of the
    # assembled padded matrix; 8,000 particles for two levels above the dense one.
    packing = refdem.gallery.random_packing(8000, seed=3)
    for grain_boundary in (None, refdem.GrainBoundary(thickness=1e-7, factor=0.3)):
        scene, reference, assembly = _assemblies(packing, grain_boundary=grain_boundary)
        pattern = assembly.pattern
        fast = assembly.cycle()
        slow = AffineAggregationCycle(reference.padded, scene.packing.centers[reference.particles],
                                      fixed=reference.fixed)
        assert fast.sizes == slow.sizes and len(fast.levels) >= 2
        for mine, theirs in zip(fast.hierarchy.shapes, slow.hierarchy.shapes, strict=True):
            assert np.array_equal(mine.labels, theirs.labels)
        assert (fast.levels[1].matrix != fast.levels[1].matrix.T).nnz == 0  # to the bit
        rng = np.random.default_rng(0)
        for _ in range(3):
            r = rng.normal(size=reference.fixed.size)
            r[reference.fixed] = 0.0
            expected = pattern.scaled(slow(pattern.scaled(r)))  # S^-1 B S^-1 r
            assert_allclose(fast(r), expected, rtol=0, atol=1e-10 * np.abs(expected).max())
            assert np.all(fast(r)[reference.fixed] == 0)


def test_the_hierarchy_depends_on_the_geometry_alone():
    # One pattern per scene: another conductivity or grain boundary reuses its hierarchy.
    scene = refdem.prepare(refdem.gallery.random_packing(2500, seed=6))
    model = multicontact_exact.ExactModel()
    first = model.assemble(scene, conductivity=1.0, grain_boundary=None, voltage=1.0)
    second = model.assemble(scene, conductivity=5.0e5, voltage=1.0,
                            grain_boundary=refdem.GrainBoundary(thickness=3e-7, factor=0.1))
    assert first.pattern is second.pattern
    assert first.cycle().hierarchy is second.cycle().hierarchy


def test_cg_meets_rtol_with_a_grain_boundary_and_a_warm_start():
    # The sweeps' solves (a grain boundary, warm-started from another layer's states) against
    # the direct solve: the stopping rule's bound holds and the warm start saves iterations.
    scene = refdem.prepare(refdem.gallery.random_packing(3000, seed=4))
    layer = refdem.GrainBoundary.from_ratio(2e5)
    direct = _solve(scene, conductivity=9.8e5, grain_boundary=layer, solver="direct")
    start = _solve(scene, conductivity=9.8e5, grain_boundary=refdem.GrainBoundary.from_ratio(4e5),
                   solver="affine-aggregation", rtol=1e-8)
    for rtol in (1e-6, 1e-8, 1e-10):
        cold = _solve(scene, conductivity=9.8e5, grain_boundary=layer,
                      solver="affine-aggregation", rtol=rtol)
        warm = _solve(scene, conductivity=9.8e5, grain_boundary=layer,
                      solver="affine-aggregation", rtol=rtol, x0=start.states)
        for result in (cold, warm):
            assert abs(result.current / direct.current - 1) <= rtol
            assert result.solver.error_estimate <= rtol
        assert warm.solver.iterations < cold.solver.iterations


@pytest.mark.parametrize("entries", [7, 100, 1 << 30])
def test_chunked_products_are_scipys_bit_for_bit(monkeypatch, entries):
    # _product cuts the left factor into chunks of rows to bound scipy's allocation; every
    # row of a product depends on that row alone, so data, indices and pointers are scipy's
    monkeypatch.setattr(affine_aggregation, "_PRODUCT_ENTRIES", entries)
    rng = np.random.default_rng(4)
    a = sp.random(300, 200, density=0.05, format="csr", random_state=rng)
    b = sp.random(200, 150, density=0.05, format="csr", random_state=rng)
    mine, theirs = affine_aggregation._product(a, b), sp.csr_matrix(a @ b)
    assert mine.nnz == theirs.nnz and mine.shape == theirs.shape
    for name in ("data", "indices", "indptr"):
        assert np.array_equal(getattr(mine, name), getattr(theirs, name)[:theirs.nnz]
                              if name != "indptr" else theirs.indptr)
    assert mine.data.size == mine.nnz  # no over-allocation kept


def test_the_cycle_restricts_with_the_interpolation_transposed():
    packing = refdem.gallery.random_packing(400, seed=1, overlap=0.1)
    matrix, fixed, centres = _exact_system(packing)
    cycle = AffineAggregationCycle(matrix, centres, fixed=fixed, coarsest=40)
    rng = np.random.default_rng(2)
    for level, shape in zip(cycle.levels, cycle.hierarchy.shapes, strict=True):
        x = rng.normal(size=shape.interpolation.shape[0])
        out = np.empty(shape.interpolation.shape[1])
        level.restriction(x, out)
        expected = shape.interpolation.T @ x
        assert_allclose(out, expected, rtol=0, atol=1e-14 * np.abs(expected).max())
        assert (shape.restriction != shape.interpolation.T).nnz == 0


def test_the_interpolation_is_the_block_matrix_without_its_zeros():
    # _interpolation builds P's CSR directly: the arrays of bsr_matrix(...).tocsr() with
    # eliminate_zeros(), entry for entry (fixed rows, an offset exactly zero)
    rng = np.random.default_rng(5)
    nb, count = 500, 60
    labels = rng.integers(0, count, nb)
    blocks = np.zeros((nb, 4, 4))
    blocks[:, 0, 0] = 1.0
    blocks[:, 0, 1:] = rng.normal(size=(nb, 3))
    blocks[:, 1:, 1:] = np.eye(3)
    blocks[::7, 0, :] = 0.0   # a fixed V
    blocks[3, 0, 2] = 0.0     # an offset of zero
    expected = sp.bsr_matrix((blocks, labels, np.arange(nb + 1)), shape=(4 * nb, 4 * count)).tocsr()
    expected.eliminate_zeros()
    mine = affine_aggregation._interpolation(blocks, labels, count)
    for name in ("data", "indices", "indptr"):
        assert np.array_equal(getattr(mine, name), getattr(expected, name))


@pytest.mark.parametrize("entries", [1, 7, 1 << 19])
def test_diagonal_blocks_are_the_dense_matrix_blocks(monkeypatch, entries):
    # by chunks of rows of about _PRODUCT_ENTRIES stored entries; duplicates summed, unsorted
    # rows, empty rows (leading ones too) and a matrix with nothing stored
    monkeypatch.setattr(affine_aggregation, "_PRODUCT_ENTRIES", entries)
    rng = np.random.default_rng(6)
    nb = 40
    a = sp.random(4 * nb, 4 * nb, density=0.08, format="coo", random_state=rng)
    a.row[a.row < 9] += 9  # the first rows empty
    doubled = sp.coo_matrix((np.r_[a.data, 2 * a.data], (np.r_[a.row, a.row], np.r_[a.col, a.col])),
                            shape=a.shape)
    for matrix in (a.tocsr(), doubled, doubled.tocsr(), sp.csr_matrix(a.shape)):
        dense = matrix.toarray()
        expected = np.stack([dense[4 * k:4 * k + 4, 4 * k:4 * k + 4] for k in range(nb)])
        assert_allclose(affine_aggregation.diagonal_blocks(matrix), expected, rtol=1e-15, atol=0)


def test_the_cycle_writes_into_out_and_gives_the_same_bits():
    packing = refdem.gallery.random_packing(300, seed=1, overlap=0.1)
    matrix, fixed, centres = _exact_system(packing)
    for coarsest in (40, 10**6):  # several levels; none (the coarsest solve alone)
        cycle = AffineAggregationCycle(matrix, centres, fixed=fixed, coarsest=coarsest)
        r = np.random.default_rng(3).normal(size=matrix.shape[0])
        r[fixed] = 0.0
        new = cycle(r)
        out = np.full_like(r, np.nan)
        assert cycle(r, out=out) is out
        assert np.array_equal(out, new) and np.array_equal(cycle(r), new)
        assert new is not cycle(r)  # without out: a new array every call
        for bad in (r, np.empty(r.size + 1), np.empty(r.size, dtype=np.float32)):
            with pytest.raises(ValueError, match="out must be"):
                cycle(r, out=bad)


def test_the_cycle_may_work_in_a_callers_buffer():
    # the exact model hands the cycle the CG's product buffer as its finest work vector
    scene = refdem.prepare(refdem.gallery.random_packing(2000, seed=3))
    assembly = multicontact_exact.ExactModel().assemble(
        scene, conductivity=1.0, grain_boundary=None, voltage=1.0)
    r = np.random.default_rng(1).normal(size=assembly.rhs.size)
    r[assembly.pattern.fixed] = 0.0
    own = assembly.cycle()(r)
    work = np.full(r.size, np.nan)
    shared = assembly.cycle(work)
    assert shared.levels and shared.levels[0].buffers[0] is work
    assert np.array_equal(shared(r), own)
    work[:] = np.inf  # whatever it holds between applications
    assert np.array_equal(shared(r), own)
    with pytest.raises(ValueError, match="work vector"):
        assembly.cycle(np.empty(r.size - 4))


@pytest.mark.parametrize("entries", [16, 700, 1 << 30])
def test_products_and_diagonal_blocks_of_a_bsr_matrix_are_its_csr_ones(monkeypatch, entries):
    # the first coarse matrix comes as BSR: by block rows, each converted to CSR, the products
    # and diagonal blocks are those of its CSR matrix (the same entries, zeros stored) bit for bit
    monkeypatch.setattr(affine_aggregation, "_PRODUCT_ENTRIES", entries)
    rng = np.random.default_rng(7)
    nb = 120
    pattern = sp.random(nb, nb, density=0.05, format="csr", random_state=rng) + sp.eye(nb)
    pattern = sp.csr_matrix(pattern)
    pattern.sort_indices()
    data = rng.normal(size=(pattern.nnz, 4, 4))
    data[:, 0, 1] = 0.0
    bsr = sp.bsr_matrix((data, pattern.indices, pattern.indptr), shape=(4 * nb, 4 * nb))
    csr = bsr.tocsr()
    b = sp.random(4 * nb, 50, density=0.1, format="csr", random_state=rng)
    mine, theirs = affine_aggregation._product(bsr, b), affine_aggregation._product(csr, b)
    for name in ("data", "indices", "indptr"):
        assert np.array_equal(getattr(mine, name), getattr(theirs, name))
    assert np.array_equal(affine_aggregation.diagonal_blocks(bsr),
                          affine_aggregation.diagonal_blocks(csr))


def test_the_hierarchy_keeps_its_mask_as_bool_with_the_same_levels():
    # keep is stored as bool (an eighth of the float's bytes): a 0/1 float mask gives the
    # same aggregates, offsets and interpolation bit for bit; anything but 0 and 1 is refused
    packing = refdem.gallery.random_packing(600, seed=2, overlap=0.1)
    matrix, fixed, centres = _exact_system(packing)
    nb = matrix.shape[0] // 4
    bsr = sp.bsr_matrix(matrix, blocksize=(4, 4))
    graph = sp.csr_matrix((np.ones(bsr.indices.size), bsr.indices, bsr.indptr), shape=(nb, nb))
    mask = (~fixed).reshape(-1, 4)
    one, other = (affine_aggregation.hierarchy(graph, centres, keep, coarsest=40)
                  for keep in (mask, mask.astype(float)))
    assert len(one.shapes) >= 2
    for a, b in zip(one.shapes, other.shapes, strict=True):
        assert a.keep.dtype == bool and np.array_equal(a.keep, b.keep)
        assert np.array_equal(a.labels, b.labels) and np.array_equal(a.offsets, b.offsets)
        assert (a.interpolation != b.interpolation).nnz == 0
    assert np.array_equal(mask[:, 0] == 0, fixed.reshape(-1, 4)[:, 0])
    with pytest.raises(ValueError, match="0 and 1 only"):
        affine_aggregation.hierarchy(graph, centres, 0.5 * mask)


def test_a_coarse_matrix_as_bsr_gives_its_csr_products():
    # _blocked stores the entries a block lacks as zeros: products gain + 0 x terms only,
    # so the mat-vec and the next Galerkin product have the CSR matrix's values bit for bit
    from refdem.parallel import row_block_matvec

    rng = np.random.default_rng(8)
    csr = sp.random(400, 400, density=0.03, format="csr", random_state=rng)
    csr = sp.csr_matrix(csr + csr.T)
    bsr = affine_aggregation._blocked(csr)
    assert bsr.blocksize == (4, 4) and bsr.has_sorted_indices
    assert np.array_equal(bsr.toarray(), csr.toarray())
    x = rng.normal(size=400)
    out = np.empty(400)
    for threads in (1, 2):
        row_block_matvec(bsr, threads, minimum=1)(x, out)
        assert np.array_equal(out, csr @ x)
    p = sp.random(400, 60, density=0.05, format="csr", random_state=rng)
    mine, theirs = affine_aggregation._product(bsr, p), affine_aggregation._product(csr, p)
    assert np.array_equal(mine.toarray(), theirs.toarray())
