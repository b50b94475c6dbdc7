"""End to end from 10^5 to 10^7 particles: time, memory and the cost exponent in N (issue 11).

One fresh process per size runs ``refdem.effective_conductivity(packing,
solver="auto", rtol=1e-6)`` on ``refdem.gallery.random_packing(n, seed=1)``
and reports the stage times, the CG iterations, the process CPU time and
the peak RSS (VmHWM).  The exponent ``b`` of ``t ~ N^b`` is the slope of
log t against log N between neighbouring sizes and over the whole range.
Targets: 10^7 within 2 minutes and 16 GB; ``b <= 1.1`` between 10^5 and 10^7.

Usage::

    python bench/bench_scale.py                 # 1e5, 3e5, 1e6, 3e6, 1e7 (the last ~10 GB)
    python bench/bench_scale.py --quick         # 2e4, 6e4, 2e5
    python bench/bench_scale.py --sizes 100000 1000000

Writes ``bench/results/bench_scale[_quick].json`` (and ``.md``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import _common as C  # noqa: N812  (puts the repository root on sys.path)

STAGES = ("contacts", "necks", "network", "assembly", "solve")
SEED = 1
FULL = (100_000, 300_000, 1_000_000, 3_000_000, 10_000_000)
QUICK = (20_000, 60_000, 200_000)


def worker(argv: list[str]) -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--worker", required=True)
    parser.add_argument("--n", type=int, required=True)
    args = parser.parse_args(argv)
    import refdem

    start = time.perf_counter()
    packing = refdem.gallery.random_packing(args.n, seed=SEED)
    generation = time.perf_counter() - start
    rss_packing = C.peak_rss_mb()
    start, cpu = time.perf_counter(), time.process_time()
    result = refdem.effective_conductivity(packing, conductivity=C.KAPPA, solver="auto",
                                           rtol=1e-6)
    total, cpu = time.perf_counter() - start, time.process_time() - cpu
    C.emit({"n": packing.n, "total": total, "cpu": cpu, "generation": generation,
            "seconds": dict(result.seconds), "solver": result.solver.name,
            "iterations": result.solver.iterations, "value": result.value,
            "contacts": len(result.scene.contacts), "rss_packing_mb": rss_packing,
            "rss_peak_mb": C.peak_rss_mb(), "loadavg": C.load_average()})


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--sizes", type=int, nargs="*")
    args = parser.parse_args(argv)
    sizes = tuple(args.sizes) if args.sizes else (QUICK if args.quick else FULL)
    report = C.Report("bench_scale", argv)
    report.data["machine"] = C.machine_info()
    report.section("Machine", C.machine_table(report.data["machine"]))
    runs = []
    for n in sizes:
        out = C.run_worker(Path(__file__), ["--worker", "run", "--n", str(n)], timeout=3600)
        if "total" not in out:
            raise RuntimeError(f"worker failed at n={n}: {out}")
        print(f"[{time.strftime('%H:%M:%S')}] n={n}: {out['total']:.2f} s, "
              f"{out['rss_peak_mb']:.0f} MB", file=sys.stderr, flush=True)
        runs.append(out)
    report.data["runs"] = runs
    rows = []
    for k, out in enumerate(runs):
        slope = "-"
        if k:
            prev = runs[k - 1]
            slope = f"{math.log(out['total'] / prev['total']) / math.log(out['n'] / prev['n']):.2f}"
        sec = out["seconds"]
        rows.append([out["n"], out["contacts"], *[C.fmt_s(sec.get(s, 0.0)) for s in STAGES],
                     C.fmt_s(out["total"]), C.fmt_s(out["cpu"]), out["iterations"],
                     f"{out['rss_peak_mb']:.0f}", f"{1e6 * out['total'] / out['n']:.2f}", slope,
                     out["loadavg"]])
    first, last = runs[0], runs[-1]
    overall = math.log(last["total"] / first["total"]) / math.log(last["n"] / first["n"])
    report.data["exponent"] = overall
    report.section(
        "End to end against N (auto, rtol 1e-6, one fresh process per size)",
        C.md_table(["n", "contacts (count)", *STAGES, "total", "CPU (all threads)", "CG iterations",
                    "peak RSS [MB]", "us per particle", "exponent vs previous row",
                    "load average at end"], rows),
        f"Cost exponent b of t ~ N^b from {first['n']} to {last['n']}: {overall:.2f} "
        "(issue 11: <= 1.1). One run per size; packing generation excluded "
        "(refdem.gallery.random_packing). Solver used by auto: "
        f"{', '.join(sorted({out['solver'] for out in runs}))} (Jacobi-CG iterations grow "
        "like the packing's height, ~N^(1/3); aggregation-CG's much more slowly).")
    report.save(args.quick)


if __name__ == "__main__":
    C.dispatch(main, worker)
