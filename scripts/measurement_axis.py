"""Along which axis, and on which part: Table 1 compared with the exact model three ways.

    python scripts/measurement_axis.py

The paper does not say along which axis its four-point probe measured. This
script repeats the mass-conserving study's comparison for the exact
multicontact model (geometric neck, no correction, interior estimator) on
three measurements of each mass-conserving snapshot:

- ``cylinder z``: the whole cylinder along its axis (the study's);
- ``box z``: the largest inscribed box (refdem.problems.tensor.inscribed_box,
  cut out of the same material) along z, which leaves out most of the die's
  looser wall annulus;
- ``box x``: the same box across the axis (x).

For each it calibrates Eq. 26 on sample 2 and validates on 1, 3 and 4, and
applies the one-parameter laws of refdem.study.laws from the same
calibration. Writes docs/measurement_axis.json; tests/test_paper_mass_conserving.py
checks its values without grain boundary against independent solves.
"""

from __future__ import annotations

import json
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "measurement_axis.json"


def scenes(packing):
    """The three scenes of one snapshot: cylinder z, inscribed box z, inscribed box x."""
    from refdem.geometry.electrodes import touching
    from refdem.models.scene import geometry
    from refdem.problems.tensor import inscribed_box

    whole = geometry(packing, neck="geometric", correction=False)
    box = inscribed_box(packing.domain)
    part = whole.cut(box.contains(packing.centers), box)
    return {"cylinder z": whole.scene(axis=2, electrodes=touching(packing)),
            "box z": part.scene(axis=2), "box x": part.scene(axis=0)}


def main() -> int:
    """Run the three comparisons and write the JSON."""
    sys.path.insert(0, str(ROOT))
    from refdem import __version__
    from refdem.models import ExactModel
    from refdem.samples import paper_snapshots
    from refdem.study.calibration import calibrate, kappa_at_ratio
    from refdem.study.laws import LAWS, law_ratios
    from refdem.study.paper import TABLE1

    law = ExactModel()
    start = time.perf_counter()
    per_sample = [scenes(p) for p in paper_snapshots(mass_conserving=True)]
    porosities = [row.porosity for row in TABLE1]
    out = {"refdem_version": __version__, "model": law.name, "neck": "geometric",
           "correction": False, "estimator": "value_interior", "measurements": {}}
    for name in ("cylinder z", "box z", "box x"):
        print(f"  {name}", flush=True)
        kinds = [s[name] for s in per_sample]
        no_gb = [kappa_at_ratio(s, None, particle_law=law).value_interior for s in kinds]
        cal = calibrate(kinds[1], TABLE1[1].kappa, particle_law=law, estimator="value_interior")
        laws = {}
        for gb_law in LAWS:
            ratios = law_ratios(gb_law, cal.eps_over_delta, porosities, 1)
            kappa = [kappa_at_ratio(s, r, particle_law=law).value_interior
                     for s, r in zip(kinds, ratios, strict=True)]
            errors = [k / row.kappa - 1 for k, row in zip(kappa, TABLE1, strict=True)]
            laws[gb_law.name] = {"eps_over_delta": ratios, "kappa": kappa, "rel_error": errors,
                                 "max_validation_error": max(abs(e) for k, e in enumerate(errors)
                                                             if k != 1)}
        out["measurements"][name] = {
            "n_particles": [s.packing.n for s in kinds], "kappa_no_gb": no_gb,
            "no_gb_over_experiment": [k / row.kappa for k, row in zip(no_gb, TABLE1, strict=True)],
            "calibrated_eps_over_delta": cal.eps_over_delta, "laws": laws}
    out["seconds"] = time.perf_counter() - start
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    for name, m in out["measurements"].items():
        print(name, ", ".join(f"{g}: {', '.join(f'{e:+.1%}' for e in v['rel_error'])}"
                              for g, v in m["laws"].items()))
    print(f"wrote {OUT} ({out['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
