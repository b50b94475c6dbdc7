"""conductivity_tensor(prepared=): the packing's geometry reused, the same numbers, and refused
when it is not this packing's with this neck rule and correction."""

import numpy as np
import pytest

import refdem
from refdem.errors import InputError
from refdem.models.scene import geometry


@pytest.fixture(scope="module")
def packing():
    return refdem.gallery.random_packing(1500, seed=3)


@pytest.mark.parametrize("law", ["hemisphere", "multicontact-exact"])
def test_prepared_geometry_gives_the_same_tensor_and_reuses_it(packing, law):
    fresh = refdem.conductivity_tensor(packing, conductivity=1.0, particle_law=law, rtol=1e-8)
    whole = geometry(packing)
    reused = refdem.conductivity_tensor(packing, conductivity=1.0, particle_law=law, rtol=1e-8,
                                        prepared=whole)
    assert np.array_equal(fresh.tensor, reused.tensor, equal_nan=True)
    again = refdem.conductivity_tensor(packing, conductivity=1.0, particle_law=law, rtol=1e-8,
                                       prepared=whole,
                                       grain_boundary=refdem.GrainBoundary.from_ratio(1e6))
    assert np.all(np.diag(again.tensor) < np.diag(reused.tensor))
    if law == "multicontact-exact":  # the fill share was computed once, on the whole
        assert "fill_return" in whole.__dict__


def test_prepared_must_be_this_packings_geometry(packing):
    other = refdem.gallery.random_packing(1500, seed=4)
    for prepared, words in [
            (geometry(other), "prepared must be the geometry of this packing"),
            (geometry(packing, neck="coble"), "prepared was made with neck='coble', correction=True"
                                              "; this call asks for neck='constant_volume', "
                                              "correction=True"),
            (geometry(packing, correction=False), "correction=False; this call asks"),
            ("geometry", "prepared must be a refdem.models.scene.Geometry, got str")]:
        with pytest.raises(InputError, match=words.replace("(", r"\(").replace(")", r"\)")):
            refdem.conductivity_tensor(packing, conductivity=1.0, prepared=prepared)
