"""Run the paper's study on both bundled sample sets and build docs/paper.md from them.

    python scripts/make_paper_docs.py

Writes docs/paper/ (the folder of ``refdem paper``: figures, summary.json,
summary.md), docs/paper_mass_conserving/ (``refdem paper --samples
mass-conserving``) and docs/paper.md (the narrative below, the reproduction
run's summary and figures, and the comparison of the two sample sets).
tests/test_paper.py and tests/test_paper_mass_conserving.py check that the
two summary.json files still match what the code computes, so the page cannot
silently go stale.
"""

from __future__ import annotations

import pathlib
import shutil
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
#: Written by scripts/seed_scatter.py (kept outside docs/paper/, which this script replaces).
SCATTER = ROOT / "docs" / "seed_scatter.json"

PREAMBLE = """\
# The paper, reproduced

`refdem paper` runs the study of Nisar et al. (2024), section 4, on the four
bundled hot-pressed snapshots (docs/samples.md): kappa_eff without grain
boundary (their Fig. 8), the calibration of the grain-boundary layer on
sample 2 (Fig. 9), the validation on samples 1, 3 and 4 (Fig. 10), the neck
statistics (Fig. 6) and the explicit scheme's run (Fig. 7), plus ablations.
Everything below was written by one run of `scripts/make_paper_docs.py`
(which calls the same code as `refdem paper --out docs/paper`);
[examples/paper_study.py](examples/paper_study.py) walks through the same
steps with the API.

How to read it:

- **One parameter, not two.** The grain-boundary conductance of Eq. 26,
  `K_c = eps kappa pi a^2 / delta_gb`, depends on `eps / delta_gb` only. The
  calibration fits that ratio (Brent's method on sample 2, to the measured
  kappa); the paper's map (Fig. 9) therefore has straight iso-lines through
  the origin, and its chosen pair (eps = 0.16, delta_gb = 0.23 um) is one
  point of a line. `eps` is reported at the paper's delta_gb.
- **The map** is evaluated from a Chebyshev interpolant of kappa(eps /
  delta_gb) built from exact solves and checked between its nodes, not by
  441 separate solves (docs/performance.md compares the two).
- **Errors** are `(kappa_model - kappa_experiment) / kappa_experiment`.
  The paper does not publish the measurement scatter, so the calibration's
  uncertainty is given as a sensitivity: how far the ratio moves per 1 % of
  error in the measured kappa.
- **Three models.** The paper's model (one 1.08 half-particle per
  neck, Eq. 19) and refdem's two multicontact models (each particle's necks
  share one body: refdem.models.star eliminates the body by its mean-field
  response, a star network; refdem.multicontact_exact keeps every body's
  field as an unknown), each calibrated on sample 2 on its own.
  docs/continuum.md compares them with the continuum of the same solid: the
  paper's network over-counts the solid's conduction by 15-60 % on these
  packings, so its calibrated grain boundary absorbs that excess as well;
  the multicontact models are within a few per cent of the continuum on the
  union of the spheres (the exact one within 3 % on every random packing)
  but over it on the constant-volume fills, and on the study's
  constant-volume necks both exceed the Hashin-Shtrikman bound of some
  samples (section "Plausibility", which gives the ranges): they are not a
  fix for those necks.  The section "The paper's model and the multicontact
  models" says what the grain boundary still has to explain once the
  network is closer to the solid.
- **Samples.** The paper's samples come from a thermo-mechanical sintering
  DEM that is not published in reproducible form; refdem's come from its
  own generator (docs/samples.md), so their necks differ from the paper's.
  That is the main reason why the numbers below differ from the paper's;
  the sections "Plausibility" and "Why the validation is off" give the
  evidence from this run.
"""


def scatter_section(target: pathlib.Path, study) -> str:
    """The seed-scatter table of scripts/seed_scatter.py, if it was run for this calibration."""
    import json

    path = SCATTER
    if not path.is_file():
        return ("## Sample-to-sample scatter\n\nNot measured for this calibration: run "
                "`python scripts/seed_scatter.py`.\n\n")
    data = json.loads(path.read_text())
    shutil.copyfile(path, target / path.name)
    ratio = study.calibration.eps_over_delta
    if abs(data["ratio"] / ratio - 1) > 1e-9:
        return ("## Sample-to-sample scatter\n\nThe stored scatter run used another calibration "
                f"({data['ratio']:.6g} 1/m, now {ratio:.6g} 1/m): rerun "
                "`python scripts/seed_scatter.py`.\n\n")
    lines = ["## Sample-to-sample scatter", "",
             f"The paper's recipe regenerated with seeds {', '.join(data['seeds'])} (the first is "
             f"the shipped sample) by `scripts/seed_scatter.py` ({data['written']}); kappa_eff "
             f"without grain boundary and with the calibrated eps / delta_gb = {ratio:.5g} 1/m; "
             "mean and sample standard deviation over the seeds.", "",
             "| sample | porosity | kappa no gb: mean [S/m] | spread | kappa with gb: mean [S/m] "
             "| spread |", "|---|---|---|---|---|---|"]
    first = next(iter(data["runs"].values()))["rows"]
    for stat, row in zip(data["per_sample"], first, strict=True):
        lines.append(f"| {stat['sample']} | {row['porosity']:.3f} | {stat['kappa_no_gb_mean']:.4g} | "
                     f"{stat['kappa_no_gb_rel_std']:.2%} | {stat['kappa_gb_mean']:.4g} | "
                     f"{stat['kappa_gb_rel_std']:.2%} |")
    return "\n".join(lines) + "\n\n"


MASS_CONSERVING = """\
## The two sample kinds

`refdem paper --samples mass-conserving` runs the same study on the
mass-conserving snapshots (docs/samples.md, "Mass-conserving samples"):
Table 1's route (5 MPa for samples 1-2, 30 MPa for 3-4), every radius then
grown by one layer until the union of the spheres has the Table 1 porosity.
Their solid is the union, so the study solves them with the geometric neck
and no correction (nothing counted twice), and it compares the interior
estimator with Table 1: the four-point probe that measured Table 1 is an
interior measurement, free of the current electrodes' contact layers, and
the interior estimator (the potential's slope over the central half of the
height) is the network's counterpart. The reproduction run above keeps the
paper's definitions (sum-of-spheres porosity, constant-volume neck with the
correction, Eq. 28 electrode to electrode). The whole mass-conserving run is
in [paper_mass_conserving/summary.md](paper_mass_conserving/summary.md)
(numbers in its summary.json); the tables below are written from the two
summary.json files.
"""


def _fmt(values, spec):
    return ", ".join(format(v, spec) for v in values)


def comparison_section(reproduction: dict, grown: dict) -> str:
    """The two runs side by side: solids, models, errors, the measurement, the needs, the laws."""
    from refdem.io.tables import markdown_table

    out = [MASS_CONSERVING, "Porosity of the solid each model represents (Monte Carlo, the bounds "
           "use it) and the estimator compared with Table 1:", ""]
    rows = []
    for name, data in (("reproduction", reproduction), ("mass-conserving", grown)):
        rows.append([name, f"{data['neck']}, correction {data['correction']}",
                     data["compared_with_table1"]["estimator"],
                     _fmt([s["porosity"] for s in data["samples"]], ".3f"),
                     _fmt([s["porosity_solid"] for s in data["samples"]], ".3f")])
    out += [markdown_table(["samples", "neck", "compared", "porosity (samples' own, 1-4)",
                            "porosity of the modelled solid (1-4)"], rows), ""]
    out += ["Each model calibrated on sample 2 (Eq. 26, one eps / delta_gb) and validated on 1, "
            "3 and 4; kappa without grain boundary over the measured kappa is what the layer "
            "has to explain:", ""]
    rows = []
    for name, data in (("reproduction", reproduction), ("mass-conserving", grown)):
        for m in data["models"]:
            ratio = "-" if m["calibration"] is None else \
                f"{m['calibration']['eps_over_delta']:.4g}"
            errors = "-" if m["calibration"] is None else _fmt(
                [s["rel_error"] for s in m["samples"]], "+.1%")
            worst = "-" if m["max_validation_error"] is None else \
                f"{m['max_validation_error']:.1%}"
            rows.append([name, m["particle_law"],
                         _fmt([s["kappa_no_gb"] / e["kappa_experiment"]
                               for s, e in zip(m["samples"], data["samples"], strict=True)],
                              ".3f"), ratio, errors, worst])
    out += [markdown_table(["samples", "model", "kappa no gb / experiment (1-4)",
                            "eps/delta_gb [1/m]", "errors with gb (1-4)",
                            "largest validation error"], rows), ""]
    out += ["Interior against electrode value without grain boundary (value_interior / value, "
            "samples 1-4), and the anisotropy zz/xx of the inscribed box by the interior "
            "estimator, without and with the calibrated layer:", ""]
    rows = []
    for name, data in (("reproduction", reproduction), ("mass-conserving", grown)):
        for m in data["models"]:
            tensors = m.get("tensors") or []
            plain = [t["anisotropy_interior"] for t in tensors if t["eps_over_delta"] is None]
            layered = [t["anisotropy_interior"] for t in tensors
                       if t["eps_over_delta"] is not None]
            rows.append([name, m["particle_law"],
                         _fmt([s["kappa_interior_no_gb"] / s["kappa_electrodes_no_gb"]
                               for s in m["samples"]], ".3f"),
                         _fmt(plain, ".3f") or "-", _fmt(layered, ".3f") or "-"])
    out += [markdown_table(["samples", "model", "interior / electrodes (1-4)",
                            "zz/xx no gb (1-4)", "zz/xx with gb (1-4)"], rows), ""]
    out += ["What each sample needs to meet Table 1 alone: the share of its resistance the "
            "layer must carry (compared estimator) and its own eps / delta_gb over sample 2's:",
            ""]
    rows = []
    for name, data in (("reproduction", reproduction), ("mass-conserving", grown)):
        for m in data["models"]:
            needs = m.get("needs") or []
            two = next((n["eps_over_delta"] for n in needs if n["sample"] == 2), None)
            rows.append([name, m["particle_law"], _fmt([n["share"] for n in needs], ".1%"),
                         ", ".join("-" if n["eps_over_delta"] is None or not two else
                                   f"{n['eps_over_delta'] / two:.2f}" for n in needs)])
    out += [markdown_table(["samples", "model", "share (1-4)", "ratio / sample 2's (1-4)"],
                           rows), ""]
    out += ["Other grain-boundary laws with one fitted parameter (refdem.study.laws: the "
            "layer's eps / delta_gb varies between samples with Table 1's porosity by the law's "
            "physics), calibrated on sample 2 and validated on 1, 3 and 4:", ""]
    rows = []
    for name, data in (("reproduction", reproduction), ("mass-conserving", grown)):
        for m in data["models"]:
            for g in m.get("grain_boundary_laws") or []:
                rows.append([name, m["particle_law"], g["name"],
                             f"{g['parameter']:.3g} ({g['parameter_name'].split(' = ')[0]})",
                             _fmt(g["rel_error"], "+.1%"), f"{g['max_validation_error']:.1%}"])
    out += [markdown_table(["samples", "model", "law", "fitted parameter", "errors (1-4)",
                            "largest validation error"], rows), ""]
    out += verdict(grown)
    return "\n".join(out) + "\n"


#: Written by scripts/measurement_axis.py: the exact model compared three ways.
AXIS = ROOT / "docs" / "measurement_axis.json"


def axis_sentence() -> str:
    """The comparison on the cylinder, the inscribed box along z and across (x)."""
    import json

    if not AXIS.is_file():
        return "Not compared on the inscribed box: run `python scripts/measurement_axis.py`. "
    data = json.loads(AXIS.read_text())["measurements"]
    parts = []
    for name, m in data.items():
        laws = m["laws"]
        parts.append(f"{name}: Eq. 26 {laws['eq26']['max_validation_error']:.1%}, maxwell "
                     f"{laws['maxwell']['max_validation_error']:.1%}, constriction "
                     f"{laws['constriction']['max_validation_error']:.1%}")
    box = data["box z"]["laws"]["maxwell"]["rel_error"]
    return ("Recalibrated on sample 2 for each measurement (scripts/measurement_axis.py, "
            "docs/measurement_axis.json), the largest validation errors are " + "; ".join(parts)
            + ". On the inscribed box, which leaves out most of the die's looser wall annulus "
            "(docs/samples.md), the Maxwell scaling misses by "
            + _fmt(box, "+.1%") + " along z: the 5 % holds for the whole cylinder, whose "
            "porosity is Table 1's, not for its denser core, and the wall region of a die "
            "123.6 um wide (26-30 median particle diameters) is a far larger share of the sample "
            "than in a macroscopic SPS sample. ")


def verdict(grown: dict) -> list[str]:
    """What the mass-conserving run supports and what not (the exact model), from its numbers."""
    exact = next(m for m in grown["models"] if m["particle_law"] == "multicontact-exact")
    laws = {g["name"]: g for g in exact["grain_boundary_laws"]}
    maxwell, spots = laws["maxwell"], laws["constriction"]
    needs = exact["needs"]
    two = needs[1]["eps_over_delta"]
    plain = [t for t in exact["tensors"] if t["eps_over_delta"] is None]
    layered = [t for t in exact["tensors"] if t["eps_over_delta"] is not None]
    best = min(exact["grain_boundary_laws"], key=lambda g: g["max_validation_error"])
    baseline = grown["ablations"][0]
    electrodes = next(a for a in grown["ablations"] if a["name"].startswith("compared electrode"))
    met = best["max_validation_error"] <= 0.05
    return [
        "### What the mass-conserving run supports, and what it does not", "",
        f"- **Eq. 26 does not validate.** With the exact model, the interior value and one "
        f"eps / delta_gb the errors are {_fmt([s['rel_error'] for s in exact['samples']], '+.1%')}"
        f" (largest {exact['max_validation_error']:.1%}). To meet Table 1 alone the layer must "
        f"carry {_fmt([n['share'] for n in needs], '.1%')} of each sample's resistance, and the "
        "eps / delta_gb each sample needs is "
        + ", ".join("-" if n["eps_over_delta"] is None else f"{n['eps_over_delta'] / two:.2f}"
                    for n in needs)
        + " x sample 2's: the layer must weaken about as fast as the porosity falls, which a "
        "law that changes only with the neck radius (Eq. 26) cannot do.",
        "- **A one-parameter scaling validates on the study's measurement.** Letting the "
        "layer's strength follow the porosity as the excess resistance of Maxwell pores "
        "does, eps / delta_gb proportional to (1 - p) / p (refdem.study.laws, 'maxwell'), "
        "calibrated on sample 2: "
        f"{_fmt(maxwell['rel_error'], '+.1%')} (largest validation error "
        f"{maxwell['max_validation_error']:.1%}); the constriction law's steeper scaling: "
        f"{_fmt(spots['rel_error'], '+.1%')} ({spots['max_validation_error']:.1%}). "
        + ("The project's goal, Table 1 within 5 % on all four samples with one fitted "
           f"parameter by the exact model compared as measured, is met by '{best['name']}' "
           "for the whole cylinder along its axis (the study's measurement; the next points "
           "say how fragile that is)" if met else "No law tried meets 5 % on all four samples")
        + "; two laws were tried (both are shown), a choice the single fitted parameter does "
        "not count.",
        f"- **Their parameters are not physical.** Read literally, the Maxwell law's fitted "
        f"value is a layer {maxwell['parameter'] * 1e6:.2g} um thick holding the sample's "
        f"porosity (the paper's SEM: grain boundaries 0.15-0.4 um), and the constriction law's "
        f"bonding spots have a radius of {spots['parameter'] * 1e6:.3g} um, larger than the "
        "necks. What the data support is the scaling with porosity, not these pictures of it; "
        "the mechanism (neck porosity, incomplete bonding, or the samples' own geometry) is "
        "not identified by four samples.",
        "- **The measurement matters, and so does the die's wall.** The exact model's "
        "kappa_zz / kappa_xx (inscribed box, interior) is "
        + _fmt([t["anisotropy_interior"] for t in plain], ".3f") + " without and "
        + _fmt([t["anisotropy_interior"] for t in layered], ".3f")
        + " with the layer (samples 1-4); the paper does not state the axis. "
        + axis_sentence(),
        "- **Interior or electrode value.** The exact model's electrode value is "
        + _fmt([s["kappa_electrodes_no_gb"] / s["kappa_interior_no_gb"] - 1
                for s in exact["samples"]], "+.1%")
        + " above its interior one without grain boundary (samples 1-4); for the paper's model "
        "comparing the electrode value instead moves the largest validation error from "
        f"{baseline['max_validation_error']:.1%} to {electrodes['max_validation_error']:.1%} "
        "(the ablation in docs/paper_mass_conserving/summary.md).", ""]


def _run(snapshots, target: pathlib.Path, **options):
    from refdem.study.paper import run_study
    from refdem.study.report import write

    study = run_study(snapshots, progress=lambda text: print(f"  {text}", flush=True), **options)
    with tempfile.TemporaryDirectory() as tmp:
        folder = write(study, pathlib.Path(tmp) / target.name)
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(folder, target)
    return study


def main() -> int:
    """Run both studies, write docs/paper/, docs/paper_mass_conserving/ and docs/paper.md."""
    import json

    sys.path.insert(0, str(ROOT))
    from refdem.cli.paper import SAMPLES
    from refdem.samples.snapshots import paper_snapshots
    from refdem.study.report import FIGURES, markdown, summary

    target = DOCS / "paper"
    study = _run(paper_snapshots(), target)
    options = dict(SAMPLES["mass-conserving"])
    grown_target = DOCS / "paper_mass_conserving"
    grown = _run(paper_snapshots(mass_conserving=options.pop("mass_conserving")), grown_target,
                 **options)
    body = markdown(study, summary(study), title=False, figure_folder="paper/")
    figures = "\n\n".join(f"![{name}](paper/{name})" for name in FIGURES)
    comparison = comparison_section(json.loads((target / "summary.json").read_text()),
                                    json.loads((grown_target / "summary.json").read_text()))
    (DOCS / "paper.md").write_text(PREAMBLE + "\n## This run\n\n" + body.rstrip() + "\n\n"
                                   + scatter_section(target, study) + comparison
                                   + "\n## Figures\n\n" + figures + "\n")
    print(f"wrote docs/paper.md, docs/paper/ and docs/paper_mass_conserving/ "
          f"({study.seconds['total'] + grown.seconds['total']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
