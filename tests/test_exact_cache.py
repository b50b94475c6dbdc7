"""The exact model's geometry-only set-up, cached per geometry: reused, never stale, never held.

:func:`refdem.models.exact.pattern` keeps, per scene geometry, the port-jump
matrix, the electrodes' rows, the multigrid hierarchy and the bodies of each
body stiffness (:class:`refdem.models.exact.Pattern`); only the conductances
are computed per solve.  A cached solve must give the numbers of a solve
that builds everything anew, bit for bit, for any number of threads.
"""

import gc

import numpy as np
import pytest

import refdem
from refdem.models import exact

KAPPA = 9.8e5


@pytest.fixture(scope="module")
def packing():
    return refdem.gallery.random_packing(3000, seed=9)


def _solve(scene, **options):
    options = {"conductivity": KAPPA, "solver": "affine-aggregation", "rtol": 1e-8, **options}
    return scene.effective_conductivity(particle_law="multicontact-exact", **options)


def _same(a, b):
    """Bit-for-bit equal results (value, currents, every state)."""
    assert a.value == b.value and a.current_top == b.current_top and a.power == b.power
    assert a.solver.iterations == b.solver.iterations
    assert np.array_equal(a.states, b.states, equal_nan=True)
    assert np.array_equal(a.contact_currents, b.contact_currents)


def test_a_cached_solve_is_a_fresh_one_bit_for_bit(packing):
    scene = refdem.prepare(packing)
    model = exact.ExactModel()
    exact.clear_cache()
    fresh = _solve(scene)
    found = exact.pattern(scene, model)
    assert exact.pattern(scene, model) is found  # the second solve reuses it
    _same(_solve(scene), fresh)
    # another scene object of the same geometry and electrodes finds the same pattern
    again = scene.geometry.scene(axis=scene.axis)
    assert exact.pattern(again, model) is found
    _same(_solve(again), fresh)
    # a grain boundary changes only the conductances: the same as built anew
    layer = refdem.GrainBoundary.from_ratio(3e5)
    cached = _solve(scene, grain_boundary=layer)
    exact.clear_cache()
    _same(cached, _solve(scene, grain_boundary=layer))


def test_another_axis_or_body_stiffness_gets_its_own(packing):
    scene = refdem.prepare(packing)
    exact.clear_cache()
    along_x = scene.along(0)
    first = exact.pattern(scene, exact.ExactModel())
    assert exact.pattern(along_x, exact.ExactModel()) is not first
    stiff = exact.ExactModel(body_stiffness=2.0)
    cached = stiff.effective_conductivity(scene, conductivity=KAPPA, rtol=1e-8,
                                          solver="affine-aggregation")
    assert exact.pattern(scene, stiff) is first and set(first.bodies) == {1.25, 2.0}
    exact.clear_cache()
    fresh = stiff.effective_conductivity(scene, conductivity=KAPPA, rtol=1e-8,
                                         solver="affine-aggregation")
    _same(cached, fresh)


def test_the_cache_goes_with_its_geometry(packing):
    exact.clear_cache()
    scene = refdem.prepare(packing)
    _solve(scene)
    assert len(exact._CACHE) == 1
    del scene
    gc.collect()
    assert len(exact._CACHE) == 0


def test_the_same_numbers_on_one_thread_and_on_two(packing, monkeypatch):
    # The products split their rows over threads and their scatter in two fixed halves:
    # the sums do not depend on the number of threads.
    scene = refdem.prepare(refdem.gallery.random_packing(40000, seed=2))
    results = []
    for threads in ("1", "2"):
        monkeypatch.setenv("REFDEM_NUM_THREADS", threads)
        exact.clear_cache()
        results.append(_solve(scene, rtol=1e-6))
    assert exact.pattern(scene, exact.ExactModel()).jumps.matrix.nnz >= exact.THREAD_ENTRIES
    _same(*results)
