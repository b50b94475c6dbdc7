"""The threaded sparse products of refdem.parallel: scipy's sums, the same for any thread count."""

import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose

from refdem.parallel import row_block_matvec, transpose_matvec

#: Relative round-off of a sum of ~8 products taken in another order [-].
ORDER = 1e-14


@pytest.fixture(scope="module")
def matrix():
    rng = np.random.default_rng(0)
    rows, cols, per_row = 200_000, 60_000, 8
    return sp.csr_matrix((rng.normal(size=rows * per_row), rng.integers(0, cols, rows * per_row),
                          np.arange(0, rows * per_row + 1, per_row)), shape=(rows, cols))


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_row_blocks_are_scipys_product_bit_for_bit(matrix, threads):
    x = np.random.default_rng(1).normal(size=matrix.shape[1])
    out = np.full(matrix.shape[0], np.nan)
    row_block_matvec(matrix, threads, minimum=1)(x, out)
    assert np.array_equal(out, matrix @ x)


def test_the_transpose_does_not_depend_on_the_threads(matrix):
    y = np.random.default_rng(2).normal(size=matrix.shape[0])
    outs = []
    for threads in (1, 2, 4):
        out = np.full(matrix.shape[1], np.nan)
        transpose_matvec(matrix, threads, minimum=1)(y, out)
        outs.append(out)
    expected = matrix.T @ y
    assert_allclose(outs[0], expected, rtol=0, atol=ORDER * np.abs(expected).max())
    assert all(np.array_equal(outs[0], other) for other in outs[1:])
    # accumulate: out += matrix.T @ y
    out = np.ones(matrix.shape[1])
    transpose_matvec(matrix, 2, minimum=1)(y, out, accumulate=True)
    assert_allclose(out - 1.0, expected, rtol=0, atol=ORDER * np.abs(expected).max())


def test_tiny_matrices_take_one_call():
    small = sp.csr_matrix(np.arange(6.0).reshape(3, 2))
    out = np.empty(3)
    row_block_matvec(small)(np.array([1.0, 2.0]), out)
    assert np.array_equal(out, small @ np.array([1.0, 2.0]))
    back = np.empty(2)
    transpose_matvec(sp.csr_matrix(np.ones((1, 2))))(np.array([3.0]), back)
    assert np.array_equal(back, [3.0, 3.0])


def test_map_parts_covers_the_range_once_in_order(monkeypatch):
    from refdem import parallel

    calls = []

    def part(lo, hi):
        calls.append((lo, hi))
        return list(range(lo, hi))

    for threads, n, minimum, single in [(2, 10, 4, False), (2, 3, 4, True), (1, 10, 4, True)]:
        monkeypatch.setenv("REFDEM_NUM_THREADS", str(threads))
        calls.clear()
        got = parallel.map_parts(part, n, minimum=minimum)
        # one part per thread (the cores cap the threads), the range once and in order
        expected = 1 if single else parallel.num_threads()
        assert len(got) == len(calls) == expected and sum(got, []) == list(range(n))


@pytest.mark.parametrize("n", [0, 1, 7, 100_001])
def test_add_halves_sums_both_halves_the_same_on_any_thread_count(n):
    from refdem import parallel

    rng = np.random.default_rng(n)
    values = rng.normal(size=(n, 3))
    targets = rng.integers(0, 50, n)
    seen = []

    def add(lo, hi, out):
        seen.append((lo, hi))
        np.add.at(out, targets[lo:hi], values[lo:hi])

    results = []
    for threads in (1, 2):
        seen.clear()
        out = np.ones((50, 3))
        parallel.add_halves(add, n, out, minimum=8, threads=threads)
        assert sorted(seen) == ([(0, n // 2), (n // 2, n)] if n >= 8 else [(0, n)])
        results.append(out)
    expected = np.ones((50, 3))
    np.add.at(expected, targets, values)
    assert_allclose(results[0], expected, rtol=0, atol=ORDER * max(1.0, np.abs(expected).max()))
    assert np.array_equal(results[0], results[1])  # the halves do not depend on the threads


def test_chunk_bounds_cover_the_range_from_its_start():
    from refdem.parallel import chunk_bounds

    assert chunk_bounds(10, 4) == [(0, 4), (4, 8), (8, 10)]
    assert chunk_bounds(10, 4, start=3) == [(3, 7), (7, 10)]
    assert chunk_bounds(3, 4, start=3) == []


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_block_rows_are_the_csr_product_of_the_same_entries_bit_for_bit(threads):
    # a BSR matrix by block rows: each row summed in column order, as scipy's CSR product of
    # the same entries (zeros inside the blocks stored too) sums it
    rng = np.random.default_rng(3)
    blocks, rows, cols = 40_000, 6_000, 5_000
    data = rng.normal(size=(blocks, 4, 4))
    data[rng.random(size=data.shape) < 0.2] = 0.0
    pattern = sp.random(rows, cols, density=blocks / (rows * cols), format="csr", random_state=rng)
    pattern.sum_duplicates()
    pattern.sort_indices()
    bsr = sp.bsr_matrix((data[:pattern.nnz], pattern.indices, pattern.indptr),
                        shape=(4 * rows, 4 * cols))
    csr = bsr.tocsr()
    assert csr.nnz == 16 * pattern.nnz  # the zeros stay stored
    x = rng.normal(size=4 * cols)
    out = np.full(4 * rows, np.nan)
    row_block_matvec(bsr, threads, minimum=1)(x, out)
    assert np.array_equal(out, csr @ x)


def test_releasing_freed_memory_finds_glibcs_trim_and_changes_no_array():
    # glibc's malloc_trim between the set-up's stages: found on glibc (False elsewhere), and
    # only the resident set changes
    import platform

    from refdem.parallel import release_freed_memory

    kept = np.arange(1000.0)
    freed = [np.ones(1 << 20) for _ in range(4)]
    del freed
    assert release_freed_memory() is (platform.libc_ver()[0] == "glibc")
    assert np.array_equal(kept, np.arange(1000.0))
