"""Benchmark: generate the paper's 17,000-particle sample and its four hot-pressed snapshots.

Usage::

    python bench/bench_samples.py [--runs N]

Runs :func:`refdem.samples.snapshots.make_paper_snapshots` on the shipped
recipe ``--runs`` times (default 1, about three minutes each), each in this
process, and writes ``bench/results/bench_samples.md``: the wall time split
(loose packing, hot press, Monte Carlo description), medians over the runs,
the machine facts with the load average, the porosities reached, the largest
overlap of the loose packing, and whether the result is identical, bit for
bit, to the shipped snapshots.  Target (issue 3): <= 10 minutes in total.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from _common import RESULTS, fmt_s, load_average, machine_info, machine_table, md_table, median

TARGET_SECONDS = 600.0


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1)
    args = parser.parse_args(argv)

    from refdem.samples.snapshots import make_paper_snapshots, paper_loose, paper_snapshots

    info = machine_info()
    runs, results = [], None
    for k in range(args.runs):
        timings: dict[str, float] = {}
        before = load_average()
        start = time.perf_counter()
        results = make_paper_snapshots(timings=timings)
        timings["total"] = time.perf_counter() - start
        timings["loadavg_before"], timings["loadavg_after"] = before, load_average()
        runs.append(timings)
        print(f"run {k + 1}: " + ", ".join(f"{key} {fmt_s(timings[key])}"
                                           for key in ("loose", "densify", "describe", "total")),
              flush=True)
    loose, snapshots = results
    try:
        shipped = [paper_loose(), *paper_snapshots()]
        same = all(a.centers.tobytes() == b.centers.tobytes() and a.radii.tobytes() == b.radii.tobytes()
                   and a.domain == b.domain for a, b in zip([loose, *snapshots], shipped, strict=True))
        identical = "yes" if same else "NO"
    except FileNotFoundError:
        identical = "(no shipped files)"

    stages = ("loose", "densify", "describe", "total")
    rows = [[k + 1, *(fmt_s(run[key]) for key in stages), run["loadavg_before"], run["loadavg_after"]]
            for k, run in enumerate(runs)]
    label = "median" if len(runs) > 1 else "one run"
    rows.append([label, *(fmt_s(median([run[key] for run in runs])) for key in stages), "", ""])
    total = median([run["total"] for run in runs])
    verdict = "met" if total <= TARGET_SECONDS else "MISSED"
    timing = md_table(["run", "loose packing", "hot press (4 snapshots)", "describe (Monte Carlo)",
                       "total", "load avg before", "load avg after"], rows)
    facts = [
        ("particles", loose.n),
        ("diameters [um]", f"{2e6 * loose.radii.min():.3f} - {2e6 * loose.radii.max():.3f} "
                           f"(max/min {loose.radii.max() / loose.radii.min():.2f})"),
        ("loose relative density", f"{loose.metadata['relative_density']:.4f}"),
        ("loose max overlap h / r_min", f"{loose.metadata['max_overlap']:.2e}"),
        ("loose relaxation steps", loose.metadata["relax_steps"]),
        ("identical to the shipped snapshots (bit for bit)", identical),
    ]
    porosity_rows = [[s.metadata["porosity_target"], f"{s.metadata['porosity']:.6f}",
                      f"{s.metadata['porosity_union']:.4f} +- {s.metadata['porosity_union_error']:.4f}",
                      s.metadata["step"], s.metadata["cg_iterations"]] for s in snapshots]
    text = "\n".join([
        "# Benchmark: the paper's sample and its four hot-pressed snapshots",
        "",
        f"`python bench/bench_samples.py --runs {args.runs}`; the recipe is "
        "`refdem.samples.snapshots.PAPER_RECIPE` (hot press mode, one BLAS thread).",
        "",
        "### Machine",
        "",
        machine_table(info),
        "",
        "### Wall time",
        "",
        timing,
        "",
        f"Target: <= {TARGET_SECONDS:.0f} s in total: **{verdict}** ({label}: {fmt_s(total)}). "
        + ("One run only (a run takes minutes on a machine shared with another engineer); "
           if len(runs) == 1 else f"Medians over {len(runs)} runs in one process; ")
        + "the machine has 2 cores and the load average shows what else was running.",
        "",
        "### The sample",
        "",
        md_table(["fact", "value"], facts),
        "",
        md_table(["target porosity", "porosity (sum of spheres)", "porosity (union, Monte Carlo)",
                  "DEM step", "CG iterations (cumulative)"], porosity_rows),
        "",
    ])
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / "bench_samples.md"
    path.write_text(text)
    print(text)
    print(f"wrote {os.path.relpath(path)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
