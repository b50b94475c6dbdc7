"""The exact multicontact model at scale (issue 23): this code against the code before it, same run.

Every case runs in a fresh process, once with this checkout's refdem and once
with a baseline checkout (``--baseline PATH``, a directory holding
``refdem/``: the code before issue 23's work, b6a7c11), interleaved (this,
base, base, this, ...) so that both see the same machine:

- ``snapshot``: the bundled snapshot 2 (``paper_snapshots()[1]``, 17,109
  particles), ``refdem.effective_conductivity(packing, conductivity=9.8e5,
  particle_law="multicontact-exact", rtol=1e-6)`` end to end from the packing
  (contacts, necks, model, solve), one warm-up call, then 5 calls alternating
  with the paper's network (the default law, same rtol) in the same process;
  then one exact call at rtol 1e-9 (the value's agreement).
- ``scale``: ``refdem.gallery.random_packing(n, seed=1)`` (the jittered FCC
  lattice of bench_scale.py) at 10^5 (3 alternating calls per process) and
  10^6 (one call of each per process), the exact model first: its peak RSS
  (VmHWM, and ru_maxrss of the child) is read before the paper's network runs;
  at 10^5 also rtol 1e-9.  10^7 for this code only, if 10x the 10^6 peak fits
  the memory budget (``--memory-budget``, default the target's 16 GB);
  otherwise first the largest of 5 x 10^6 and 3 x 10^6 whose estimate fits
  (the scaling towards 10^7, one call, no paper network), then 10^7 if that
  run's peak scaled to 10^7 fits (one call, no paper network).  The verdict
  is always against 16 GB: a larger budget only lets a larger machine
  measure a 10^7 that misses it.
- ``sweep``: the exact model's calibration on snapshot 2
  (``refdem.study.calibration.calibrate`` to Table 1's sample 2, 6.14e5 S/m, on
  one prepared scene: its solves reuse the scene, and in this code the cached
  pattern) and 17 ``kappa_at_ratio`` solves on one scene (ratios 1e4-1e9 and
  none), both at the study's rtol (1e-10).
- ``study``: ``refdem.study.paper.run_study(paper_snapshots())`` (what
  ``refdem paper`` computes) under cProfile: the exact model's part is the
  cumulative time of ``ExactModel.assemble`` and ``ExactAssembly.solve``.
- ``profile``: snapshot 2 stage by stage (prepare, fill share, model set-up,
  cycle set-up, CG), the time of one product and one cycle, cProfile's top
  functions, and (this code) the bytes every CG iteration moves, from the
  ``.nbytes`` of the port-jump matrix, the smoothers and the coarse levels,
  against a memory bandwidth measured in the same process.
- ``profile --n 1000000`` (this code, when 10^6 runs): the same profile and floor at
  10^6, one repetition.
- ``petsc`` (this code, ``mpiexec`` and petsc4py present): weak scaling of
  ``solver="petsc"`` at 10^5 particles per rank on 1 and 2 ranks, the exact
  model beside the paper's network (``bench_petsc.run``), one run each.

Usage::

    python bench/bench_exact_scale.py --baseline /tmp/base23
    python bench/bench_exact_scale.py --baseline /tmp/base23 --quick   # 2e4, no 1e6

Writes ``bench/results/bench_exact_scale[_quick].json`` (and ``.md``).
"""

from __future__ import annotations

import argparse
import cProfile
import math
import os
import pstats
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import _common as C  # noqa: N812  (puts the repository root on sys.path)

SEED = 1
RTOL = 1e-6
TIGHT = 1e-9
LAW = "multicontact-exact"
RUNS = 5
#: Issue 23's targets.
TARGETS = {"snapshot_s": 0.35, "snapshot_ratio": 6.0, "million_s": 15.0, "million_gb": 3.0,
           "million_ratio": 6.0, "ten_million_gb": 16.0, "tight": 1e-6, "study_share": 1 / 3}
#: 10^7 runs only if its estimate stays below this (by default; ``--memory-budget``) [GB].
TEN_MILLION_BUDGET_GB = 16.0
#: Else the largest of these whose estimate (its share of the 10^6 peak) fits, and 10^7 after
#: it if its peak scaled to 10^7 fits [-].
LARGE_SIZES = (5_000_000, 3_000_000)
RATIOS = tuple(float(r) for r in __import__("numpy").logspace(4, 9, 16)) + (None,)


# --------------------------------------------------------------------------
# workers (one fresh process each)


def _refdem():
    import refdem

    return refdem, str(Path(refdem.__file__).resolve().parents[1])


def _exact(refdem, packing, rtol=RTOL):
    return refdem.effective_conductivity(packing, conductivity=C.KAPPA, particle_law=LAW, rtol=rtol)


def _paper(refdem, packing):
    return refdem.effective_conductivity(packing, conductivity=C.KAPPA, rtol=RTOL)


def _timed(fn):
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def _memory() -> dict:
    return {"vmhwm_mb": C.peak_rss_mb(), "ru_maxrss_mb": C.ru_maxrss_mb()}


def worker_snapshot(args) -> None:
    refdem, where = _refdem()
    from refdem.samples.snapshots import paper_snapshots

    packing = paper_snapshots()[1]
    cold, first = _timed(lambda: _exact(refdem, packing))
    _paper(refdem, packing)
    exact, paper, stages = [], [], []
    for _ in range(args.runs):
        t, result = _timed(lambda: _exact(refdem, packing))
        exact.append(t)
        stages.append(dict(result.seconds))
        paper.append(_timed(lambda: _paper(refdem, packing))[0])
    t_tight, tight = _timed(lambda: _exact(refdem, packing, TIGHT))
    C.emit({"where": where, "n": packing.n, "cold": cold, "exact": exact, "paper": paper,
            "stages": stages, "value": result.value, "iterations": result.solver.iterations,
            "first_value": first.value, "tight_value": tight.value,
            "tight_iterations": tight.solver.iterations, "tight_s": t_tight,
            "unknowns": result.unknowns, "memory": _memory(), "loadavg": C.load_average()})


def worker_scale(args) -> None:
    refdem, where = _refdem()
    generation, packing = _timed(lambda: refdem.gallery.random_packing(args.n, seed=SEED))
    memory_packing = _memory()
    exact, paper, iterations, values = [], [], [], []
    memory = None
    for k in range(args.runs):
        t, result = _timed(lambda: _exact(refdem, packing))
        exact.append(t)
        iterations.append(result.solver.iterations)
        values.append(result.value)
        stages = dict(result.seconds)
        del result
        if k == 0:
            memory = _memory()  # the exact model's peak, before the paper's network runs
        if not args.no_paper:
            t, net = _timed(lambda: _paper(refdem, packing))
            paper.append(t)
            paper_iterations = net.solver.iterations
            del net
    out = {"where": where, "n": packing.n, "generation": generation, "exact": exact,
           "paper": paper, "iterations": iterations, "values": values, "stages": stages,
           "memory_packing": memory_packing, "memory_exact": memory, "memory_end": _memory(),
           "loadavg": C.load_average()}
    if paper:
        out["paper_iterations"] = paper_iterations
    if args.tight:
        t, tight = _timed(lambda: _exact(refdem, packing, TIGHT))
        out.update(tight_value=tight.value, tight_iterations=tight.solver.iterations, tight_s=t)
    C.emit(out)


def worker_sweep(args) -> None:
    refdem, where = _refdem()
    from refdem.data.experiment import TABLE1
    from refdem.samples.snapshots import paper_snapshots
    from refdem.study.calibration import calibrate, kappa_at_ratio

    packing = paper_snapshots()[1]
    refdem.effective_conductivity(packing, conductivity=C.KAPPA, particle_law=LAW, rtol=RTOL)
    scene = refdem.prepare(packing)
    scene.fill_return  # noqa: B018  (the geometry's Monte Carlo share: not the sweep's)
    start = time.perf_counter()
    found = calibrate(scene, TABLE1[1].kappa, particle_law=LAW)
    calibration = time.perf_counter() - start
    scene = refdem.prepare(packing)
    scene.fill_return  # noqa: B018
    solves, values = [], []
    for ratio in RATIOS:
        t, result = _timed(lambda r=ratio: kappa_at_ratio(scene, r, particle_law=LAW))
        solves.append(t)
        values.append(result.value)
    C.emit({"where": where, "calibration": calibration, "calibration_solves": found.solves,
            "ratio": found.eps_over_delta, "solves": solves, "values": values,
            "loadavg": C.load_average()})


def _exact_share(profile: cProfile.Profile) -> dict:
    stats = pstats.Stats(profile).stats
    out = {}
    for (file, line, name), (_cc, calls, _tt, cumulative, _callers) in stats.items():
        if file.endswith(os.path.join("models", "exact.py")) and name in ("assemble", "solve"):
            out[f"{name}:{line}"] = {"calls": calls, "cumulative": cumulative}
    return out


def worker_study(args) -> None:
    refdem, where = _refdem()
    from refdem.samples.snapshots import paper_snapshots
    from refdem.study.paper import run_study

    snapshots = paper_snapshots()
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    run_study(snapshots)
    profile.disable()
    total = time.perf_counter() - start
    share = _exact_share(profile)
    C.emit({"where": where, "total": total, "exact_parts": share,
            "exact": sum(v["cumulative"] for v in share.values()), "loadavg": C.load_average()})


def _bandwidth(numpy, megabytes: float) -> dict:
    """Read (sum) and copy bandwidth of ``megabytes`` of float64 [GB/s], best of several."""
    a = numpy.ones(int(megabytes * 2**20 / 8))
    b = numpy.empty_like(a)
    repeats = max(5, int(2000 / megabytes))
    read, copy = [], []
    for _ in range(repeats):
        read.append(_timed(a.sum)[0])
        copy.append(_timed(lambda: numpy.copyto(b, a))[0])
    # two threads, each summing its half (numpy's reductions release the GIL)
    from concurrent.futures import ThreadPoolExecutor

    halves = (a[: a.size // 2], a[a.size // 2:])
    with ThreadPoolExecutor(2) as pool:
        both = [_timed(lambda: list(pool.map(numpy.sum, halves)))[0] for _ in range(repeats)]
    return {"megabytes": megabytes, "read_gbs": a.nbytes / min(read) / 1e9,
            "copy_gbs": 2 * a.nbytes / min(copy) / 1e9,
            "read_gbs_median": a.nbytes / C.median(read) / 1e9,
            "read_gbs_two_threads": a.nbytes / min(both) / 1e9}


class Clock:
    """``clock(name, fn, *args, **kwargs)``: ``fn``'s result, its wall time given to ``add``."""

    def __init__(self, add):
        self.add = add

    def __call__(self, name, fn, *args, **kwargs):
        start = time.perf_counter()
        out = fn(*args, **kwargs)
        self.add(name, time.perf_counter() - start)
        return out


def _per_call(fn, seconds: float = 1.0) -> float:
    """Median time of one call of ``fn`` (batches of ~``seconds`` / 10)."""
    fn()
    once = _timed(fn)[0]
    batch = max(1, int(seconds / 10 / max(once, 1e-6)))
    times = []
    for _ in range(10):
        start = time.perf_counter()
        for _ in range(batch):
            fn()
        times.append((time.perf_counter() - start) / batch)
    return C.median(times)


def _nbytes(*arrays) -> int:
    return int(sum(a.nbytes for a in arrays))


def _sparse_bytes(matrix) -> int:
    return _nbytes(matrix.data, matrix.indices, matrix.indptr)


def worker_profile(args) -> None:
    import numpy as np

    refdem, where = _refdem()
    from refdem.models import exact as module
    from refdem.samples.snapshots import paper_snapshots
    from refdem.solvers.affine_aggregation import AffineAggregationCycle

    current = hasattr(module, "pattern")
    if args.n:
        packing = refdem.gallery.random_packing(args.n, seed=SEED)
        repeats = 1
    else:
        packing = paper_snapshots()[1]
        _exact(refdem, packing)  # imports and first-use costs out of the way
        repeats = 5
    # cProfile of one whole call
    profile = cProfile.Profile()
    profile.enable()
    _exact(refdem, packing)
    profile.disable()
    stats = pstats.Stats(profile)
    top = sorted(((ct, tt, nc, f"{Path(f).name}:{line}({name})")
                  for (f, line, name), (_cc, nc, tt, ct, _c) in stats.stats.items()),
                 reverse=True)[:25]
    # stage by stage, medians of 5
    model = refdem.models.resolve(LAW)
    rows: dict[str, list[float]] = {}

    def add(name, seconds):
        rows.setdefault(name, []).append(seconds)

    for _ in range(repeats):
        if current:
            module.clear_cache()
        clock = Clock(add)
        scene = clock("prepare (contacts, necks, electrodes, reduction)", refdem.prepare, packing)
        clock("fill share (Monte Carlo, per geometry)", getattr, scene, "fill_return")
        if current:
            pattern = clock("pattern: bodies, J, electrodes' rows (per geometry)",
                            module.pattern, scene, model)
        assembly = clock("model set-up per solve (conductances, operator; base: assembled "
                         "block matrix)", model.assemble, scene, conductivity=C.KAPPA,
                         grain_boundary=None, voltage=1.0)
        if current:
            clock("cycle set-up, first (hierarchy from the block graph + values)",
                  assembly.cycle)
            cycle = clock("cycle set-up, cached hierarchy (values only)", assembly.cycle)
            product = assembly.padded
        else:
            from refdem.parallel import row_block_matvec

            blocks = assembly.blocks
            cycle = clock("cycle set-up (hierarchy + values, from the assembled matrix)",
                          AffineAggregationCycle, blocks.padded,
                          scene.packing.centers[blocks.particles], fixed=blocks.fixed)
            product = row_block_matvec(blocks.padded.tocsr())
        solved = clock("whole call on the prepared scene", scene.effective_conductivity,
                       conductivity=C.KAPPA, particle_law=LAW, rtol=RTOL)
        add("  of which solve (cycle set-up + CG + check)", solved.seconds["solve"])
    iterations = solved.solver.iterations
    size = 4 * (pattern.count if current else blocks.particles.size)
    x = np.random.default_rng(0).standard_normal(size)
    out = np.empty(size)
    matvec = _per_call(lambda: product(x, out))
    apply = _per_call(lambda: cycle(x))
    stage = {name: C.median(v) for name, v in rows.items()}
    emitted = {"where": where, "current": current, "value": solved.value,
               "iterations": iterations, "stages": stage, "stage_runs": rows,
               "matvec_s": matvec, "cycle_s": apply, "sizes": cycle.sizes, "top": top,
               "loadavg": C.load_average()}
    if current:
        emitted["floor"] = _floor(np, pattern, assembly, cycle, size)
    else:
        emitted["assembled_bytes"] = _sparse_bytes(assembly.blocks.padded)
    C.emit(emitted)


def _floor(np, pattern, assembly, cycle, size) -> dict:
    """Bytes one CG iteration of this code moves, from the arrays it reads and writes."""
    vec = 8 * size
    jumps = pattern.jumps.matrix
    m = jumps.shape[0]
    j_bytes = _sparse_bytes(jumps)
    # one product J^T (K J x) + b x: J read twice (gather, scatter), x, b, out (twice:
    # the second half's buffer), y written, scaled, read (m doubles) and K
    product = 2 * j_bytes + 4 * vec + 4 * 8 * m
    parts = {"J (port jumps), stored": j_bytes, "one product J^T K J + bodies": product}
    levels = []
    cycle_bytes = 0
    for depth, level in enumerate(cycle.levels):
        nb4 = level.buffers[0].size
        smoother = _sparse_bytes(level.smoothing)
        # the finest product is J^T K J; a coarse one reads its CSR matrix, x and out
        level_product = product if depth == 0 else _sparse_bytes(level.matrix) + 2 * 8 * nb4
        levels.append({"depth": depth, "unknowns": nb4, "smoother_bytes": smoother,
                       "matrix_bytes": None if level.matrix is None else _sparse_bytes(level.matrix),
                       "product_bytes": level_product})
        # two smoothings, two products, a restriction, a prolongation, ~8 vector passes
        cycle_bytes += 2 * smoother + 2 * level_product + 8 * 8 * nb4
        levels[-1]["cycle_bytes"] = 2 * smoother + 2 * level_product + 8 * 8 * nb4
    transfers = 0
    for level in cycle.hierarchy.shapes:
        transfers += _sparse_bytes(level.interpolation) + _sparse_bytes(level.restriction)
    cycle_bytes += transfers
    coarsest = int(cycle.coarsest.shape[0])
    dense = 8 * coarsest * coarsest // 2  # one triangle read twice by cho_solve: ~ n^2 doubles
    cycle_bytes += 2 * dense
    cg_vectors = 13 * vec  # p, x, r, z updates and the dot products of the CG and its rule
    per_iteration = product + cycle_bytes + cg_vectors
    parts.update({"cycle: smoothers, products, vectors (every level)": cycle_bytes - transfers
                  - 2 * dense, "cycle: prolongations and restrictions": transfers,
                  "cycle: coarsest dense solve": 2 * dense, "CG vectors (13 passes)": cg_vectors,
                  "per iteration": per_iteration})
    bandwidth = {"dram": _bandwidth(np, 512.0),
                 "working_set": _bandwidth(np, max(1.0, per_iteration / 2**20 / 4))}
    return {"parts": parts, "levels": levels, "bytes_per_iteration": per_iteration,
            "bandwidth": bandwidth, "coarsest_unknowns": coarsest}


def worker(argv: list[str]) -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--worker", required=True,
                        choices=("snapshot", "scale", "sweep", "study", "profile"))
    parser.add_argument("--n", type=int, default=0)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--tight", action="store_true")
    parser.add_argument("--no-paper", action="store_true")
    args = parser.parse_args(argv)
    {"snapshot": worker_snapshot, "scale": worker_scale, "sweep": worker_sweep,
     "study": worker_study, "profile": worker_profile}[args.worker](args)


# --------------------------------------------------------------------------
# the driver


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return str(C.load_average())


def _run(code: str, path: Path, args: list[str], timeout: float = 3600) -> dict:
    env = {"REFDEM_PATH": str(path), "PYTHONPATH": str(path)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    out = C.run_worker(Path(__file__), args, timeout=timeout, extra_env=env)
    if "error" in out or out.get("timeout"):
        raise RuntimeError(f"{code} worker {args} failed: {out}")
    if Path(out["where"]).resolve() != path.resolve():
        raise RuntimeError(f"{code} worker imported refdem from {out['where']}, not {path}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    out["children_maxrss_mb"] = max(before, after) / 1024.0
    out["code"] = code
    print(f"[{time.strftime('%H:%M:%S')}] {code} {' '.join(args[1:])}: "
          f"{out['process_wall']:.1f} s, load {C.load_average()}", file=sys.stderr, flush=True)
    return out


def interleaved(codes: dict[str, Path], args: list[str], processes: int) -> dict[str, list[dict]]:
    """``processes`` runs per code in the order this, base, base, this, this, base..."""
    names = list(codes)
    out: dict[str, list[dict]] = {name: [] for name in names}
    for k in range(processes):
        for name in (names if k % 2 == 0 else names[::-1]):
            out[name].append(_run(name, codes[name], args))
            PARTIAL.setdefault(" ".join(args), out)
            C.RESULTS.joinpath("bench_exact_scale_partial.json").write_text(
                __import__("json").dumps(PARTIAL, default=C._jsonable))
    return out


#: Every case's outputs so far (written after each process: a failed run keeps them).
PARTIAL: dict = {}


def _rel(a: float, b: float) -> float:
    return abs(a / b - 1.0)


def _verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, default=os.environ.get("REFDEM_BASELINE"),
                        help="a checkout of the code before issue 23 (holding refdem/)")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--add-million-profile", type=Path, metavar="JSON",
                        help="profile 10^6 (this code) in a fresh process, add it to JSON, "
                             "rebuild its tables")
    parser.add_argument("--from-json", type=Path,
                        help="rebuild the tables (.md) from a results file of an earlier run")
    parser.add_argument("--memory-budget", type=float, default=TEN_MILLION_BUDGET_GB,
                        metavar="GB", help="run 10^7 only if its estimate fits this (default "
                        "the target's 16 GB; the verdict is against 16 GB whatever the budget)")
    parser.add_argument("--skip", nargs="*", default=(),
                        choices=("snapshot", "scale", "million", "ten-million", "sweep", "study",
                                 "profile", "petsc"))
    args = parser.parse_args(argv)
    if args.from_json:
        rebuild(args.from_json)
        return
    if args.add_million_profile:
        import json

        path = args.add_million_profile
        data = json.loads(path.read_text())
        before = uptime()
        data["profile_million"] = {"this": [_run("this", C.LIBRARY, ["--worker", "profile", "--n",
                                                                     "1000000"])]}
        data["profile_million_uptime"] = [before, uptime()]
        path.write_text(json.dumps(data, indent=1, default=C._jsonable) + "\n")
        rebuild(path)
        return
    if args.baseline is None or not (args.baseline / "refdem").is_dir():
        parser.error("--baseline must name a checkout holding refdem/ (e.g. a worktree of b6a7c11)")
    codes = {"this": C.LIBRARY, "base": args.baseline.resolve()}
    report = C.Report("bench_exact_scale", argv)
    data = report.data
    data["uptime_at_start"] = uptime()
    data["machine"] = C.machine_info()
    base_head = subprocess.run(["git", "-C", str(codes["base"]), "rev-parse", "HEAD"],
                               capture_output=True, text=True).stdout.strip()
    this_head = subprocess.run(["git", "-C", str(C.ROOT), "rev-parse", "HEAD"],
                               capture_output=True, text=True).stdout.strip()
    data["codes"] = {"this": {"path": str(codes["this"]), "head": this_head},
                     "base": {"path": str(codes["base"]), "head": base_head}}
    report.section("Machine", C.machine_table(data["machine"]),
                   f"`uptime` at the start: {data['uptime_at_start']}. This code: "
                   f"{this_head[:7]} ({codes['this']}); baseline: {base_head[:7]} "
                   f"({codes['base']}).")
    skip = set(args.skip)
    scale_sizes = (20_000,) if args.quick else (100_000, 1_000_000)
    if args.quick:
        skip |= {"million", "ten-million", "study", "petsc"}

    if "snapshot" not in skip:
        data["snapshot"] = interleaved(codes, ["--worker", "snapshot", "--runs", str(RUNS)], 2)
    if "profile" not in skip:
        data["profile"] = interleaved(codes, ["--worker", "profile"], 1)
    if "sweep" not in skip:
        data["sweep"] = interleaved(codes, ["--worker", "sweep"], 1)
    data["scale"] = {}
    if "scale" not in skip:
        for n in scale_sizes:
            if n >= 1_000_000 and "million" in skip:
                continue
            big = n >= 1_000_000
            data["scale"][str(n)] = interleaved(
                codes, ["--worker", "scale", "--n", str(n), "--runs", "1" if big else "3",
                        *([] if big else ["--tight"])], 2)
    if "1000000" in data["scale"]:
        before = uptime()
        data["profile_million"] = {"this": [_run("this", codes["this"], [
            "--worker", "profile", "--n", "1000000"])]}
        data["profile_million_uptime"] = [before, uptime()]
    if "ten-million" not in skip and "1000000" in data["scale"]:
        budget = args.memory_budget
        data["memory_budget_gb"] = budget
        peak = max(o["memory_exact"]["vmhwm_mb"] for o in data["scale"]["1000000"]["this"])
        estimate = 10 * peak / 1024
        data["ten_million_estimate_gb"] = estimate
        why = f"10 x the 10^6 peak ({peak / 1024:.2f} GB) = {estimate:.1f} GB"
        if estimate > budget:
            for n in LARGE_SIZES:
                if n / 1e6 * peak / 1024 <= budget:
                    data["largest"] = _run("this", codes["this"], ["--worker", "scale", "--n",
                                                                   str(n), "--no-paper"])
                    largest = data["largest"]["memory_exact"]["vmhwm_mb"] / 1024
                    estimate = 1e7 / n * largest
                    data["ten_million_estimate_gb"] = estimate
                    why = (f"{why}; {1e7 / n:g} x the {n / 1e6:g} x 10^6 peak "
                           f"({largest:.2f} GB) = {estimate:.1f} GB")
                    break
        if estimate <= budget:
            data["ten_million_basis"] = why  # the estimate it ran on
            try:
                data["ten_million"] = _run("this", codes["this"], ["--worker", "scale", "--n",
                                                                   "10000000", "--no-paper"])
            except RuntimeError as error:  # e.g. killed for memory: the rest of the run stands
                data["ten_million_failed"] = str(error)[:300]
        else:
            data["ten_million_skipped"] = f"{why} > {budget:g} GB"
    if "study" not in skip:
        data["study"] = interleaved(codes, ["--worker", "study"], 1)
    if "petsc" not in skip:
        data["petsc"] = petsc(codes["this"])
    data["uptime_at_end"] = uptime()
    tables(report)
    report.save(args.quick)


def _largest_row(data: dict) -> list[str]:
    """The largest run below 10^7: its time and peak against the 10^6 run's (the scaling)."""
    out = data["largest"]
    n, gb = out["n"], out["memory_exact"]["vmhwm_mb"] / 1024
    million = data["scale"]["1000000"]["this"]
    t6 = sorted(o["exact"][0] for o in million)[len(million) // 2]
    gb6 = max(o["memory_exact"]["vmhwm_mb"] for o in million) / 1024
    exponent = math.log(out["exact"][0] / t6) / math.log(n / 1e6)
    return [f"{n / 1e6:g} x 10^6 exact model (this code, one run)",
            f"{C.fmt_s(out['exact'][0])}, {gb:.2f} GB ({gb / (n / 1e6):.2f} GB per 10^6)",
            "the way to 10^7", "-",
            f"{out['iterations'][0]} iterations; time exponent from 10^6 {exponent:.2f}, memory "
            f"{gb / gb6:.2f}x the 10^6 peak; 10^7 at this rate {10 * gb / (n / 1e6):.1f} GB"]


def rebuild(path: Path) -> None:
    """Rewrite ``path``'s tables and its .md from its data (no measurement)."""
    import json

    data = json.loads(path.read_text())
    report = C.Report(data["script"], data["argv"])
    report.data = data
    kept = data.get("loadavg_per_section", {})
    report.section("Machine", C.machine_table(data["machine"]),
                   f"`uptime` at the start: {data['uptime_at_start']}. This code: "
                   f"{data['codes']['this']['head'][:7]} ({data['codes']['this']['path']}); "
                   f"baseline: {data['codes']['base']['head'][:7]} "
                   f"({data['codes']['base']['path']}).")
    tables(report)
    data["loadavg_per_section"] = kept
    changed = data.get("refdem_changed_during_run")
    if changed:
        report.sections.append(f"Note: refdem sources changed during this run: {changed}.\n")
    cal = data["calibration_at_end"]
    report.sections.append(f"Calibration at the end: CSR mat-vec {cal['matvec_ms']:.2f} ms, "
                           f"CPU/wall {cal['cpu_over_wall']:.2f}, load average "
                           f"{cal['loadavg']}.\n")
    data["markdown"] = "\n".join(report.sections)
    path.write_text(json.dumps(data, indent=1, default=C._jsonable) + "\n")
    path.with_suffix(".md").write_text("\n".join(report.sections))
    print(f"rebuilt {path} and {path.with_suffix('.md').name}")


def petsc(path: Path) -> dict:
    """Weak scaling of solver="petsc" at 10^5 per rank, the exact model and the paper's network."""
    try:
        import mpi4py  # noqa: F401
        import petsc4py  # noqa: F401
    except ImportError as error:
        return {"skipped": f"petsc4py/mpi4py not importable: {error}"}
    if shutil.which("mpiexec") is None and shutil.which("mpiexec.openmpi") is None:
        return {"skipped": "no mpiexec on PATH"}
    import bench_petsc

    rows = []
    for law in ("hemisphere", LAW):
        for ranks in (1, 2):
            out = bench_petsc.run(100_000 * ranks, RTOL, ranks, law=law)
            rows.append({"law": law, "ranks": ranks, "run": out, "loadavg": C.load_average()})
    return {"rows": rows, "path": str(path)}


# --------------------------------------------------------------------------
# tables


def _med(values) -> float:
    return C.median(values)


def _pooled(outs: list[dict], key: str) -> list[float]:
    return [t for out in outs for t in out[key]]


def tables(report: C.Report) -> None:  # noqa: C901  (one section per measurement)
    data = report.data
    verdicts = []
    if "snapshot" in data:
        snap = data["snapshot"]
        med = {code: {key: _med(_pooled(outs, key)) for key in ("exact", "paper")}
               for code, outs in snap.items()}
        rows = []
        for code, outs in snap.items():
            last = outs[-1]
            rows.append([code, C.fmt_s(med[code]["exact"]),
                         C.spread(_pooled(outs, "exact")), C.fmt_s(med[code]["paper"]),
                         f"{med[code]['exact'] / med[code]['paper']:.2f}",
                         last["iterations"], repr(last["value"]),
                         C.fmt_e(_rel(last["value"], last["tight_value"])),
                         " / ".join(str(o["loadavg"]) for o in outs)])
        this, base = med["this"], med["base"]
        data["summary_snapshot"] = {"this": this, "base": base}
        report.section(
            "Snapshot 2 (17,109 particles), end to end from the packing, rtol 1e-6",
            C.md_table(["code", "exact model (median)", "exact min-max", "paper network (median)",
                        "exact / paper", "CG iterations", "kappa_eff exact [S/m]",
                        "|rtol 1e-6 / rtol 1e-9 - 1|", "load average at each process's end"],
                       rows),
            f"Medians of {2 * RUNS} warm calls per code ({RUNS} in each of 2 fresh processes, "
            "interleaved this, base, base, this; each call after one warm-up, alternating with "
            "the paper's network in the same process). This code against the baseline in "
            f"the same run: {base['exact'] / this['exact']:.2f}x faster.")
        verdicts += [
            ["17k (snapshot 2) warm, exact model", C.fmt_s(this["exact"]), "<= 0.35 s",
             _verdict(this["exact"] <= TARGETS["snapshot_s"]),
             f"baseline {C.fmt_s(base['exact'])} ({base['exact'] / this['exact']:.2f}x)"],
            ["17k exact / paper network, same process", f"{this['exact'] / this['paper']:.2f}x",
             "<= 6x", _verdict(this["exact"] / this["paper"] <= TARGETS["snapshot_ratio"]),
             f"baseline {base['exact'] / base['paper']:.2f}x"]]
        tight = snap["this"][-1]
        diff = _rel(tight["value"], tight["tight_value"])
        verdicts.append(["17k value rtol 1e-6 vs rtol 1e-9", C.fmt_e(diff), "<= 1e-6",
                         _verdict(diff <= TARGETS["tight"]),
                         f"{tight['iterations']} / {tight['tight_iterations']} iterations"])
    scale = data.get("scale", {})
    if scale:
        rows = []
        for n, by_code in scale.items():
            for code, outs in by_code.items():
                exact, paper = _med(_pooled(outs, "exact")), _med(_pooled(outs, "paper"))
                peak = max(o["memory_exact"]["vmhwm_mb"] for o in outs)
                maxrss = max(o["memory_exact"]["ru_maxrss_mb"] for o in outs)
                first = outs[0]
                tight = (C.fmt_e(_rel(first["values"][0], first["tight_value"]))
                         if "tight_value" in first else "-")
                rows.append([n, code, C.fmt_s(exact), C.spread(_pooled(outs, "exact")),
                             f"{peak / 1024:.2f}", f"{maxrss / 1024:.2f}",
                             C.fmt_s(paper), f"{exact / paper:.2f}",
                             "/".join(str(i) for i in _pooled(outs, "iterations")),
                             repr(first["values"][0]), tight,
                             " / ".join(str(o["loadavg"]) for o in outs)])
                data.setdefault("summary_scale", {}).setdefault(n, {})[code] = {
                    "exact": exact, "paper": paper, "peak_gb": peak / 1024}
        report.section(
            "random_packing(n, seed=1), end to end from the packing, rtol 1e-6",
            C.md_table(["n", "code", "exact model (median)", "min-max", "peak RSS exact [GB]",
                        "ru_maxrss [GB]", "paper network (median)", "exact / paper",
                        "CG iterations", "kappa_eff exact [S/m]", "|rtol 1e-6 / 1e-9 - 1|",
                        "load average at each process's end"], rows),
            "Two fresh processes per code and size, interleaved (this, base, base, this); "
            "10^5: 3 exact calls per process alternating with the paper's network (the median "
            "of 6, the first call of each process cold), 10^6: one of each per process (the "
            "median of 2). Packing generation not timed (refdem.gallery.random_packing). The "
            "peak RSS is the process's VmHWM after its first exact call, before the paper's "
            "network ran (ru_maxrss of the child agrees).")
        stage_rows = []
        for n, by_code in scale.items():
            for code, outs in by_code.items():
                keys = list(outs[0]["stages"])
                stage_rows.append([n, code, *[C.fmt_s(_med([o["stages"][k] for o in outs]))
                                              for k in keys]])
        report.section(
            "random_packing(n, seed=1): the exact model's stages (refdem's own timers)",
            C.md_table(["n", "code", *keys], stage_rows),
            "Effective.seconds of each process's last exact call, median over the processes: "
            "contacts and necks are the geometry, 'assembly' the model's set-up (the bodies "
            "and their fill share, this code's pattern; the baseline's assembled block "
            "matrix), 'solve' the cycle's set-up, the CG and the solution check.")
        million = data["summary_scale"].get("1000000")
        if million:
            this, base = million["this"], million["base"]
            verdicts += [
                ["10^6 exact model, end to end", C.fmt_s(this["exact"]), "<= 15 s",
                 _verdict(this["exact"] <= TARGETS["million_s"]),
                 f"baseline {C.fmt_s(base['exact'])} ({base['exact'] / this['exact']:.2f}x)"],
                ["10^6 exact model, peak RSS", f"{this['peak_gb']:.2f} GB", "<= 3 GB",
                 _verdict(this["peak_gb"] <= TARGETS["million_gb"]),
                 f"baseline {base['peak_gb']:.2f} GB"],
                ["10^6 exact / paper network, same process",
                 f"{this['exact'] / this['paper']:.2f}x", "<= 6x",
                 _verdict(this["exact"] / this["paper"] <= TARGETS["million_ratio"]),
                 f"baseline {base['exact'] / base['paper']:.2f}x"]]
        hundred = scale.get("100000", {}).get("this")
        if hundred and "tight_value" in hundred[0]:
            diff = _rel(hundred[0]["values"][0], hundred[0]["tight_value"])
            verdicts.append(["10^5 value rtol 1e-6 vs rtol 1e-9", C.fmt_e(diff), "<= 1e-6",
                             _verdict(diff <= TARGETS["tight"]),
                             f"{hundred[0]['iterations'][0]} / {hundred[0]['tight_iterations']} "
                             "iterations"])
    if "largest" in data:
        verdicts.append(_largest_row(data))
    if "ten_million" in data:
        out = data["ten_million"]
        gb = out["memory_exact"]["vmhwm_mb"] / 1024
        verdicts.append(["10^7 exact model (this code, one run)",
                         f"{C.fmt_s(out['exact'][0])}, {gb:.2f} GB", "measured, <= 16 GB",
                         _verdict(gb <= TARGETS["ten_million_gb"]),
                         f"{out['iterations'][0]} iterations, load {out['loadavg']}; run with "
                         f"a budget of {data.get('memory_budget_gb', TEN_MILLION_BUDGET_GB):g} GB"])
    elif "ten_million_failed" in data:
        verdicts.append(["10^7 exact model", "failed", "measured, <= 16 GB", "not measured",
                         f"{data['ten_million_basis']}; {data['ten_million_failed']}"])
    elif "ten_million_skipped" in data:
        verdicts.append(["10^7 exact model", "not run", "measured, <= 16 GB", "not measured",
                         f"skipped: {data['ten_million_skipped']}"])
    if "sweep" in data:
        rows = []
        sweep = data["sweep"]
        for code, outs in sweep.items():
            out = outs[0]
            rows.append([code, C.fmt_s(out["calibration"]), out["calibration_solves"],
                         C.fmt_s(out["calibration"] / out["calibration_solves"]),
                         C.fmt_s(sum(out["solves"])), C.fmt_s(out["solves"][0]),
                         C.fmt_s(_med(out["solves"][1:])), f"{out['ratio']:.6g}", out["loadavg"]])
        this, base = sweep["this"][0], sweep["base"][0]
        same = max(_rel(a, b) for a, b in zip(this["values"], base["values"], strict=True))
        report.section(
            "Sweeps on one scene: the exact model's calibration on snapshot 2 (rtol 1e-10)",
            C.md_table(["code", "calibrate (to 6.14e5 S/m)", "solves", "per solve",
                        f"{len(RATIOS)} kappa_at_ratio solves", "first of them",
                        "median of the others", "calibrated eps/delta_gb [1/m]",
                        "load average at end"], rows),
            f"One fresh process per code (this, then base). The calibration is "
            f"{base['calibration'] / this['calibration']:.2f}x faster, the {len(RATIOS)} solves "
            f"{sum(base['solves']) / sum(this['solves']):.2f}x; largest relative difference of "
            f"their kappa_eff between the codes {C.fmt_e(same)}.")
        data["summary_sweep"] = {"calibration": [this["calibration"], base["calibration"]],
                                 "solves": [sum(this["solves"]), sum(base["solves"])]}
    if "study" in data:
        rows = []
        for code, outs in data["study"].items():
            out = outs[0]
            rows.append([code, C.fmt_s(out["total"]), C.fmt_s(out["exact"]),
                         f"{out['exact'] / out['total']:.2f}",
                         sum(v["calls"] for k, v in out["exact_parts"].items()
                             if k.startswith("solve")), out["loadavg"]])
        this, base = data["study"]["this"][0], data["study"]["base"][0]
        share = this["exact"] / base["exact"]
        report.section(
            "`refdem paper`'s study (run_study on the four snapshots) under cProfile",
            C.md_table(["code", "run_study", "exact model's part", "share", "exact solves",
                        "load average at end"], rows),
            "One fresh process per code; the exact model's part is the cumulative time of "
            "ExactModel.assemble and ExactAssembly.solve (cProfile's overhead included in "
            f"both codes). This code's exact part / the baseline's: {share:.2f}.")
        verdicts.append(["exact-model part of `refdem paper`", f"{share:.2f} of the baseline's",
                         "<= 1/3", _verdict(share <= TARGETS["study_share"]),
                         f"{C.fmt_s(this['exact'])} against {C.fmt_s(base['exact'])}; "
                         f"run_study {C.fmt_s(this['total'])} against {C.fmt_s(base['total'])}"])
    if "profile" in data:
        profile_tables(report)
    if "profile_million" in data:
        million_tables(report)
    if "petsc" in data:
        petsc_table(report)
    if verdicts:
        report.section("Against issue 23's targets",
                       C.md_table(["target", "measured (median)", "issue 23", "", "same run"],
                                  verdicts),
                       f"`uptime` at the start: {data['uptime_at_start']}; at the end: "
                       f"{data['uptime_at_end']}.")
        # the targets first
        report.sections.insert(1, report.sections.pop())
    left = left_lines(data)
    if left:
        report.section("What is left", "\n".join(f"- {line}" for line in left))


PATTERN = "pattern (bodies, J, electrodes' rows)"


def left_lines(data: dict) -> list[str]:  # noqa: C901  (one sentence per target)
    """What separates each missed or close target from its measurement, from the data."""
    lines = []
    snap = data.get("summary_snapshot", {}).get("this")
    where = data.get("where_17k")
    floor = data.get("floor_summary")
    if snap and where and floor:
        lines.append(
            f"17k: {snap['exact']:.3f} s against 0.35 s. The CG's iterations take "
            f"{floor['cg_s'] * 1e3:.0f} ms against a floor of {floor['floor_cache_s'] * 1e3:.0f}"
            f"-{floor['floor_dram_s'] * 1e3:.0f} ms (the bytes at the quarter-size and the large "
            "array's bandwidth): the iterations are at the memory floor. The rest is set-up: "
            f"the fill share's Monte Carlo {where['fill share (Monte Carlo)'] * 1e3:.0f} ms "
            f"({where['fill share (Monte Carlo)'] / snap['exact']:.0%}, geometry, not changed "
            "by issue 23 and computed once per geometry in a sweep), contacts and necks "
            f"{where['prepare (contacts, necks, electrodes, reduction)'] * 1e3:.0f} ms, the "
            f"cycle's values {where['cycle set-up: the values (every solve)'] * 1e3:.0f} ms and "
            f"hierarchy {where['cycle set-up, first: the hierarchy'] * 1e3:.0f} ms, the pattern "
            f"{where[PATTERN] * 1e3:.0f} ms.")
    million = data.get("summary_scale", {}).get("1000000")
    where = data.get("where_million")
    floor = data.get("floor_million")
    if million and where and floor:
        this = million["this"]
        two = data["profile_million"]["this"][0]["floor"]["bandwidth"]["dram"].get(
            "read_gbs_two_threads")
        floor_two = (floor["bytes_per_iteration"] * floor["iterations"] / (two * 1e9)
                     if two else None)
        parts = data["profile_million"]["this"][0]["floor"]["parts"]
        share = 3 * parts["one product J^T K J + bodies"] / parts["per iteration"]
        lines.append(
            f"10^6: {this['exact']:.1f} s against 15 s "
            f"({this['exact'] - 15:+.1f} s, {this['exact'] / 15 - 1:+.0%}); "
            f"{this['exact'] / this['paper']:.2f}x the paper's network against 6x (6x would be "
            f"{6 * this['paper']:.1f} s). The CG's iterations take {floor['cg_s']:.1f} s against "
            f"a floor of {floor['floor_dram_s']:.1f} s at one thread's bandwidth"
            + (f" and {floor_two:.1f} s at two threads'" if floor_two else "")
            + f"; three products with J per iteration (the CG's and the cycle's two) are "
            f"{share:.0%} of its bytes, so narrower products (J's values in single precision: "
            "8 of its 12 bytes per entry) or fewer of them per iteration are what would lower "
            "that floor. "
            f"Outside the iterations: the fill share {where['fill share (Monte Carlo)']:.1f} s, "
            f"the pattern {where[PATTERN]:.1f} s, the "
            f"hierarchy {where['cycle set-up, first: the hierarchy']:.1f} s, the cycle's values "
            f"{where['cycle set-up: the values (every solve)']:.1f} s, contacts and necks "
            f"{where['prepare (contacts, necks, electrodes, reduction)']:.1f} s"
            + (f": any {this['exact'] - 15:.1f} s of them would meet the target."
               if this["exact"] > 15 else f" (the target met with {15 - this['exact']:.1f} s "
               "to spare)."))
        lines.append(f"10^6 memory: {this['peak_gb']:.2f} GB against 3 GB (met); the baseline "
                     f"{million['base']['peak_gb']:.2f} GB.")
    if "ten_million_skipped" in data:
        lines.append(f"10^7: not run ({data['ten_million_skipped']}; the machine has 24 GB "
                     "and no swap): it needs a peak below 1.6 GB per 10^6 particles.")
    elif "ten_million" in data:
        out = data["ten_million"]
        gib = out["memory_exact"]["vmhwm_mb"] / 1024
        lines.append(f"10^7: {C.fmt_s(out['exact'][0])}, {gib:.2f} GB against 16 GB (GB: "
                     f"2^30 bytes; {gib * 2**30 / 1e9:.2f} x 10^9 bytes), run because "
                     f"{data.get('ten_million_basis', 'its estimate fit')}; "
                     f"{out['iterations'][0]} iterations.")
    study = data.get("study")
    if study:
        this, base = study["this"][0]["exact"], study["base"][0]["exact"]
        lines.append(f"`refdem paper`: the exact model's part is {this / base:.2f} of the "
                     f"baseline's against 1/3 ({this:.1f} s against {base:.1f} s; 1/3 would be "
                     f"{base / 3:.1f} s, "
                     + (f"{this - base / 3:.1f} s less" if this > base / 3 else
                        f"met with {base / 3 - this:.1f} s to spare")
                     + "), under cProfile.")
    petsc = data.get("petsc", {}).get("rows")
    if petsc:
        by = {(row["law"], row["ranks"]): row["run"] for row in petsc}
        exact = [by.get((LAW, r)) for r in (1, 2)]
        network = [by.get(("hemisphere", r)) for r in (1, 2)]
        if all(exact) and all(network):
            lines.append(
                "PETSc: weak scaling 1 -> 2 ranks at 10^5 per rank, total time x"
                f"{exact[1]['seconds']['total'] / exact[0]['seconds']['total']:.2f} for the "
                f"exact model ({exact[0]['iterations']} -> {exact[1]['iterations']} GAMG-CG "
                "iterations on its assembled matrix: the affine-aggregation cycle is not "
                "distributed) against "
                f"x{network[1]['seconds']['total'] / network[0]['seconds']['total']:.2f} for "
                "the paper's network; one run each, every rank builds the whole scene.")
    return lines


def profile_tables(report: C.Report) -> None:
    data = report.data
    this, base = data["profile"]["this"][0], data["profile"]["base"][0]
    names = list(dict.fromkeys([*this["stages"], *base["stages"]]))
    whole = [name for name in names if name.startswith(("whole call", "  of which"))]
    names = [name for name in names if name not in whole] + whole
    rows = [[name, C.fmt_s(base["stages"].get(name)), C.fmt_s(this["stages"].get(name))]
            for name in names]
    for label, key in (("one product A x (CG's mat-vec)", "matvec_s"),
                       ("one V-cycle B r", "cycle_s")):
        rows.append([label, C.fmt_s(base[key]), C.fmt_s(this[key])])
    for code in (base, this):
        code["cg_estimate"] = code["iterations"] * (code["matvec_s"] + code["cycle_s"])
    rows.append(["iterations x (product + cycle)", C.fmt_s(base["cg_estimate"]),
                 C.fmt_s(this["cg_estimate"])])
    rows.append(["CG iterations", base["iterations"], this["iterations"]])
    rows.append(["levels (unknowns)", " / ".join(map(str, base["sizes"])),
                 " / ".join(map(str, this["sizes"]))])
    report.section(
        "Profile of snapshot 2, before and after (rtol 1e-6)",
        C.md_table(["stage", "baseline (b6a7c11)", "this code"], rows),
        "Medians of 5 in one fresh process per code, after one warm-up call; the pattern's "
        "cache is cleared before each repetition (this code), so the set-up rows are a "
        "first solve's; 'whole call on the prepared scene' is then a second solve on the "
        "scene (cached pattern, cached hierarchy). Product and cycle: medians of 10 "
        "batches.")
    rows = []
    for code, out in (("base", base), ("this", this)):
        for ct, tt, calls, name in out["top"][:12]:
            rows.append([code, name, calls, C.fmt_s(tt), C.fmt_s(ct)])
    report.section("cProfile of one end-to-end call, snapshot 2 (top 12 by cumulative time)",
                   C.md_table(["code", "function", "calls", "own time", "cumulative"], rows))
    snapshot = data.get("summary_snapshot", {}).get("this")
    if snapshot:
        data["where_17k"] = where_section(
            report, this, snapshot["exact"], "Where snapshot 2's end-to-end exact call goes "
            "(this code)", "the snapshot table")
    data["floor_summary"] = floor_section(
        report, this, "The arithmetic floor of snapshot 2's CG (this code)",
        "The bandwidth is one thread's (the products of snapshot 2 are below the threading "
        "threshold and run in one thread), measured in the same process.")


def where_section(report: C.Report, this: dict, total: float, title: str, source: str) -> dict:
    """The parts of an end-to-end call from a profile worker's stages against its total."""
    stage = this["stages"]
    parts = [("prepare (contacts, necks, electrodes, reduction)",
              stage["prepare (contacts, necks, electrodes, reduction)"]),
             ("fill share (Monte Carlo)", stage["fill share (Monte Carlo, per geometry)"]),
             (PATTERN, stage["pattern: bodies, J, electrodes' rows (per geometry)"]),
             ("conductances and operator",
              stage[next(k for k in stage if k.startswith("model set-up"))]),
             ("cycle set-up, first: the hierarchy",
              stage["cycle set-up, first (hierarchy from the block graph + values)"]
              - stage["cycle set-up, cached hierarchy (values only)"]),
             ("cycle set-up: the values (every solve)",
              stage["cycle set-up, cached hierarchy (values only)"]),
             ("CG: iterations x (product + cycle)", this["cg_estimate"])]
    rest = total - sum(t for _, t in parts)
    rows = [[name, C.fmt_s(t), f"{t / total:.0%}"] for name, t in parts]
    rows.append(["the rest (CG vectors and stopping rule, solution check, results; by "
                 "difference)", C.fmt_s(rest), f"{rest / total:.0%}"])
    rows.append([f"end to end (median, {source})", C.fmt_s(total), "100%"])
    note = ("The parts from the profile's medians (a first solve on a fresh geometry, as in "
            f"an end-to-end call), the total from {source}; the parts come from another "
            "process, so the rest is only indicative")
    if rest < 0:
        note += (f": here the parts sum to {(total - rest) / total:.0%} of the total (one "
                 "repetition, in a process that still holds an earlier call's arrays), so the "
                 "rest comes out negative")
    report.section(title, C.md_table(["part", "time", "share"], rows), note + ".")
    return {name: t for name, t in parts} | {"rest": rest, "total": total}


def million_tables(report: C.Report) -> None:
    """The 10^6 profile (this code): stages, product and cycle, the floor."""
    data = report.data
    this = data["profile_million"]["this"][0]
    this["cg_estimate"] = this["iterations"] * (this["matvec_s"] + this["cycle_s"])
    rows = [[name, C.fmt_s(t)] for name, t in this["stages"].items()]
    rows += [["one product A x (CG's mat-vec)", C.fmt_s(this["matvec_s"])],
             ["one V-cycle B r", C.fmt_s(this["cycle_s"])],
             ["iterations x (product + cycle)", C.fmt_s(this["cg_estimate"])],
             ["CG iterations", this["iterations"]],
             ["levels (unknowns)", " / ".join(map(str, this["sizes"]))]]
    report.section(
        "Profile of random_packing(10^6, seed=1), this code (rtol 1e-6)",
        C.md_table(["stage", "this code"], rows),
        "One fresh process, one repetition (after a cProfile'd call, not shown but in the "
        f"JSON); `uptime` before: {data.get('profile_million_uptime', ['?'])[0]}, after: "
        f"{data.get('profile_million_uptime', ['?', '?'])[-1]}.")
    million = data.get("summary_scale", {}).get("1000000", {}).get("this")
    if million:
        data["where_million"] = where_section(
            report, this, million["exact"], "Where the 10^6 end-to-end exact call goes "
            "(this code)", "the random_packing table")
    data["floor_million"] = floor_section(
        report, this, "The arithmetic floor of 10^6's CG (this code)",
        "The bandwidth is measured with one thread in the same process; the products at "
        "10^6 run on both cores (above THREAD_ENTRIES), so the floor at two threads' "
        "bandwidth would be lower than this one.")


def floor_section(report: C.Report, this: dict, title: str, note: str) -> dict:
    """The floor table of a profile worker's output; returns its summary."""
    floor = this["floor"]
    rows = [[name, f"{value / 2**20:.2f}"] for name, value in floor["parts"].items()]
    bandwidth = floor["bandwidth"]
    rows += [[f"levels: {' / '.join(str(lv['unknowns']) for lv in floor['levels'])} "
              f"(+ coarsest {floor['coarsest_unknowns']} dense)", ""]]
    per = floor["bytes_per_iteration"]
    iterations = this["iterations"]
    cg_time = this["cg_estimate"]
    dram = bandwidth["dram"]["read_gbs"] * 1e9
    cache = bandwidth["working_set"]["read_gbs"] * 1e9
    floor_dram, floor_cache = per * iterations / dram, per * iterations / cache
    floor_two = per * iterations / (bandwidth["dram"].get("read_gbs_two_threads",
                                                          float("nan")) * 1e9)
    report.section(
        title,
        C.md_table(["bytes per CG iteration", "MiB"], rows) + "\n\n" + C.md_table(
            ["", "value"],
            [[f"bandwidth, read (sum) / copy of {bandwidth['dram']['megabytes']:.0f} MiB",
              f"{bandwidth['dram']['read_gbs']:.1f} / {bandwidth['dram']['copy_gbs']:.1f} GB/s"],
             [f"bandwidth, read (sum) / copy of {bandwidth['working_set']['megabytes']:.1f} MiB "
              "(a quarter of the bytes per iteration)",
              f"{bandwidth['working_set']['read_gbs']:.1f} / "
              f"{bandwidth['working_set']['copy_gbs']:.1f} GB/s"],
             ["bytes per iteration x iterations", f"{per / 2**20:.1f} MiB x {iterations} = "
              f"{per * iterations / 2**20:.0f} MiB"],
             ["bandwidth, read (sum) of the large array on two threads",
              f"{bandwidth['dram'].get('read_gbs_two_threads', float('nan')):.1f} GB/s"],
             ["floor at the large-array read bandwidth", C.fmt_s(floor_dram)],
             ["floor at the large-array read bandwidth of two threads", C.fmt_s(floor_two)],
             ["floor at the quarter-size array's read bandwidth", C.fmt_s(floor_cache)],
             ["measured: iterations x (one product + one cycle)", C.fmt_s(cg_time)],
             ["measured / floor (large array; large array, two threads; quarter-size array)",
              f"{cg_time / floor_dram:.2f}; {cg_time / floor_two:.2f}; "
              f"{cg_time / floor_cache:.2f}"]]),
        "Bytes from the `.nbytes` of the arrays the iteration reads and writes: the port-jump "
        "matrix J (data, indices, indptr) twice per product (gather and scatter), the "
        "block-diagonal smoothers (BSR) and every coarse matrix twice per cycle, each "
        "prolongation and restriction once, the dense coarsest factor, and vector passes "
        "counted as stated (4 per product, 8 per level, 13 for the CG and its stopping rule). "
        + note)
    return {"bytes_per_iteration": per, "iterations": iterations, "floor_dram_s": floor_dram,
            "floor_cache_s": floor_cache, "floor_two_threads_s": floor_two, "cg_s": cg_time}


def petsc_table(report: C.Report) -> None:
    data = report.data["petsc"]
    if "skipped" in data:
        report.section("solver=\"petsc\": weak scaling", f"Not measured: {data['skipped']}.")
        return
    rows = []
    base = {}
    for row in data["rows"]:
        out = row["run"]
        sec = out["seconds"]
        base.setdefault(row["law"], sec["total"])
        rows.append([row["law"], row["ranks"], out["n"], C.fmt_s(sec["assembly"]),
                     C.fmt_s(sec["solve"]), C.fmt_s(sec["total"]),
                     f"{sec['total'] / base[row['law']]:.2f}", out["iterations"],
                     C.fmt_s(sec["solve"] / max(out["iterations"], 1)),
                     " / ".join(f"{m:.0f}" for m in out["rss_mb"]), row["loadavg"]])
    report.section(
        "solver=\"petsc\": weak scaling at 10^5 particles per rank, rtol 1e-6 (this code)",
        C.md_table(["model", "ranks", "n", "assembly", "solve", "total", "total / 1 rank",
                    "iterations", "solve per iteration", "peak RSS per rank [MB]",
                    "load average after"], rows),
        "One run each (bench_petsc.run: `mpiexec -n P`, one thread per rank, the slowest "
        "rank's stage times). The exact model goes to PETSc as its assembled block matrix "
        "with GAMG (the affine-aggregation cycle is serial only). Every rank builds the "
        "whole scene (only the CG's linear algebra is distributed), so a 2-rank row does "
        "twice a 1-rank row's set-up on each rank.")


if __name__ == "__main__":
    C.dispatch(main, worker)
