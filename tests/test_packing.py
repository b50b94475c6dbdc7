"""Packing, domains and porosity helpers against closed forms."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import refdem


def test_sum_of_spheres_porosity_closed_form():
    radii = np.array([1.0, 2.0, 0.5])
    box = refdem.Box([-10, -10, -10], [10, 10, 10])
    packing = refdem.Packing(np.zeros((3, 3)) + [[0, 0, 0], [5, 0, 0], [0, 5, 0]], radii, box)
    assert_allclose(packing.porosity(), 1 - 4 / 3 * np.pi * np.sum(radii**3) / 8000, rtol=1e-15)


def test_union_porosity_monte_carlo_against_lens_formula():
    # Two overlapping unit spheres in a box: union volume = 2 (4/3 pi) - lens,
    # lens of two equal spheres at distance d: pi (4 + d)(2 - d)^2 / 12.
    d = 1.2
    box = refdem.Box([-1.5, -1.5, -1.5], [1.5 + d, 1.5, 1.5])
    packing = refdem.Packing([[0, 0, 0], [d, 0, 0]], [1.0, 1.0], box)
    union = 2 * 4 / 3 * np.pi - np.pi * (4 + d) * (2 - d) ** 2 / 12
    exact = 1 - union / box.volume
    estimate, error = packing.union_porosity(samples=200_000, seed=1)
    # Binomial standard error; 5 sigma keeps the seeded test honest and stable.
    assert abs(estimate - exact) < 5 * error
    assert error < 2e-3
    assert packing.porosity() < exact  # sum-of-spheres counts the lens twice


def test_cylinder_geometry():
    cylinder = refdem.Cylinder(2.0, -1.0, 3.0, center=(1.0, 0.0))
    assert_allclose(cylinder.volume, np.pi * 4 * 4, rtol=1e-15)
    assert_allclose(cylinder.cross_section(2), np.pi * 4, rtol=1e-15)
    inside = cylinder.contains(np.array([[1, 0, 0], [3.1, 0, 0], [1, 0, 3.5]]))
    np.testing.assert_array_equal(inside, [True, False, False])


def test_box_cross_sections():
    box = refdem.Box([0, 0, 0], [1, 2, 3])
    assert [box.cross_section(axis) for axis in range(3)] == [6, 3, 2]
    assert box.bounds(1) == (0, 2)


def test_no_domain_uses_extent():
    packing = refdem.Packing([[0, 0, 0], [0, 0, 3]], [1.0, 0.5])
    assert packing.bounds(2) == (-1.0, 3.5)
    assert_allclose(packing.cross_section(2), 4.0)


def test_scaled_scales_everything():
    packing = refdem.Packing([[0, 0, 1]], [1.0], refdem.Cylinder(2, 0, 2))
    big = packing.scaled(3.0)
    assert big.domain.radius == 6 and big.domain.z_max == 6
    assert big.radii[0] == 3 and big.centers[0, 2] == 3
    with pytest.raises(refdem.errors.InputError):
        packing.scaled(-1)


def test_arrays_are_read_only_copies():
    centers = np.zeros((1, 3))
    packing = refdem.Packing(centers, [1.0])
    centers[0, 0] = 5
    assert packing.centers[0, 0] == 0
    assert not packing.centers.flags.writeable


def test_metadata_is_read_only():
    packing = refdem.Packing([[0, 0, 0]], [1.0], metadata={"seed": 1})
    with pytest.raises(TypeError):
        packing.metadata["seed"] = 2
