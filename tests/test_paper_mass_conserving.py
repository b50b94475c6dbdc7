"""Issue 21, items 4-6: the measurement model, what each sample needs, both sample sets.

The study's interior and electrode values, its per-sample needs and its
tensors against independent direct solves of the same snapshots; the
snapshots matched to Table 1 by their sample number; ``refdem paper
--samples mass-conserving`` on the command line.
"""

import dataclasses
import json

import pytest
from numpy.testing import assert_allclose

import refdem
from refdem.cli import main
from refdem.errors import InputError
from refdem.study import paper
from refdem.study import report as paper_report

KAPPA = paper.BULK_CONDUCTIVITY
#: Two solves of the same system by different methods (direct against the study's CG) [-].
SOLVE_RTOL = 1e-7


def stand_ins(n=500, overlaps=(0.1, 0.14, 0.18, 0.22)):
    out = []
    for overlap, row in zip(overlaps, paper.TABLE1, strict=True):
        p = refdem.gallery.random_packing(n, seed=5, shape="cylinder", overlap=overlap)
        out.append(dataclasses.replace(p, metadata=dict(
            p.metadata, porosity=row.porosity, porosity_definition="union",
            route={"sample": row.sample})))
    return out


@pytest.fixture(scope="module")
def interior_study():
    return paper.run_study(stand_ins(), estimator="value_interior", explicit=False,
                           ablations=False)


def test_the_interior_study_compares_the_interior_value(interior_study):
    study = interior_study
    assert study.estimator == "value_interior"
    two = study.samples[1]
    assert_allclose(two.kappa_interior_gb, paper.TABLE1[1].kappa, rtol=1e-8)
    assert two.kappa_gb == two.kappa_interior_gb and two.porosity_definition == "union"
    ratio = study.calibration.eps_over_delta
    for s, packing in zip(study.samples, stand_ins(), strict=True):
        scene = paper.paper_scene(packing)
        a = scene.effective_conductivity(conductivity=KAPPA, solver="direct")
        b = scene.effective_conductivity(conductivity=KAPPA, solver="direct",
                                         grain_boundary=refdem.GrainBoundary.from_ratio(ratio))
        assert_allclose([s.kappa_interior_no_gb, s.kappa_electrodes_no_gb, s.kappa_interior_gb,
                         s.kappa_electrodes_gb], [a.value_interior, a.value, b.value_interior,
                                                  b.value], rtol=SOLVE_RTOL)
        assert_allclose(s.rel_error, b.value_interior / s.kappa_experiment - 1, rtol=0,
                        atol=SOLVE_RTOL)


def test_each_samples_need_meets_its_measurement(interior_study):
    needs = interior_study.models[0].needs
    assert [n.sample for n in needs] == [1, 2, 3, 4]
    for need, s, packing, row in zip(needs, interior_study.samples, stand_ins(), paper.TABLE1,
                                     strict=True):
        assert_allclose(need.share, 1 - row.kappa / s.kappa_interior_no_gb, rtol=1e-9)
        if need.ratio is None:
            assert s.kappa_interior_no_gb <= row.kappa
            continue
        direct = paper.paper_scene(packing).effective_conductivity(
            conductivity=KAPPA, solver="direct",
            grain_boundary=refdem.GrainBoundary.from_ratio(need.ratio))
        assert_allclose(direct.value_interior, row.kappa, rtol=1e-6)
    assert_allclose(needs[1].ratio, interior_study.calibration.eps_over_delta, rtol=1e-8)


def test_the_tensor_rows_are_the_tensor(interior_study):
    rows = interior_study.models[0].tensors
    assert [(t.sample, t.ratio is None) for t in rows] == [(k, True) for k in (1, 2, 3, 4)] + [
        (k, False) for k in (1, 2, 3, 4)]
    packing = stand_ins()[0]
    t = refdem.conductivity_tensor(packing, conductivity=KAPPA, solver="direct")
    row = rows[0]
    assert_allclose([row.zz, row.xx, row.yy, row.zz_box], [t.results[k].value for k in
                                                           ("z", "x", "y", "z_box")],
                    rtol=SOLVE_RTOL)
    assert_allclose(row.xx_interior, t.results["x"].value_interior, rtol=1e-6)
    assert_allclose(row.anisotropy_interior, t.results["z_box"].value_interior / (
        0.5 * (t.results["x"].value_interior + t.results["y"].value_interior)), rtol=1e-6)


def test_snapshots_are_matched_to_table1_by_sample_number():
    shuffled = [stand_ins(200)[k] for k in (2, 0, 3, 1)]
    assert [paper.sample_number(p, k) for k, p in enumerate(shuffled)] == [3, 1, 4, 2]
    ordered = paper._check_snapshots(shuffled)
    assert [p.metadata["route"]["sample"] for p in ordered] == [1, 2, 3, 4]
    twice = shuffled[:3] + [shuffled[0]]
    with pytest.raises(InputError, match="each of"):
        paper.run_study(twice)
    with pytest.raises(InputError, match="estimator"):
        paper.run_study(shuffled, estimator="value_electrodes")


def test_summary_and_report_of_the_interior_study(interior_study):
    data = json.loads(paper_report.dumps(paper_report.summary(interior_study)))
    assert data["compared_with_table1"]["estimator"] == "value_interior"
    assert "four-point probe" in data["compared_with_table1"]["what"]
    assert [m["particle_law"] for m in data["models"]] == ["hemisphere", "multicontact",
                                                           "multicontact-exact"]
    for m in data["models"]:
        assert "max_validation_error" in m
        for s in m["samples"]:
            assert {"kappa_interior_no_gb", "kappa_electrodes_no_gb"} <= set(s)
    for s, solid in zip(data["samples"], interior_study.solids, strict=True):
        assert s["porosity_solid"] == solid.value and s["porosity_definition"] == "union"
    # one printed line per model with a value above a bound, each naming its model once
    lines = paper_report.warning_lines(interior_study)
    detail = paper_report.study_warnings(interior_study)
    assert len(lines) <= len(interior_study.models) <= len(detail) or not detail
    for line in lines:
        assert line.count(" model") == 1 or line.startswith("the paper's model")


def test_cli_paper_mass_conserving_runs_the_study_on_the_grown_samples(tmp_path, capsys,
                                                                       monkeypatch,
                                                                       interior_study):
    seen = {}

    def fake(snapshots, **kwargs):
        seen.update(kwargs, snapshots=snapshots)
        return interior_study

    monkeypatch.setattr(paper, "run_study", fake)
    assert main(["paper", "--out", str(tmp_path / "mc"), "--samples", "mass-conserving"]) == 0
    out, err = capsys.readouterr()
    assert (seen["neck"], seen["correction"], seen["estimator"]) == ("geometric", False,
                                                                     "value_interior")
    grown = refdem.samples.paper_snapshots(mass_conserving=True)
    assert all(a == b for a, b in zip(seen["snapshots"], grown, strict=True))
    printed = [line for line in err.splitlines() if line.startswith("refdem: warning:")]
    assert len(printed) == len(paper_report.warning_lines(interior_study))
    assert "compared with Table 1: the interior estimator" in out
    seen.clear()
    assert main(["paper", "--out", str(tmp_path / "rep")]) == 0
    assert (seen["neck"], seen["correction"], seen["estimator"]) == ("constant_volume", True,
                                                                     "value")


def test_grain_boundary_laws_follow_their_physics(interior_study):
    """Each law's ratios from its own formula (Maxwell's layer, the spots' constriction)."""
    from refdem.study.laws import LAWS

    model = interior_study.models[0]
    porosities = [row.porosity for row in paper.TABLE1]
    lam_c = interior_study.calibration.eps_over_delta
    by_name = {g.name: g for g in model.laws}
    assert set(by_name) == {law.name for law in LAWS[1:]}
    # Maxwell: a layer of thickness delta with the sample's porosity, whose conductivity is
    # the Hashin-Shtrikman (Maxwell) value; its resistance in excess of the bulk it replaces
    maxwell = by_name["maxwell"]
    delta = maxwell.parameter
    layer = [paper.hashin_shtrikman_upper(p, 1.0) for p in porosities]
    assert_allclose(maxwell.ratios, [1 / (delta * (1 / e - 1)) for e in layer], rtol=1e-12)
    # constriction: spots of radius b bond 1 - p of the neck, psi = (1 - sqrt f)^1.5
    spots = by_name["constriction"]
    b = spots.parameter
    f = [1 - p for p in porosities]
    assert_allclose(spots.ratios, [2 * x / (3.141592653589793 * (1 - x**0.5) ** 1.5 * b)
                                   for x in f], rtol=1e-12)
    for g in model.laws:
        assert_allclose(g.ratios[1], lam_c, rtol=1e-12)  # calibrated on sample 2 alone
        direct = paper.paper_scene(stand_ins()[3]).effective_conductivity(
            conductivity=KAPPA, solver="direct",
            grain_boundary=refdem.GrainBoundary.from_ratio(g.ratios[3]))
        assert_allclose(g.kappa[3], direct.value_interior, rtol=SOLVE_RTOL)
        assert_allclose(g.rel_error[3], g.kappa[3] / paper.TABLE1[3].kappa - 1, rtol=1e-12)


def test_docs_paper_mass_conserving_summary_matches_the_code():
    """docs/paper_mass_conserving/ (scripts/make_paper_docs.py) must be what the code computes."""
    import pathlib

    from refdem.cli.paper import SAMPLES
    from refdem.models.bounds import solid_porosity
    from refdem.study.calibration import calibrate, kappa_at_ratio

    docs = pathlib.Path(__file__).parents[1] / "docs" / "paper_mass_conserving" / "summary.json"
    data = json.loads(docs.read_text())
    options = SAMPLES["mass-conserving"]
    assert data["compared_with_table1"]["estimator"] == options["estimator"] == "value_interior"
    assert (data["neck"], data["correction"]) == (options["neck"], options["correction"])
    snapshots = refdem.samples.paper_snapshots(mass_conserving=True)
    scenes = [paper.paper_scene(p, neck="geometric", correction=False) for p in snapshots]
    for entry, packing, scene in zip(data["samples"], snapshots, scenes, strict=True):
        assert entry["porosity"] == packing.metadata["porosity"]
        assert entry["porosity_definition"] == "union"
        assert entry["porosity_solid"] == solid_porosity(scene).value
    stale = "docs/paper_mass_conserving is stale: run python scripts/make_paper_docs.py"
    for documented, (_, law) in zip(data["models"], paper.MODELS, strict=True):
        assert documented["particle_law"] == law.name and "max_validation_error" in documented
        no_gb = [kappa_at_ratio(s, None, particle_law=law) for s in scenes]
        assert_allclose([e.value_interior for e in no_gb],
                        [s["kappa_no_gb"] for s in documented["samples"]], rtol=1e-6,
                        err_msg=stale)
        assert_allclose([e.value for e in no_gb],
                        [s["kappa_electrodes_no_gb"] for s in documented["samples"]], rtol=1e-6,
                        err_msg=stale)
        cal = calibrate(scenes[1], paper.TABLE1[1].kappa, particle_law=law,
                        estimator="value_interior")
        assert_allclose(cal.eps_over_delta, documented["calibration"]["eps_over_delta"],
                        rtol=1e-6, err_msg=stale)
        with_gb = [kappa_at_ratio(s, cal.eps_over_delta, particle_law=law).value_interior
                   for s in scenes]
        assert_allclose(with_gb, [s["kappa_gb"] for s in documented["samples"]], rtol=1e-6,
                        err_msg=stale)
        if law.name != "multicontact-exact":
            continue
        # the laws' validation (docs/paper.md's verdict): ratios from the law's own g(p)
        from refdem.study.laws import LAWS

        for gb_law, entry in zip(LAWS[1:], documented["grain_boundary_laws"], strict=True):
            assert entry["name"] == gb_law.name
            g = [gb_law.g(row.porosity) for row in paper.TABLE1]
            ratios = [cal.eps_over_delta * x / g[1] for x in g]
            kappa = [kappa_at_ratio(s, r, particle_law=law).value_interior
                     for s, r in zip(scenes, ratios, strict=True)]
            assert_allclose(kappa, entry["kappa"], rtol=1e-6, err_msg=stale)
            assert_allclose(entry["rel_error"], [k / row.kappa - 1 for k, row in
                                                 zip(kappa, paper.TABLE1, strict=True)],
                            rtol=0, atol=1e-6)


def test_docs_measurement_axis_matches_the_code():
    """docs/measurement_axis.json (scripts/measurement_axis.py): the box's x values by hand."""
    import pathlib

    from refdem.models.scene import geometry
    from refdem.problems.tensor import inscribed_box
    from refdem.study.calibration import kappa_at_ratio

    data = json.loads((pathlib.Path(__file__).parents[1] / "docs" / "measurement_axis.json")
                      .read_text())
    box_x = data["measurements"]["box x"]
    stale = "docs/measurement_axis.json is stale: run python scripts/measurement_axis.py"
    for k, packing in enumerate(refdem.samples.paper_snapshots(mass_conserving=True)):
        whole = geometry(packing, neck="geometric", correction=False)
        box = inscribed_box(packing.domain)
        inside = box.contains(packing.centers)
        scene = whole.cut(inside, box).scene(axis=0)
        assert scene.packing.n == box_x["n_particles"][k] == int(inside.sum())
        ratio = box_x["laws"]["maxwell"]["eps_over_delta"][k]
        value = kappa_at_ratio(scene, ratio, particle_law="multicontact-exact").value_interior
        assert_allclose(value, box_x["laws"]["maxwell"]["kappa"][k], rtol=1e-6, err_msg=stale)
    # the recomputed sample 2 is the calibration: Table 1's kappa
    assert_allclose(box_x["laws"]["maxwell"]["kappa"][1], paper.TABLE1[1].kappa, rtol=1e-6)
    from refdem.study.laws import LAWS, law_ratios

    porosities = [row.porosity for row in paper.TABLE1]
    for m in data["measurements"].values():
        for gb_law in LAWS:
            assert_allclose(m["laws"][gb_law.name]["eps_over_delta"],
                            law_ratios(gb_law, m["calibrated_eps_over_delta"], porosities, 1),
                            rtol=1e-12)
        for law in m["laws"].values():
            assert_allclose(law["rel_error"], [k / row.kappa - 1 for k, row in
                                               zip(law["kappa"], paper.TABLE1, strict=True)],
                            rtol=1e-12)
            assert_allclose(law["eps_over_delta"][1], m["calibrated_eps_over_delta"], rtol=1e-12)
