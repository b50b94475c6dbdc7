"""The network/continuum comparison of docs/continuum.md, pinned on cases cheap to recompute."""

import json
import pathlib

import numpy as np
import project_scripts
import pytest
from numpy.testing import assert_allclose

import refdem
from refdem.models import conductance
from refdem.models import star as multicontact

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "continuum_comparison_results.json"
#: the network side is a direct solve: recomputed values agree to round-off
RECOMPUTE_RTOL = 1e-9


def _script():
    return project_scripts.load("continuum_comparison")


@pytest.fixture(scope="module")
def documented():
    return {row["case"]: row for row in json.loads(RESULTS.read_text())}


def test_documented_networks_are_what_the_code_computes(documented):
    script = _script()
    cases = {c.name: c for c in script.snapshot_cases()[:1]}
    cases.update({net.name: net for _, net in script.lattice_cases() if net.name == "simple_cubic0.6"})
    for name, case in cases.items():
        for model, spec in script.MODELS.items():
            assert_allclose(case.network(spec), documented[name]["networks"][model],
                            rtol=RECOMPUTE_RTOL, err_msg=f"{name}, {model}: rerun the script")
        # with constant-volume fills (the exact model's fill share is a seeded Monte Carlo)
        for model, spec in script.FILL_MODELS.items():
            assert_allclose(case.network(spec), documented[name]["fill_networks"][model],
                            rtol=RECOMPUTE_RTOL, err_msg=f"{name}, {model}: rerun the script")
    spec = script.FILL_MODELS["multicontact exact, constant-volume neck"]
    assert_allclose(cases["snapshot1"].network(spec, correction=True),
                    documented["snapshot1"]["corrected_networks"][
                        "multicontact exact, constant-volume neck"], rtol=RECOMPUTE_RTOL)


def test_the_reference_is_the_first_order_extrapolation_of_the_three_finest_levels():
    script = _script()
    # on a line (v = 1 + 2 h) the extrapolation is exact, the uncertainty the size of the
    # extrapolation; a coarser level off the line is ignored
    value, error, finest = script.reference({0.5: 9.0, 0.4: 1.8, 0.3: 1.6, 0.2: 1.4})
    assert_allclose([value, error, finest], [1.0, 0.4, 1.4], atol=1e-12)
    # off the line: |v0 - v_finest| plus the largest residual of the fit
    h = np.array([0.3, 0.2, 0.1])
    v = np.array([2.0, 1.5, 1.2])
    slope, v0 = np.polyfit(h, v, 1)
    value, error, finest = script.reference(dict(zip(h.tolist(), v.tolist(), strict=True)))
    residual = np.max(np.abs(v - (v0 + slope * h)))
    assert_allclose([value, error, finest], [v0, abs(v0 - 1.2) + residual, 1.2], rtol=1e-12)
    assert residual > 0.01


def test_the_quarter_lattice_column_is_the_whole_column():
    # the mirror planes of the lattices: a quarter column (neighbours across its faces in the
    # packing) gives the whole column's continuum value, with and without the neck fills
    script = _script()
    quarters = {case.name: case for case, _ in script.lattice_cases()}
    for kind, ratio in (("simple_cubic", 0.6), ("bcc", 0.46), ("fcc", 0.37)):
        quarter = quarters[f"{kind}{ratio}"]
        block = getattr(refdem.gallery, kind)((3, 3, 8), spacing=script.SPACING,
                                              radius=ratio * script.SPACING).packing
        whole = refdem.Box([0, 0, 0], [script.SPACING, script.SPACING, 8 * script.SPACING])
        if kind == "simple_cubic":   # its column: the cell around the centre (s/2, s/2)
            full = refdem.Packing(block.centers - [script.SPACING, script.SPACING, 0], block.radii,
                                  whole)
        else:                        # the BCC/FCC cells: [0, s]^2 about the corner
            full = refdem.Packing(block.centers - [script.SPACING / 2, script.SPACING / 2, 0],
                                  block.radii, whole)
        for neck in (None, "constant_volume"):
            values = [refdem.continuum.effective_conductivity(
                case.with_domain(box), conductivity=1.0, voxel=script.SPACING / 24, box=box,
                neck=neck, correction=False, window=quarter.window).value
                for case, box in ((quarter.packing, quarter.region), (full, whole))]
            assert_allclose(values[0], values[1], rtol=1e-7, err_msg=f"{kind}{ratio}, {neck}")


def test_multicontact_on_the_simple_cubic_cell_against_3d_fem():
    # 3D P2 scikit-fem of the simple-cubic cell (verification/fem3d.py, docs/continuum.md):
    # kappa/kappa_bulk = 0.4314 +- 0.0007 at r/s = 0.55 and 0.8211 +- 0.0004 at r/s = 0.65.
    # The documented deviation of the multicontact model on simple-cubic lattices is
    # -0.5 to -6 %; the paper's law is 10-14 % low there.
    for ratio, fem in ((0.55, 0.4314), (0.65, 0.8211)):
        lattice = refdem.gallery.simple_cubic((5, 5, 9), radius=ratio * 10e-6)
        scene = refdem.prepare(lattice.packing, neck="geometric", correction=False)
        middle = np.argmin(np.sum((lattice.packing.centers
                                   - lattice.packing.centers.mean(axis=0)) ** 2, axis=1))
        touch = (scene.contacts.pairs == middle).any(axis=1)
        k_mc = scene.network(conductivity=1.0, particle_law="multicontact").conductances[touch]
        k_paper = scene.network(conductivity=1.0).conductances[touch]
        assert np.ptp(k_mc) < 1e-12 * k_mc.max()  # cubic symmetry: all six alike
        mc, paper = k_mc[0] / 10e-6, k_paper[0] / 10e-6
        assert -0.065 < mc / fem - 1 < 0.01
        assert paper / fem - 1 < -0.09
        assert abs(mc / fem - 1) < abs(paper / fem - 1)


def test_multicontact_conductances_are_the_same_through_every_entry_point():
    packing = refdem.gallery.random_packing(400, seed=3, overlap=0.12)
    scene = refdem.prepare(packing, neck="geometric")
    pairs = scene.contacts.pairs
    separations = packing.centers[pairs[:, 1]] - packing.centers[pairs[:, 0]]
    direct = multicontact.branch_conductances(pairs, separations, packing.radii,
                                              scene.necks.neck_radii, conductivity=9.8e5)
    assert_allclose(scene.network(conductivity=9.8e5, particle_law="multicontact").conductances,
                    direct, rtol=1e-14)
    # A grain-boundary layer only adds resistance: kappa falls monotonically with its
    # thickness (single branches may rise: a port with a layer couples less to its body).
    values = [scene.effective_conductivity(conductivity=9.8e5, particle_law="multicontact",
                                           solver="direct").value]
    for thickness in (1e-8, 1e-7, 1e-6, 2.5e-6):  # below the smallest radius, 2.79 um
        layer = conductance.GrainBoundary(thickness=thickness, factor=0.2)
        values.append(scene.effective_conductivity(conductivity=9.8e5, solver="direct",
                                                   particle_law="multicontact",
                                                   grain_boundary=layer).value)
    assert np.all(np.diff(values) < 0)
    # linear in the bulk conductivity, independent of the length unit
    assert_allclose(multicontact.branch_conductances(
        pairs, separations, packing.radii, scene.necks.neck_radii, conductivity=2 * 9.8e5),
        2 * direct, rtol=1e-12)
    s = 1e3
    scaled = multicontact.branch_conductances(pairs, s * separations, s * packing.radii,
                                              s * scene.necks.neck_radii, conductivity=9.8e5)
    assert_allclose(scaled, s * direct, rtol=1e-10)


def test_multicontact_in_the_tensor_and_the_periodic_cell():
    # The tensor shares one network with effective_conductivity; a periodic simple-cubic
    # lattice is the infinite one: every contact alike, kappa = K / s on every axis.
    lattice = refdem.gallery.simple_cubic((3, 3, 4), radius=6e-6)
    tensor = refdem.conductivity_tensor(lattice.packing, conductivity=1.0, neck="geometric",
                                        particle_law="multicontact")
    along_z = refdem.effective_conductivity(lattice.packing, conductivity=1.0, neck="geometric",
                                            particle_law="multicontact")
    assert_allclose(tensor.tensor[2, 2], along_z.value, rtol=1e-9)
    cell = refdem.Packing(lattice.packing.centers, lattice.packing.radii,
                          refdem.Box([0, 0, 0], [30e-6, 30e-6, 40e-6]))
    periodic = refdem.conductivity_tensor(cell, conductivity=1.0, neck="geometric",
                                          particle_law="multicontact", periodic="xyz")
    big = refdem.gallery.simple_cubic((5, 5, 9), radius=6e-6)
    scene = refdem.prepare(big.packing, neck="geometric")
    middle = np.argmin(np.sum((big.packing.centers - big.packing.centers.mean(axis=0)) ** 2, axis=1))
    touch = (scene.contacts.pairs == middle).any(axis=1)
    k = scene.network(conductivity=1.0, particle_law="multicontact").conductances[touch][0]
    assert_allclose(np.diag(periodic.tensor), k / 10e-6, rtol=1e-9)


def test_the_coupled_affine_response_is_the_mean_field_on_a_lattice():
    # scripts/star_approximation.py: on the infinite lattice every body has its neighbours'
    # field, so the coupled response to affine potentials is the mean field's; on a finite
    # lattice the faces' difference reaches the centre, decaying with the distance to them
    star = project_scripts.load("star_approximation")
    deviation = {}
    for cells in (5, 9):
        packing = refdem.gallery.bcc((cells,) * 3, spacing=10e-6, radius=4.6e-6).packing
        scene = refdem.prepare(packing, neck="geometric", correction=False)
        pairs = scene.contacts.pairs
        geo = multicontact.geometry(pairs, packing.centers[pairs[:, 1]]
                                    - packing.centers[pairs[:, 0]], packing.radii,
                                    scene.necks.neck_radii, body_stiffness=1.25)
        ratio = star.coupled_response(geo, packing.centers) / multicontact.conductances(
            geo, conductivity=1.0)
        middle = np.argmin(np.sum((packing.centers - packing.centers.mean(axis=0)) ** 2, axis=1))
        deviation[cells] = np.max(np.abs(ratio[(pairs == middle).any(axis=1)] - 1))
        assert np.max(np.abs(ratio - 1)) > 1e-3  # at the faces the two differ
    assert deviation[9] < 1e-6 < 1e-5 < deviation[5]


def test_the_snapshot_boxes_hold_as_many_spheres_as_the_page_says():
    """docs/continuum.md's count of spheres in the snapshots' central boxes (it said 1260-2520)."""
    import re

    page = (pathlib.Path(__file__).parents[1] / "docs" / "continuum.md").read_text()
    low, high = map(int, re.search(r"40 x 40 x 50 um box \((\d+)-(\d+) spheres", page).groups())
    counts = [case.packing.n for case in _script().snapshot_cases()]
    assert (min(counts), max(counts)) == (low, high)
