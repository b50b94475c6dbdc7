"""This refdem against an earlier commit, in the same run: end-to-end ratios at 17k and 10^6.

The earlier library is exported with ``git archive`` (default: the merge base
with ``main``) into a temporary folder; fresh processes alternate between the
two source trees, so both see the same machine load.  Each process runs
``refdem.effective_conductivity(packing, solver="auto")`` on
``refdem.gallery.random_packing(n, seed=1)`` (after one warm-up call at 17k)
and reports wall and CPU time (all threads) and kappa_eff.

Usage::

    python bench/bench_baseline.py [--base REF] [--quick] [--name STEM]

Writes ``bench/results/bench_baseline[_quick].json`` (and ``.md``), or ``STEM`` with ``--name``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _common as C  # noqa: N812  (puts the repository root on sys.path)

#: n -> (rtol, fresh processes per tree, timed runs per process)
FULL = {17_000: (1e-8, 3, 10), 1_000_000: (1e-6, 3, 1)}
QUICK = {17_000: (1e-8, 2, 3)}


def worker(argv: list[str]) -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--worker", required=True)
    parser.add_argument("--n", type=int, required=True)
    parser.add_argument("--rtol", type=float, required=True)
    parser.add_argument("--runs", type=int, required=True)
    args = parser.parse_args(argv)
    import refdem

    packing = refdem.gallery.random_packing(args.n, seed=1)
    if args.runs > 1:
        refdem.effective_conductivity(packing, conductivity=C.KAPPA, rtol=args.rtol)
    runs = []
    for _ in range(args.runs):
        start, cpu = time.perf_counter(), time.process_time()
        result = refdem.effective_conductivity(packing, conductivity=C.KAPPA, rtol=args.rtol)
        runs.append({"wall": time.perf_counter() - start, "cpu": time.process_time() - cpu,
                     "value": result.value, "iterations": result.solver.iterations,
                     "solver": result.solver.name})
    C.emit({"runs": runs, "rss_mb": C.peak_rss_mb(), "path": refdem.__file__})


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=None, help="git ref (default: merge base with main)")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--name", default="bench_baseline",
                        help="results file stem in bench/results/ (default bench_baseline)")
    args = parser.parse_args(argv)
    base = args.base or subprocess.run(["git", "merge-base", "HEAD", "main"], cwd=C.ROOT,
                                       capture_output=True, text=True, check=True).stdout.strip()
    base = subprocess.run(["git", "rev-parse", "--short", base], cwd=C.ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()
    report = C.Report(args.name, argv)
    report.data["machine"] = C.machine_info()
    report.data["base"] = base
    report.section("Machine", C.machine_table(report.data["machine"]))
    config = QUICK if args.quick else FULL
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", base, "refdem"], cwd=C.ROOT,
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        trees = {"base": tmp, "this": str(C.LIBRARY)}
        for n, (rtol, processes, runs) in config.items():
            got: dict[str, list] = {"base": [], "this": []}
            for _ in range(processes):
                for label, tree in trees.items():
                    out = C.run_worker(Path(__file__), ["--worker", "x", "--n", str(n), "--rtol",
                                                        str(rtol), "--runs", str(runs)],
                                       timeout=3600,
                                       extra_env={"PYTHONPATH": tree, "REFDEM_PATH": tree})
                    if "runs" not in out:
                        raise RuntimeError(f"worker failed ({label}, n={n}): {out}")
                    got[label].extend(out["runs"])
            med = {k: {m: C.median([r[m] for r in v]) for m in ("wall", "cpu")}
                   for k, v in got.items()}
            diff = max(abs(r["value"] / got["base"][0]["value"] - 1) for r in got["this"])
            report.data[str(n)] = {"rtol": rtol, "runs": got, "median": med}
            print(f"[{time.strftime('%H:%M:%S')}] n={n}: {med}", file=sys.stderr, flush=True)
            rows.append([n, C.fmt_e(rtol, 0), f"{processes} x {runs}",
                         C.fmt_s(med["base"]["wall"]), C.fmt_s(med["this"]["wall"]),
                         f"{med['base']['wall'] / med['this']['wall']:.2f}",
                         C.fmt_s(med["base"]["cpu"]), C.fmt_s(med["this"]["cpu"]),
                         f"{med['base']['cpu'] / med['this']['cpu']:.2f}",
                         f"{got['base'][0]['iterations']} / {got['this'][0]['iterations']}",
                         C.fmt_e(diff)])
    methods = [f"n = {n}: {report.data[str(n)]['runs']['base'][0].get('solver', '?')} / "
               f"{report.data[str(n)]['runs']['this'][0].get('solver', '?')}" for n in config]
    report.section(
        f"This refdem against {base} (same run, alternating fresh processes)",
        C.md_table(["n", "rtol", "processes x runs per tree", "wall, base", "wall, this",
                    "speed-up (wall)", "CPU, base", "CPU, this (all threads)", "CPU ratio",
                    "CG iterations base / this", "|kappa this / kappa base - 1|"], rows),
        f"auto solver ({'; '.join(methods)}); medians; the CPU column of 'this' sums both "
        "threads, so CPU ratio < wall speed-up where the threads pay.")
    report.save(args.quick)


if __name__ == "__main__":
    C.dispatch(main, worker)
