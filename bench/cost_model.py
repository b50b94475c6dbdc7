"""A cost model of the distributed pipeline to 10^9 particles on P ranks, fitted to measured points.

Reads ``bench/results/bench_scale_jacobi.json`` (serial Jacobi-CG, 1e5..1e7: the
bench_scale run of 2026-12-16, before ``solver="auto"`` took aggregation-CG from 50,000
unknowns on; ``bench_scale.json`` itself when it holds Jacobi-CG runs) and
``bench/results/bench_petsc.json`` (PETSc on 1 and 2 ranks) and fits

* memory per particle: peak RSS = m0 + m1 N (serial), and per rank for PETSc
  (every rank also holds the whole packing: 32 B per particle, the interface);
* the stages before the solve: t_setup = s1 N / P (contacts, necks, network, assembly);
* Jacobi-CG: iterations k(N) = c N^beta and time per iteration t_it = a N / P;
* AMG-CG (PETSc GAMG): iterations (nearly constant, the measured range) and time per
  iteration including its share of the set-up;
* halo traffic: ghost unknowns read per rank and per mat-vec, g N^(2/3) per slab interface
  (measured on 2 ranks), 8 bytes each, plus ~3 global reductions per iteration.

Network latency and bandwidth between machines cannot be measured on this one machine:
the model takes 5 us per allreduce stage and 5 GB/s per link (stated in the table), and
every row beyond the measured range (N > 1e7 serial, P > 2) is marked extrapolated.

Usage::

    python bench/cost_model.py     # after bench_scale.py and bench_petsc.py

Writes ``bench/results/cost_model.json`` (and ``.md``).
"""

from __future__ import annotations

import json
import math
import sys

import _common as C  # noqa: N812  (puts the repository root on sys.path)
import numpy as np

LATENCY_S = 5e-6
LINK_BYTES_PER_S = 5e9
PACKING_BYTES = 32.0  # centres (3 x 8 B) + radius (8 B) per particle, on every rank
REDUCTIONS_PER_ITERATION = 3
STAGES = ("contacts", "necks", "network", "assembly")


def _fit_power(x, y):
    """(c, beta) of y = c x^beta by least squares in log-log."""
    beta, log_c = np.polyfit(np.log(x), np.log(y), 1)
    return float(np.exp(log_c)), float(beta)


def main(argv: list[str]) -> None:
    source = C.RESULTS / "bench_scale_jacobi.json"
    if not source.is_file():
        source = C.RESULTS / "bench_scale.json"
    scale = json.loads(source.read_text())
    petsc = json.loads((C.RESULTS / "bench_petsc.json").read_text())
    runs = scale["runs"]
    n = np.array([r["n"] for r in runs], dtype=float)
    rss = np.array([r["rss_peak_mb"] for r in runs]) * 2**20
    m1, m0 = np.polyfit(n, rss, 1)
    setup = np.array([sum(r["seconds"].get(s, 0.0) for s in STAGES) for r in runs])
    s1 = float(np.median(setup / n))
    iterations = np.array([r["iterations"] for r in runs], dtype=float)
    jacobi = [r["solver"] == "cg" for r in runs]
    if not any(jacobi):
        raise SystemExit(f"{source.name} holds no Jacobi-CG run (solver 'cg') to fit")
    c_it, beta = _fit_power(n[jacobi], iterations[jacobi])
    per_iteration = np.array([r["seconds"]["solve"] / max(r["iterations"], 1) for r in runs])
    a_it = float(np.median(per_iteration[jacobi] / n[jacobi]))
    weak = petsc["weak"]
    amg_its = [w["run"]["iterations"] for w in weak]
    amg_per_unknown = float(np.median([w["run"]["seconds"]["solve"] / w["run"]["n"] * w["ranks"]
                                       for w in weak]))
    two = [w for w in weak if w["ranks"] == 2 and w["run"].get("ghosts")]
    g = float(np.median([w["run"]["ghosts"] / w["run"]["n"] ** (2 / 3) for w in two])) if two \
        else float("nan")
    petsc_rss = np.array([max(w["run"]["rss_mb"]) for w in weak]) * 2**20
    petsc_local = np.array([w["run"]["n"] / w["ranks"] for w in weak])
    petsc_total = np.array([w["run"]["n"] for w in weak], dtype=float)
    design = np.column_stack([np.ones(len(weak)), petsc_local, petsc_total])
    coef, *_ = np.linalg.lstsq(design, petsc_rss, rcond=None)
    fitted = {"memory_serial_bytes": [float(m0), float(m1)], "setup_s_per_particle": s1,
              "cg_iterations": [c_it, beta], "cg_s_per_unknown_iteration": a_it,
              "amg_iterations_measured": amg_its, "amg_solve_s_per_unknown": amg_per_unknown,
              "ghosts_per_interface_over_n23": g,
              "memory_petsc_bytes": [float(v) for v in coef]}
    report = C.Report("cost_model", argv)
    report.data["machine"] = C.machine_info()
    report.data["fitted"] = fitted
    report.data["inputs"] = {source.stem: scale["machine"]["date"],
                             "bench_petsc": petsc["machine"]["date"]}
    fit_rows = [
        ["serial peak memory", f"{m0 / 2**20:.0f} MB + {m1:.0f} B x N",
         f"{source.stem}, N = {int(n[0])}..{int(n[-1])}"],
        ["PETSc peak memory per rank", f"{coef[0] / 2**20:.0f} MB + {coef[1]:.0f} B x N/P + "
         f"{coef[2]:.0f} B x N", "bench_petsc weak scaling (whole packing on every rank)"],
        ["set-up (contacts, necks, network, assembly)", f"{1e6 * s1:.2f} us x N/P",
         f"{source.stem} median"],
        ["Jacobi-CG iterations at rtol 1e-6", f"{c_it:.2f} x N^{beta:.3f}",
         f"{source.stem}, N = {int(n[jacobi][0])}..{int(n[jacobi][-1])}"],
        ["Jacobi-CG time per iteration", f"{1e9 * a_it:.1f} ns x N/P", f"{source.stem} median"],
        ["GAMG-CG iterations at rtol 1e-6", ", ".join(map(str, amg_its)) + " (taken as "
         f"{max(amg_its)} + 1 per decade of N beyond)", "bench_petsc weak scaling"],
        ["GAMG-CG solve incl. set-up", f"{1e6 * amg_per_unknown:.2f} us x N/P",
         "bench_petsc median"],
        ["ghost unknowns per slab interface and mat-vec", f"{g:.2f} x N^(2/3)",
         "bench_petsc, 2 ranks"],
        ["latency per allreduce stage / link bandwidth", f"{1e6 * LATENCY_S:g} us / "
         f"{LINK_BYTES_PER_S / 1e9:g} GB/s", "assumed (one machine: not measurable here)"],
    ]
    report.section("Fitted terms", C.md_table(["term", "model", "fitted to"], fit_rows))
    rows = []
    n_max_serial = float(n[-1])
    n_max_ranks = {w["ranks"]: 0.0 for w in weak}
    for w in weak:
        n_max_ranks[w["ranks"]] = max(n_max_ranks[w["ranks"]], float(w["run"]["n"]))
    for total in (1e6, 1e7, 1e8, 1e9):
        for ranks in (1, 2, 16, 128, 1024):
            if total / ranks < 1e5 or (total >= 1e9 and ranks < 16):
                continue
            local = total / ranks
            k_cg = c_it * total**beta
            k_amg = max(amg_its) + max(0.0, math.log10(total / 2e6))
            interfaces = 0 if ranks == 1 else 2
            ghosts = interfaces * g * total ** (2 / 3)
            halo_s = (LATENCY_S * 2 + ghosts * 8 / LINK_BYTES_PER_S) if ranks > 1 else 0.0
            reduce_s = REDUCTIONS_PER_ITERATION * LATENCY_S * math.ceil(math.log2(ranks)) \
                if ranks > 1 else 0.0
            t_cg = s1 * local + k_cg * (a_it * local + halo_s + reduce_s)
            t_amg = s1 * local + amg_per_unknown * local + k_amg * 4 * (halo_s + reduce_s)
            memory = coef[0] + coef[1] * local + coef[2] * total
            slab_layers = total ** (1 / 3) / ranks
            measured = (ranks == 1 and total <= n_max_serial) or (
                ranks in n_max_ranks and ranks > 1 and total <= n_max_ranks[ranks])
            note = "measured range" if measured else "extrapolated"
            if slab_layers < 4:
                note += "; slabs thinner than the 4 r_max halo: needs a graph partition"
            if PACKING_BYTES * total > 16 * 2**30:
                note += "; whole packing per rank > 16 GB: needs a distributed reader"
            rows.append([f"{total:.0e}", ranks, f"{local:.2g}", f"{k_cg:.0f}",
                         C.fmt_s(t_cg), f"{k_amg:.0f}", C.fmt_s(t_amg),
                         f"{ghosts * 8 / 2**20:.1f} MB", f"{memory / 2**30:.2f} GB", note])
    report.data["projection"] = rows
    report.section(
        "Projected time and memory per rank",
        C.md_table(["N", "ranks P", "N/P", "Jacobi-CG iterations", "Jacobi-CG total",
                    "GAMG-CG iterations", "GAMG-CG total", "halo per iteration per rank",
                    "memory per rank", "note"], rows),
        "Totals = set-up + solve on each rank (the slowest rank, no load imbalance modelled). "
        "Jacobi-CG iterations grow like N^beta (the packing's height: the condition number of "
        "D^-1 K grows like its square), so its cost grows like N^(1+beta); GAMG keeps the "
        "iterations nearly flat and overtakes it between 10^7 and 10^8 at the fitted costs. "
        "Times are fitted to wall times measured at load averages 3-7 on 2 cores (about 2x the "
        "CPU times), so absolute values are pessimistic (the exponents less so). The "
        "memory per rank includes the whole packing that the interface gives every rank: the "
        "fitted N term (several hundred B per particle) is mostly generating the packing with "
        "refdem.gallery on every rank, against 32 B per particle for a file reader; at 10^9 "
        "even 32 B x N is 30 GB, more than this machine kind has, so beyond ~10^8 refdem needs "
        "a reader that gives each rank its slab only.")
    report.save(False)


if __name__ == "__main__":
    main(sys.argv[1:])
