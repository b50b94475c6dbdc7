"""Threads for the embarrassingly parallel stages (neck radii, contact search, mat-vecs).

numpy's ufuncs, scipy's sparse kernels and the k-d tree queries release the
GIL on large arrays, so a thread pool over contiguous chunks uses every core
without copying data to other processes.  Every chunked function gives the
same result, bit for bit, for any number of threads: each item's arithmetic
does not depend on the chunk it falls in.

The number of threads is the CPU affinity of the process (``os.sched_getaffinity``),
capped by the environment variable ``REFDEM_NUM_THREADS`` when it is set
(``REFDEM_NUM_THREADS=1`` runs everything in the calling thread).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

__all__ = ["add_halves", "chunk_bounds", "csc_scatter", "for_chunks", "map_parts", "num_threads",
           "release_freed_memory", "row_block_matvec", "sparse_kernel", "transpose_matvec"]


def num_threads() -> int:
    """Threads refdem uses: the usable cores, capped by ``REFDEM_NUM_THREADS`` [-]."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    cap = os.environ.get("REFDEM_NUM_THREADS", "").strip()
    if cap:
        try:
            cores = min(cores, max(1, int(cap)))
        except ValueError:
            pass
    return max(1, cores)


@functools.lru_cache(maxsize=1)
def _malloc_trim() -> Callable[[int], int] | None:
    try:
        import ctypes
        import ctypes.util

        name = ctypes.util.find_library("c")
        return getattr(ctypes.CDLL(name), "malloc_trim", None) if name else None
    except OSError:  # pragma: no cover - no C library to load
        return None


def release_freed_memory() -> bool:
    """Hand the C heap's freed pages back to the system (glibc's ``malloc_trim``); False without it.

    glibc raises its threshold for serving large blocks by ``mmap`` up to
    32 MiB as blocks are freed, so a set-up's freed temporaries of a few MiB
    stay in the heap and count in the process's resident memory: about 0.1
    GiB at 10^6 particles in the exact model's set-up.  Called between the
    set-up's stages; it changes no number, only the resident set.
    """
    trim = _malloc_trim()
    if trim is None:  # pragma: no cover - not glibc
        return False
    trim(0)
    return True


@functools.lru_cache(maxsize=4)
def _pool(threads: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=threads, thread_name_prefix="refdem")


def chunk_bounds(n: int, chunk: int, *, start: int = 0) -> list[tuple[int, int]]:
    """Contiguous ``(lo, hi)`` ranges of at most ``chunk`` items covering ``range(start, n)``."""
    return [(lo, min(lo + chunk, n)) for lo in range(start, n, chunk)]


def for_chunks(function: Callable[[int, int], None], n: int, chunk: int) -> None:
    """Call ``function(start, stop)`` for every chunk of ``range(n)``, on all threads.

    ``function`` writes its results into preallocated output slices; an
    exception in any chunk is raised here (the first one in chunk order).
    """
    bounds = chunk_bounds(n, chunk)
    threads = min(num_threads(), len(bounds))
    if threads <= 1:
        for start, stop in bounds:
            function(start, stop)
        return
    futures = [_pool(threads).submit(function, start, stop) for start, stop in bounds]
    for future in futures:
        future.result()


def map_parts(function: Callable[[int, int], Any], n: int, *, minimum: int) -> list:
    """``function(start, stop)`` on one contiguous part of ``range(n)`` per thread; the results.

    Below ``minimum`` items (or on one thread) a single call on the whole range.
    The results come in the parts' order; an exception in any part is raised here.
    """
    threads = num_threads()
    if n < minimum or threads <= 1:
        return [function(0, n)]
    bounds = chunk_bounds(n, -(-n // threads))
    futures = [_pool(len(bounds)).submit(function, start, stop) for start, stop in bounds]
    return [future.result() for future in futures]


def sparse_kernel(name: str) -> Callable | None:
    """The compiled sparse kernel ``name`` of scipy (``out += A x`` into a buffer), or None."""
    try:
        from scipy.sparse import _sparsetools
    except ImportError:  # pragma: no cover - a scipy without its private kernels
        return None
    return getattr(_sparsetools, name, None)


_CSC_MATVECS = sparse_kernel("csc_matvecs")


def csc_scatter(rows: int, columns: int, width: int, pointers: np.ndarray, indices: np.ndarray,
                weights: np.ndarray, values: np.ndarray, out: np.ndarray) -> None:
    """``out += C values`` for the CSC matrix ``C`` (rows x columns) and ``values`` (columns x width).

    scipy's compiled kernel, one thread, the columns in order (no temporary).
    """
    if _CSC_MATVECS is None:  # pragma: no cover - a scipy without its private kernels
        import scipy.sparse as sp
        out += sp.csc_matrix((weights, indices, pointers), shape=(rows, columns)) @ values
        return
    _CSC_MATVECS(rows, columns, width, pointers, indices, weights, values.ravel(), out.ravel())


def _row_cuts(indptr, parts: int) -> list[tuple[int, int]]:
    """``parts`` contiguous row ranges holding about the same number of stored entries."""
    import numpy as np

    rows = indptr.size - 1
    targets = np.linspace(0, int(indptr[-1]), parts + 1)[1:-1]
    cuts = [0, *np.searchsorted(indptr, targets).tolist(), rows]
    return [(lo, hi) for lo, hi in zip(cuts[:-1], cuts[1:], strict=True) if hi > lo]


def _run(calls: list[Callable[[], None]], threads: int) -> None:
    """Run the calls, on ``threads`` threads when more than one (the first exception raised)."""
    if threads <= 1 or len(calls) <= 1:
        for call in calls:
            call()
        return
    pool = _pool(threads)
    futures = [pool.submit(call) for call in calls]
    for future in futures:
        future.result()


def add_halves(function: Callable[[int, int, Any], None], n: int, out, *, minimum: int,
               threads: int | None = None) -> None:
    """``function(lo, hi, target)`` adds items ``lo:hi`` into ``target``: all ``n`` into ``out``.

    Below ``minimum`` items one call adds them all.  From ``minimum`` on, the
    first half of ``range(n)`` goes into ``out`` itself and the second into a
    zeroed buffer like ``out`` that is added to it afterwards, on two threads
    when there are two.  The halves do not depend on the number of threads,
    so neither does the result, bit for bit (the scatters of
    :func:`transpose_matvec` in general form).
    """
    threads = num_threads() if threads is None else threads
    if n < max(2, minimum):
        function(0, n, out)
        return
    middle = n // 2
    spare = np.zeros_like(out)
    _run([lambda: function(0, middle, out), lambda: function(middle, n, spare)], threads)
    out += spare


def row_block_matvec(matrix, threads: int | None = None, *, minimum: int = 1 << 18) -> Callable:
    """``matvec(x, out)``: ``out[:] = matrix @ x`` by contiguous row blocks on every thread.

    The blocks split the stored entries evenly and are views of the matrix's
    arrays (no copy is made); each row's sum is the one of
    scipy's product, so the result is the same bit for bit for any number of
    threads.  Below ``minimum`` stored entries, or with one thread, it is one call.

    Parameters
    ----------
    matrix : scipy.sparse.csr_matrix or bsr_matrix
        The operator (a BSR one is split by block rows).
    threads : int, optional
        Number of blocks (default :func:`num_threads`).
    minimum : int, optional
        Fewest stored entries split over threads [-].
    """
    threads = num_threads() if threads is None else threads
    rows, cols = matrix.shape
    # a BSR matrix by block rows (scipy's kernel sums each row's entries in column order,
    # as the CSR one does: the same bits as the CSR matrix of the same entries)
    bsr = matrix.format == "bsr"
    height, width = matrix.blocksize if bsr else (1, 1)
    kernel = sparse_kernel("bsr_matvec" if bsr else "csr_matvec")
    if kernel is None or matrix.indices.dtype != matrix.indptr.dtype:  # pragma: no cover
        def fallback(x, out):
            out[:] = matrix @ x
        return fallback
    blocks = rows // height
    if threads <= 1 or blocks < 2 * threads or matrix.nnz < minimum:
        bounds = [(0, blocks)]
    else:
        bounds = _row_cuts(matrix.indptr, threads)
    data = matrix.data.reshape(-1) if bsr else matrix.data
    parts = [(lo, hi, matrix.indptr[lo:hi + 1]) for lo, hi in bounds]
    dtype = matrix.data.dtype

    def product(x, out):
        if x.dtype != dtype or out.dtype != dtype:
            out[:] = matrix @ x
            return
        calls = []
        for lo, hi, indptr in parts:
            def call(lo=lo, hi=hi, indptr=indptr):
                target = out[height * lo:height * hi]
                target.fill(0)
                if bsr:
                    kernel(hi - lo, cols // width, height, width, indptr, matrix.indices, data,
                           x, target)
                else:
                    kernel(hi - lo, cols, indptr, matrix.indices, data, x, target)
            calls.append(call)
        _run(calls, threads)
    return product


def transpose_matvec(matrix, threads: int | None = None, *, minimum: int = 1 << 18) -> Callable:
    """``matvec(y, out, accumulate=False)``: ``out[:] (+)= matrix.T @ y`` for a CSR matrix.

    The rows of ``matrix`` (the columns of its transpose) are split into two
    halves of equal stored entries; each half scatters its products into a
    buffer of its own (``out`` itself for the first), on its own thread, and
    the second buffer is added to ``out``.  The split does not depend on the
    number of threads, so neither does the result, bit for bit.  No copy of
    the matrix is made.

    Parameters
    ----------
    matrix : scipy.sparse.csr_matrix
        ``(m, n)``; the product is the ``n``-vector ``matrix.T @ y``.
    threads : int, optional
        Threads to use (default :func:`num_threads`).
    minimum : int, optional
        Fewest stored entries for which the halves run on two threads [-].
    """
    threads = num_threads() if threads is None else threads
    rows, cols = matrix.shape
    kernel = sparse_kernel("csc_matvec")
    dtype = matrix.data.dtype
    halves = _row_cuts(matrix.indptr, 2) if rows >= 2 else [(0, rows)]
    # each half's absolute row pointers (views): scipy's kernel reads entries
    # indptr[r]:indptr[r + 1] of the whole indices and data, so nothing is copied
    parts = [(lo, hi, matrix.indptr[lo:hi + 1]) for lo, hi in halves]
    spare = np.zeros(cols, dtype=dtype) if len(parts) > 1 else None
    parallel = threads > 1 and matrix.nnz >= minimum

    def scatter(part, y, target):
        lo, hi, indptr = part
        if kernel is None or y.dtype != dtype or target.dtype != dtype:  # pragma: no cover
            target += matrix[lo:hi].T @ y[lo:hi]
        else:
            kernel(cols, hi - lo, indptr, matrix.indices, matrix.data, y[lo:hi], target)

    def product(y, out, accumulate=False):
        if not accumulate:
            out.fill(0)
        if spare is None:
            if parts:
                scatter(parts[0], y, out)
            return
        spare.fill(0)
        _run([lambda: scatter(parts[0], y, out), lambda: scatter(parts[1], y, spare)],
             threads if parallel else 1)
        out += spare
    return product


@functools.lru_cache(maxsize=1)
def _controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def one_blas_thread():
    """Return a context that pins BLAS to one thread, in ~10 us.

    A fresh ``threadpool_limits`` scans the loaded libraries (~1 ms).  The
    libraries are those loaded at the first call (numpy's and scipy's BLAS);
    the direct solvers, which load CHOLMOD's BLAS later, use ``threadpool_limits``.
    A dot product of 2e4 entries took 8 ms with two OpenBLAS threads on the shared
    2-core machine and 4 us with one.
    """
    return _controller().limit(limits=1, user_api="blas")
