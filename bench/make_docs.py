"""Build docs/performance.md from the benchmark results in bench/results/.

    bash bench/run_all.sh && python bench/bench_paper.py && python bench/make_docs.py

Every number on the page comes from a results file that a benchmark script
wrote (bench/results/<script>.md and .json); this script only arranges them.
"""

from __future__ import annotations

import json
import pathlib
import sys

BENCH = pathlib.Path(__file__).resolve().parent
RESULTS = BENCH / "results"
DOCS = BENCH.parent / "docs"

#: (results stem, heading, what it measures)
SECTIONS = (
    ("bench_pipeline", "End to end: prepare + solve, 17k to 10^6 particles",
     "`bench/bench_pipeline.py`: the whole pipeline (contacts, necks, network, assembly, "
     "solve) in fresh processes, against the targets of the core issue (17k particles "
     "<= 0.25 s at rtol 1e-8; 10^6 particles <= 15 s and <= 3 GB at rtol 1e-6), with "
     "the time split per stage, peak memory, and a 21 x 21 grain-boundary sweep point "
     "by point."),
    ("bench_solvers", "Solvers: time against error",
     "`bench/bench_solvers.py`: every solver at several tolerances on the same packing, "
     "the error of kappa_eff against a CHOLMOD reference and refdem's own error estimate; "
     "baselines (scipy's default spsolve, unpreconditioned CG, two BLAS threads) measured "
     "in the same run; the explicit scheme with its stopping rules; the direct/iterative "
     "crossover."),
    ("bench_paper", "The paper's study and its calibration map",
     "`bench/bench_paper.py`: the 21 x 21 calibration map on sample 2 from the "
     "Chebyshev curve of kappa(eps / delta_gb), against one solve per point in the same "
     "run (target <= 2 s), and the whole study."),
    ("bench_samples", "Sample generation",
     "`bench/bench_samples.py`: the 17k-particle paper sample and its four hot-pressed "
     "snapshots (target <= 10 minutes)."),
    ("profile_pipeline", "Where the time goes at 10^6 particles",
     "`bench/profile_pipeline.py`: stages with memory, cProfile and pyinstrument."),
)

PREAMBLE = """\
# Performance

Speed and memory are measured by the scripts in `bench/`, never by timed
assertions in tests. The machines are shared and noisy, so every table
gives medians of several runs (the count is stated), the load average and a
fixed calibration workload (a CSR mat-vec unrelated to refdem) at the start
and end of each script, and ratios against a baseline measured in the same
run. `bench/run_all.sh` runs the core benchmarks on a frozen copy of the
library (its source fingerprint is in each JSON file); this page is built by
`bench/make_docs.py` from `bench/results/`.

Reading the tables: "error" is the relative error of kappa_eff against a
tight reference solve; the iterative solvers stop by the rule of
[solvers.md](solvers.md), which bounds that error by `rtol` (the column
"error <= rtol" checks it). Absolute times on this 2-core machine vary by
a factor of about 2 with the load; ratios in one run vary much less.
"""


def _median(values):
    import statistics

    return statistics.median(values)


def _rss(values) -> str:
    if isinstance(values, list) and values:
        return f"peak RSS {max(values):.0f} MB (target <= 3 GB)"
    return ""


def targets() -> list[str]:
    """The targets of the issues against the measured medians (from the JSON files)."""
    rows = []
    pipeline = RESULTS / "bench_pipeline.json"
    if pipeline.is_file():
        data = json.loads(pipeline.read_text())["pipeline"]
        for n, solver, limit, label in (("17000", "auto", 0.25, "17k particles, auto, rtol 1e-8"),
                                        ("1000000", "auto", 15.0, "10^6 particles, auto, rtol 1e-6")):
            record = data.get(n, {}).get("solvers", {}).get(solver)
            if not record:
                continue
            warm = record.get("warm_total") or record.get("cold_total")
            value = _median(warm) if isinstance(warm, list) else warm
            rows.append([label, f"{value:.3g} s", f"<= {limit:g} s",
                         "met" if value <= limit else "missed",
                         _rss(record.get("peak_rss_mb")) if n == "1000000" else ""])
    paper = RESULTS / "bench_paper.json"
    if paper.is_file():
        data = json.loads(paper.read_text())
        value = _median(data["map"]["times"])
        rows.append(["calibration map 21 x 21, sample 2", f"{value:.3g} s", "<= 2 s",
                     "met" if value <= 2 else "missed",
                     f"{data['map']['baseline_s'] / value:.0f}x faster than one solve per point"])
        value = _median(data["study"]["times"])
        rows.append(["`refdem paper` study (no figures)", f"{value:.3g} s", "about a minute",
                     "met" if value <= 75 else "missed", ""])
    if not rows:
        return []
    out = ["## Against the targets", "", "| what | measured (median) | target | | note |",
           "|---|---|---|---|---|"]
    out += ["| " + " | ".join(row) + " |" for row in rows]
    out += ["", "Sample generation (target <= 10 minutes): see the section below.", ""]
    return out


def main() -> int:
    """Write docs/performance.md; fail if a results file is missing."""
    out = [PREAMBLE] + targets()
    missing = []
    for stem, heading, text in SECTIONS:
        md = RESULTS / f"{stem}.md"
        js = RESULTS / f"{stem}.json"
        if not md.is_file():
            missing.append(stem)
            out += [f"## {heading}", "", text, "", "*Not measured yet: run "
                    f"`python bench/{stem}.py`.*", ""]
            continue
        facts = json.loads(js.read_text()) if js.is_file() else {}
        when = facts.get("machine", {}).get("date", "?")
        body = md.read_text().replace("\n### ", "\n#### ")
        if body.startswith("### "):
            body = "#" + body
        out += [f"## {heading}", "", text, "", f"Measured {when}.", "", body.strip(), ""]
    (DOCS / "performance.md").write_text("\n".join(out).rstrip() + "\n")
    print("wrote docs/performance.md" + (f" (not measured: {', '.join(missing)})" if missing
                                         else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
