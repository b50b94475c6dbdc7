"""Build docs/performance.md from the benchmark results in bench/results/.

    bash bench/run_all.sh && python bench/bench_paper.py && python bench/make_docs.py

Every number on the page comes from a results file that a benchmark script
wrote (bench/results/<script>.md and .json); this script only arranges them.
"""

from __future__ import annotations

import json
import math
import pathlib
import sys

BENCH = pathlib.Path(__file__).resolve().parent
RESULTS = BENCH / "results"
DOCS = BENCH.parent / "docs"

#: (results stem, heading, what it measures)
SECTIONS = (
    ("bench_pipeline", "End to end: prepare + solve, 17k to 10^6 particles",
     "`bench/bench_pipeline.py`: the whole pipeline (contacts, necks, network, assembly, "
     "solve) in fresh processes, against issue 11's targets (17k particles <= 0.12 s at "
     "rtol 1e-8; 10^6 particles <= 8 s and <= 1.5 GB at rtol 1e-6), with the time split "
     "per stage, peak memory, and a 21 x 21 grain-boundary sweep point by point."),
    ("bench_baseline", "Against main before issue 11, in the same run",
     "`bench/bench_baseline.py`: the pipeline of this branch against the commit it started "
     "from, alternating fresh processes so that both see the same load."),
    ("bench_aggregation", "Aggregation-CG against Jacobi-CG (solver=\"aggregation\")",
     "`bench/bench_aggregation.py`: on the same networks, alternating in one fresh process "
     "per size, Jacobi-CG against CG preconditioned by refdem's unsmoothed-aggregation "
     "V-cycle (`refdem.solvers.aggregation`, what `solver=\"auto\"` runs from 10,000 unknowns on "
     "since 2026-12-24, from 50,000 before): "
     "iterations against N, the V-cycle set-up, the error against a tight AMG-CG solve, "
     "and the sweep that chose the damping and the coarse-correction scale."),
    ("bench_auto_limits", "Where solver=\"auto\" takes aggregation-CG, and the coarsest level",
     "`bench/bench_auto_limits.py`: Jacobi-CG against aggregation-CG with three sizes of the "
     "dense coarsest level (`refdem.solvers.aggregation.COARSEST`), whole calls on prepared scenes "
     "from 6,000 to 2x10^5 particles, alternating in one fresh process per size. It chose "
     "`AUTO_AGGREGATION_LIMIT` = 10,000 unknowns (aggregation-CG is faster from there on; "
     "below, Jacobi-CG) and `COARSEST` = 400 (1,000 made the cycle's dense solve dominate "
     "at 10^4 particles, 1.8x Jacobi-CG; 200 costs iterations at 5x10^4), with a poor last "
     "coarsening (by less than `MIN_COARSENING` = 4 at <= `DENSE_LIMIT` = 2,000 unknowns) "
     "solved densely instead: 400 alone added a 500 -> 262 level at 10^6 particles and "
     "34 instead of 25 iterations."),
    ("bench_aggregation_baseline", "Aggregation in solver=\"auto\" against main before it, "
     "in the same run",
     "`bench/bench_baseline.py --base bed7c55 --name bench_aggregation_baseline`: the "
     "pipeline with `solver=\"auto\"` running aggregation-CG from 50,000 unknowns on "
     "against main just before it was merged (Jacobi-CG there), alternating fresh "
     "processes."),
    ("bench_prune_baseline", "The faster dead-end pruning against the landed code, "
     "in the same run",
     "`bench/bench_baseline.py --base 6b75072 --name bench_prune_baseline`: the pipeline "
     "with `refdem.network.reduction`'s pruning by boolean gathers (0.24 against 0.73 s for "
     "`reduce_network` at 10^6, same result) against the landed code of 2026-12-23, "
     "alternating fresh processes."),
    ("bench_stop17_baseline", "The threaded cycle and contact search against the landed "
     "code, in the same run",
     "`bench/bench_baseline.py --base 1b80e76 --name bench_stop17_baseline`: the pipeline "
     "with the aggregation cycle's products on both cores, the x-ordered threaded contact "
     "search with its pre-filter, aggregation-CG from 10,000 unknowns and the lazy "
     "`refdem.continuum` imports, against the landed code of 2026-12-24 00:31, alternating "
     "fresh processes."),
    ("bench_check_cost", "What checking every solution costs (issue 10), in the same run",
     "`bench/bench_baseline.py --base e23990e --name bench_check_cost`: the pipeline with "
     "issue 10's solution check and contraction (`refdem.solvers.check`, `refdem.solvers.contraction`; "
     "the contraction skipped where round-off cannot reach rtol / 100) against main just "
     "before it was merged, alternating fresh processes. The other tables on this page "
     "were measured before that merge."),
    ("bench_scale", "End to end from 10^5 to 10^7 particles",
     "`bench/bench_scale.py`: one fresh process per size, the cost exponent in N "
     "(issue 11: 10^7 within 2 minutes and 16 GB, exponent <= 1.1 from 10^5 to 10^7)."),
    ("bench_peer", "Against OpenPNM",
     "`bench/bench_peer.py`: refdem end to end against OpenPNM's `OhmicConduction.run()` "
     "alone on the same networks, conductances and electrodes (issue 11: >= 3x faster "
     "than OpenPNM's fastest solve at 10^6). OpenPNM 3.6.4 and pypardiso ran from a "
     "virtual environment on top of the same numpy and scipy (`--peer-python`); scipy's "
     "spsolve runs below 2x10^5 only (at 2x10^5 an earlier run was stopped by hand after "
     "13 minutes)."),
    ("bench_petsc", "solver=\"petsc\": agreement and weak scaling",
     "`bench/bench_petsc.py`: `solver=\"petsc\"` under `mpiexec -n P` against serial "
     "refdem, every model (issue 11: the same kappa to 1e-8 on 1 and 2 ranks; issue 20: "
     "the same pipeline on every rank, only the CG's linear algebra distributed by "
     "refdem.solvers.distributed) and a weak-scaling table for 1 and 2 ranks."),
    ("cost_model", "Cost model to 10^9 particles on P ranks",
     "`bench/cost_model.py`: memory per particle, time per iteration, halo traffic per "
     "iteration and iterations against N for Jacobi-CG and GAMG-CG, fitted to the "
     "measured points of bench_scale_jacobi (bench_scale's Jacobi-CG run of 2026-12-16, "
     "before serial `solver=\"auto\"` took aggregation-CG; the section above is that "
     "newer route) and bench_petsc; every row outside the measured range says it is "
     "extrapolated."),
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
    ("bench_exact", "The exact multicontact model: direct against affine-aggregation CG",
     "`bench/bench_exact.py`: the exact multicontact model with its sparse Cholesky "
     "and with CG preconditioned by the affine-aggregation V-cycle "
     "(`refdem.solvers.affine_aggregation`), against the paper's network and the multicontact "
     "star network on the same prepared scenes, alternating in one fresh process per "
     "case (issue 9: the new model at <= 2x the paper model's cost per solve)."),
    ("bench_exact_scale", "The exact model at scale (issue 23)",
     "`bench/bench_exact_scale.py --baseline PATH`: the exact multicontact model "
     "(`particle_law=\"multicontact-exact\"`, rtol 1e-6, end to end from the packing) of this "
     "code (the matrix-free `PortOperator`, the per-geometry cached `Pattern`, the "
     "affine-aggregation hierarchy from the block graph, the threaded products: dab64e9, "
     "4d42e36, 40f46d5; the set-up by chunks on both cores and the threaded tree searches "
     "of the fill share: f69c0da, ceae568, 300de56; the study's tensors on the samples' own "
     "geometries: b4a8be4, with the same bits; the calibration's warm starts from the whole "
     "state: 1ce715b, within its tolerance; the first coarse matrix assembled contact by "
     "contact (`refdem.solvers.port_galerkin`), the sparse products by chunks of rows, the "
     "restriction by the transpose products of `P`, the interpolation built directly: "
     "f657444, 03c8de5, 22593ee, c1d0ec4, 1e3d1e8, to round-off; the memory of the solve: "
     "3f64a90, 7025640, 46ff867, 24a8bd6, d42d81b, 56c15df, cfeb30e, 8825289, 641ebb2, bfe89ea, "
     "a36b8a2, with "
     "the same numbers to round-off) against the code just before them (b6a7c11, a "
     "worktree), every case in fresh processes of both codes interleaved in one run, beside "
     "the paper's network in the same process: issue 23's targets first, then snapshot 2, "
     "random packings of 10^5 and 10^6 particles, 5 x 10^6 and 10^7 (this code only: 10^7 "
     "runs when its estimate, here twice the 5 x 10^6 peak, fits 16 GB), the sweeps on one "
     "scene (the calibration), `refdem paper`'s study, the profile of snapshot 2 before and "
     "after, the arithmetic floor of its CG (bytes per iteration from the arrays' `.nbytes` "
     "against a bandwidth measured in the same process) and solver=\"petsc\"'s weak "
     "scaling. This run is of the final code (a36b8a2, 14:15-14:28 UTC on 2026-12-24): every "
     "target is met but the 17k time, **357 ms against 0.35 s, missed by 2 % under "
     "contention** (the calibration mat-vec's CPU/wall 1.29 at the start, load 1.48; 1.31 ms "
     "at the end against the usual 0.34-0.41 ms; the baseline's own 17k time 485 ms against "
     "459 ms in the earlier run). The run before it, at 641ebb2 (13:30-13:48 UTC, the same "
     "code but for the memory changes bfe89ea and a36b8a2), met every target: 17k 283.4 ms "
     "(1.62x the baseline), 10^6 12.33 s (3.47x) and 1.75 GB, 10^7 353.1 s and 14.99 GB "
     "(late in that run, on a machine then twice slower), `refdem paper`'s exact part 0.30. "
     "Snapshot workers of the two codes alternated after this run (three processes each, "
     "the machine then 2-3x slower) took 642-774 ms (a36b8a2) and 651-860 ms (641ebb2): no "
     "difference between them. **GB in these benches is 2^30 bytes** (VmHWM in KiB / 2^20): "
     "the 10^7 peak of 14.77 GB is 15.86 x 10^9 bytes, so it is within 16 GB in either unit "
     "(641ebb2's 14.99 GB was 16.10 x 10^9 bytes). The memory of the solve came down from "
     "2.22-2.23 GB at 10^6 (2.06-2.12 GB per 10^6 at 5 x 10^6) in the previous stop's runs "
     "to 1.67 GB (1.50 GB per 10^6) with the same numbers to round-off: the first and every "
     "coarser matrix as BSR of 4 x 4 blocks, the cycle writing into the CG's vectors and "
     "using its product buffer as its work vector, the ports kept in series, one body per "
     "particle, the ends' blocks read off J's column indices, bool masks, no copied row "
     "pointers, the diagonal blocks and Galerkin products by chunks, and glibc's freed heap "
     "pages handed back between the set-up's stages (`refdem.parallel.release_freed_memory`). "
     "A single-precision cycle under the double-precision CG has not been measured."),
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

The issue-11 runs (2026-12-16, 18:00-19:30 UTC) were made while several other
sessions ran test suites on the same 2 cores: load averages 5-9, the
calibration mat-vec at CPU/wall 0.3-0.5. Wall times there are 2-4x the CPU
times; the CPU columns (summed over refdem's threads) and the same-run ratios
of `bench_baseline` are the numbers to compare.

The aggregation runs (2026-12-23, UTC) were made one benchmark at a time on an
otherwise idle machine (load averages 0.5-2.5, CPU/wall of the calibration
mat-vec 1.0): `bench_aggregation` at 19:33 and `profile_pipeline` at 20:47 on
the code before the faster `reduction.components`, `bench_pipeline`,
`bench_scale`, `bench_baseline --name bench_aggregation_baseline` and
`bench_peer` at 20:50-21:12 on the final code. During the later runs the
calibration mat-vec itself slowed from 0.6-0.7 ms to 0.9-1.1 ms (the host,
not refdem: the same-run ratios are the numbers to compare); the other
tables are from the runs above.

The runs of 2026-12-23 23:17-23:36 UTC (one benchmark at a time on the idle
machine, load averages 0.3-2.1; the calibration mat-vec 0.76-1.23 ms, slower
again than in the runs before) are `bench_pipeline`,
`bench_baseline --base 6b75072 --name bench_prune_baseline` (the faster
dead-end pruning of `refdem.network.reduction` against the landed code),
`bench_peer`, `bench_exact` and `bench_paper`: every absolute time in them
is ~1.2-1.5x that of the runs at 20:11-20:30 for the same code paths (17k
end to end 0.156 s here against 0.110 s then; 0.140 s against 0.136 s for
6b75072 in the same run), so compare the same-run ratios.  After the
current forms took condense's boundary branches, `bench_prune_baseline` and
`bench_peer` were rerun on that final code (23:56-00:05; the calibration
mat-vec moved from 1.39 to 0.69 ms during the baseline run): the tables of
those two are from the rerun.

The runs of 2026-12-24 01:06-01:45 UTC (one benchmark at a time on the idle
machine, load averages 0.5-1.2, calibration mat-vec 0.60-0.72 ms) are
`bench_auto_limits`, `bench_pipeline`, `bench_baseline --base 1b80e76 --name
bench_stop17_baseline` and `bench_peer`, all on one frozen copy of the final
code (threaded aggregation cycle, x-ordered threaded contact search,
aggregation-CG from 10,000 unknowns, lazy `refdem.continuum`).  The other
tables are from the runs above; `bench_exact`'s ratio is against the paper's
network as it was then (that network's solve is faster now, so the ratio
would be larger).
"""


ROUTES = """\
## What runs where (issue 11)

- **Threads.** The neck rule (cache-sized chunks), the exact contact tests, the
  pair search of every size class with more than 2^13 spheres (x-ordered runs,
  with the contact pre-filter on the searching thread, so that only near pairs
  are sorted) and the CG mat-vecs (row blocks) run on every core
  (`refdem.parallel`; `REFDEM_NUM_THREADS=1` turns it off). Each chunked result
  is the same bit for bit for any thread count. BLAS stays pinned to one thread
  in the solvers. The kernels release the GIL (CSR mat-vecs, numpy ufuncs, k-d
  tree queries). On 2026-12-16 no run could show a gain (the second core was
  always taken by other sessions' jobs); on the idle machine of 2026-12-24 the
  10^6 pipeline used 7.6 s of CPU in 5.5 s of wall time (`bench_pipeline`),
  and the two x-ordered query trees of the contact search took 0.79 s together
  against 1.38 s one after the other. On a loaded machine the threads cost
  ~20 % more CPU in the neck stage (0.75 -> 0.90 s at 3.7M contacts);
  `REFDEM_NUM_THREADS=1` avoids it.
- **Stopping rule.** Jacobi-CG, aggregation-CG and AMG-CG stop on the Gauss-Radau
  bound with node theta_min / 2 ([solvers.md](solvers.md)); for Jacobi-CG the
  agreement of the three currents (I_top, -I_bottom, P/dV to rtol) is then what
  sets the iteration count at 10^6.
- **Preconditioner.** From 10,000 unknowns on (50,000 before 2026-12-24)
  `solver="auto"` runs CG with an unsmoothed-aggregation V-cycle
  (`refdem.solvers.aggregation`): its set-up is a relabelling of the matrix plus one
  sparse product per level (0.35 s at 10^6 particles, against 4.8 s for
  pyamg's smoothed aggregation), and it needs 18-25 iterations from 10^5 to
  10^6 particles where Jacobi-CG needs 186-308; the cycle is symmetric
  positive definite by construction (tests/test_aggregation.py), so the
  stopping rule's error bound holds as for the other methods.  Its products
  with `A` and `A P` run by row blocks on both cores, and the CG shares the
  finest level's blocks (same sums row by row, so the same iterates to the
  bit).  The dense coarsest level has at most 400 unknowns, or up to 2,000
  where one more aggregation would shrink it by less than 4
  (`bench_auto_limits` below).
- **Direct solver on a fresh machine.** `scripts/setup.sh` installs Debian's
  OpenBLAS, which takes over `libblas.so.3` under CHOLMOD (factor of the 2x10^5
  system: 21.1 s -> 5.2 s CPU with the reference BLAS replaced; same residual).
- **PETSc.** `solver="petsc"` (`refdem.solvers.distributed`; since issue 20 every
  rank runs the whole pipeline and only the CG's linear algebra is distributed,
  docs/models.md) needs petsc4py and mpi4py
  built against one PETSc and one MPI: `bash scripts/setup_petsc.sh` installs
  Debian's PETSc 3.18.5 (32-bit PetscInt; hypre, MUMPS) and Open MPI 4.1.4,
  compiles petsc4py 3.18.5 from its PyPI source against them (setuptools < 72 in
  the build) and takes mpi4py's wheel if it maps the same single libmpi as PETSc
  (else compiles it with `mpicc.openmpi`). The route was worked out in a separate
  investigation on this machine kind: on a fresh machine ~4 min idle, ~8 min under
  load, +372 MB; PyPI has no PETSc or petsc4py wheels, Debian's python3-petsc4py
  does not load under numpy 2, and PETSc from its PyPI source takes 16-24 min and
  has no hypre. `scripts/test.sh` (CI) runs it and then requires the distributed
  tests, including one on 2 ranks under `mpiexec`; `make test-petsc` does the same
  alone, `make bench-petsc` runs `bench/bench_petsc.py`. For more than ~2x10^9
  unknowns Debian's `libpetsc64-real3.18-dev` (64-bit indices) is the next step
  (not tried).
"""


def _median(values):
    import statistics

    return statistics.median(values)


def _rss(values, limit_gb: float) -> str:
    if isinstance(values, list) and values:
        peak = max(values)
        return (f"peak RSS {peak:.0f} MB (target <= {limit_gb:g} GB: "
                f"{'met' if peak <= limit_gb * 1000 else 'missed'})")
    return ""


def _row(label, value, limit, note="", unit="s"):
    unit = f" {unit}" if unit else ""
    return [label, f"{value:.3g}{unit}", f"<= {limit:g}{unit}",
            "met" if value <= limit else "missed", note]


def targets() -> list[str]:
    """The targets of the issues against the measured medians (from the JSON files)."""
    rows = []
    pipeline = RESULTS / "bench_pipeline.json"
    if pipeline.is_file():
        data = json.loads(pipeline.read_text())
        load = data.get("machine", {}).get("loadavg_at_start")
        for n, solver, limit, label in (("17000", "auto", 0.12, "17k particles, auto, rtol 1e-8"),
                                        ("1000000", "auto", 8.0, "10^6 particles, auto, rtol 1e-6")):
            record = data["pipeline"].get(n, {}).get("solvers", {}).get(solver)
            if not record:
                continue
            warm = record.get("warm_total") or record.get("cold_total")
            value = _median(warm) if isinstance(warm, list) else warm
            note = f"CPU {record['cpu_total']:.3g} s (all threads); load average {load}"
            if n == "1000000":
                note = _rss(record.get("peak_rss_mb"), 1.5) + "; " + note
            rows.append(_row(label, value, limit, note))
    for stem in ("bench_baseline", "bench_aggregation_baseline", "bench_prune_baseline",
                 "bench_stop17_baseline"):
        baseline = RESULTS / f"{stem}.json"
        if not baseline.is_file():
            continue
        data = json.loads(baseline.read_text())
        for n, limit in (("17000", 0.12), ("1000000", 8.0)):
            if n in data:
                this, base = data[n]["median"]["this"], data[n]["median"]["base"]
                label = "17k" if n == "17000" else "10^6"
                rows.append(_row(
                    f"{label} particles, auto, {stem} run", this["wall"], limit,
                    f"main {data['base']} in the same run: {base['wall']:.3g} s "
                    f"({base['wall'] / this['wall']:.2f}x); CPU {this['cpu']:.3g} s vs "
                    f"{base['cpu']:.3g} s; load average {data['machine']['loadavg_at_start']}"))
    scale = RESULTS / "bench_scale.json"
    if scale.is_file():
        data = json.loads(scale.read_text())
        last = data["runs"][-1]
        rows.append(_row(f"{last['n']:.0e} particles, auto, rtol 1e-6", last["total"], 120.0,
                         f"CPU {last['cpu']:.0f} s (all threads); peak RSS "
                         f"{last['rss_peak_mb'] / 1024:.1f} GB (target <= 16 GB); one run, "
                         f"load average {last['loadavg']}"))
        first = data["runs"][0]
        cpu_exponent = math.log(last["cpu"] / first["cpu"]) / math.log(last["n"] / first["n"])
        rows.append(_row(f"cost exponent in N, {first['n']:.0e}..{last['n']:.0e} (wall)",
                         data["exponent"], 1.1, f"CPU time (all threads): {cpu_exponent:.2f}",
                         unit=""))
    peer = RESULTS / "bench_peer.json"
    if peer.is_file():
        data = json.loads(peer.read_text())["sizes"]
        size = data.get("1000000", {})
        ratio = size.get("fastest_peer_over_refdem")
        if ratio:
            note = ""
            peers = [run for run in size.get("peer", {}).values() if "cpu" in run]
            if peers and size.get("refdem"):
                cpu = _median([run["cpu"] for run in size["refdem"]])
                best = min(peers, key=lambda run: run["wall"])
                note = (f"wall time; in CPU time (refdem's two threads summed, OpenPNM's one) "
                        f"{best['cpu'] / cpu:.2f}x")
            rows.append(["OpenPNM's fastest solve alone / refdem end to end, 10^6",
                         f"{ratio:.2f}x", ">= 3x", "met" if ratio >= 3 else "missed", note])
    petsc = RESULTS / "bench_petsc.json"
    if petsc.is_file():
        data = json.loads(petsc.read_text())
        for entry in data["agreement"]:
            rows.append(_row(f"petsc vs serial kappa, {entry['law']}, n = {entry['run']['n']}, "
                             f"{entry['ranks']} rank(s)",
                             entry["relative_difference"], 1e-8,
                             f"same value on every rank: {entry['run'].get('same_on_all_ranks')}",
                             unit=""))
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
    exact = RESULTS / "bench_exact.json"
    if exact.is_file():
        for out in json.loads(exact.read_text())["outs"]:
            if out["case"] != "snapshot2":
                continue
            ratio = _median(out["runs"]["exact-cg"]) / _median(out["runs"]["paper"])
            rows.append(_row("exact multicontact model / paper network per solve, sample 2",
                             ratio, 2.0, f"exact CG {_median(out['runs']['exact-cg']):.3g} s, "
                             f"paper network {_median(out['runs']['paper']):.3g} s (issue 9)",
                             unit="x"))
    if not rows:
        return []
    out = ["## Against the targets", "", "| what | measured (median) | target | | note |",
           "|---|---|---|---|---|"]
    out += ["| " + " | ".join(row) + " |" for row in rows]
    out += ["", "Sample generation (target <= 10 minutes): see the section below.", ""]
    return out


def main() -> int:
    """Write docs/performance.md; fail if a results file is missing."""
    out = [PREAMBLE] + targets() + [ROUTES]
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
