"""refdem end to end against OpenPNM's solves alone, on the same networks (issue 11's peer).

For ``refdem.gallery.random_packing(n, seed=1)``:

* refdem: ``refdem.effective_conductivity(packing, solver="auto", rtol=1e-6)`` end to end
  (contacts, necks, network, solve) in a fresh process, median of 3;
* the same network handed to OpenPNM 3.6 ``OhmicConduction``: the branches that carry current
  (refdem's reduction), refdem's conductances and electrodes, potentials ``dV`` and 0 as
  value boundary conditions, ``alg.run()`` alone timed for each OpenPNM solver (PARDISO,
  scipy CG with OpenPNM's default tolerance and an unbounded budget, pyamg Ruge-Stuben;
  scipy's spsolve below 2 x 10^5 only), one BLAS thread, in a fresh process each;
* the current into the top electrode from both against a tight refdem solve.

OpenPNM is an optional extra (``pip install 'refdem[peer]'``); it may live in another
interpreter: ``--peer-python /path/to/python`` (default: this one).

Usage::

    python bench/bench_peer.py [--quick] [--peer-python PY]

Writes ``bench/results/bench_peer[_quick].json`` (and ``.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _common as C  # noqa: N812  (puts the repository root on sys.path)

SEED = 1
PEER_SOLVERS = ("PardisoSpsolve", "ScipyCG", "PyamgRugeStubenSolver", "ScipySpsolve")
SPSOLVE_LIMIT = 200_000
PARDISO_LIMIT = 1_000_000


# --------------------------------------------------------------------------
# workers


def refdem_worker(argv: list[str]) -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--worker", required=True)
    parser.add_argument("--n", type=int, required=True)
    parser.add_argument("--rtol", type=float, required=True)
    parser.add_argument("--solver", default="auto")
    parser.add_argument("--dump", default=None)
    args = parser.parse_args(argv)
    import numpy as np

    import refdem

    packing = refdem.gallery.random_packing(args.n, seed=SEED)
    start, cpu = time.perf_counter(), time.process_time()
    result = refdem.effective_conductivity(packing, conductivity=C.KAPPA, solver=args.solver,
                                           rtol=args.rtol)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    if args.dump:
        solution = result.solution
        branches = solution.reduction.branches
        pairs = solution.network.pairs[branches]
        nodes, conns = np.unique(pairs, return_inverse=True)
        conns = conns.reshape(-1, 2)
        where = np.full(packing.n, -1)
        where[nodes] = np.arange(nodes.size)
        top = where[solution.top]
        bottom = where[solution.bottom]
        np.savez(args.dump, coords=packing.centers[nodes], conns=conns,
                 conductances=solution.network.conductances[branches],
                 top=top[top >= 0], bottom=bottom[bottom >= 0], voltage=solution.voltage)
    C.emit({"n": packing.n, "wall": wall, "cpu": cpu, "value": result.value,
            "current_top": result.current_top, "current": result.current,
            "seconds": dict(result.seconds), "solver": result.solver.name,
            "iterations": result.solver.iterations, "rss_mb": C.peak_rss_mb()})


PEER_WORKER = r"""
import json, sys, time, warnings
import numpy as np
warnings.simplefilter("ignore")
from threadpoolctl import threadpool_limits
import openpnm as op
path, solver_name = sys.argv[1], sys.argv[2]
data = np.load(path)
pn = op.network.Network(coords=data["coords"], conns=data["conns"])
phase = op.phase.Phase(network=pn)
phase["throat.electrical_conductance"] = data["conductances"]
alg = op.algorithms.OhmicConduction(network=pn, phase=phase)
alg.set_value_BC(pores=data["top"], values=float(data["voltage"]))
alg.set_value_BC(pores=data["bottom"], values=0.0)
kwargs = {"maxiter": 10**7} if solver_name == "ScipyCG" else {}
solver = getattr(op.solvers, solver_name)(**kwargs)
with threadpool_limits(limits=1):
    start, cpu = time.perf_counter(), time.process_time()
    alg.run(solver=solver)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
current = float(alg.rate(pores=data["top"])[0])
rss = 0.0
for line in open("/proc/self/status"):
    if line.startswith("VmHWM:"):
        rss = int(line.split()[1]) / 1024.0
print(json.dumps({"solver": solver_name, "wall": wall, "cpu": cpu, "current_top": current,
                  "openpnm": op.__version__, "rss_mb": rss}))
"""


def _run(command: list[str], timeout: float, env: dict | None = None) -> dict:
    full = dict(os.environ, PYTHONPATH=str(C.LIBRARY) + os.pathsep + os.environ.get("PYTHONPATH", ""),
                OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    full.update(env or {})
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=full,
                              cwd=str(C.ROOT))
    except subprocess.TimeoutExpired:
        return {"timeout": timeout}
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-3:]}
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    return json.loads(lines[-1])


# --------------------------------------------------------------------------
# main


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--peer-python", default=sys.executable)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    report = C.Report("bench_peer", argv)
    report.data["machine"] = C.machine_info()
    report.section("Machine", C.machine_table(report.data["machine"]))
    sizes = (20_000,) if args.quick else (200_000, 1_000_000)
    here = str(Path(__file__))
    rows, data = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        worker = Path(tmp) / "peer_worker.py"
        worker.write_text(PEER_WORKER)
        for n in sizes:
            dump = str(Path(tmp) / f"network_{n}.npz")
            reference = _run([sys.executable, here, "--worker", "refdem", "--n", str(n),
                              "--rtol", "1e-12", "--solver", "amg", "--dump", dump], 3600)
            runs = [_run([sys.executable, here, "--worker", "refdem", "--n", str(n), "--rtol",
                          "1e-6"], 3600) for _ in range(args.repeats)]
            if any("wall" not in r for r in [reference, *runs]):
                raise RuntimeError(f"refdem worker failed: {reference} {runs}")
            exact = reference["current_top"]
            walls = [r["wall"] for r in runs]
            refdem_wall = C.median(walls)
            entry = {"reference": reference, "refdem": runs, "peer": {}}
            rows.append([n, "refdem end to end (auto, rtol 1e-6)", C.fmt_s(refdem_wall),
                         C.spread(walls), C.fmt_s(C.median([r["cpu"] for r in runs])),
                         C.fmt_e(abs(C.median([r["current"] for r in runs]) / exact - 1)),
                         f"{C.median([r['rss_mb'] for r in runs]):.0f}", "1.00"])
            print(f"[{time.strftime('%H:%M:%S')}] refdem n={n}: {walls}", file=sys.stderr, flush=True)
            for name in PEER_SOLVERS:
                if (name == "ScipySpsolve" and n >= SPSOLVE_LIMIT) or (
                        name == "PardisoSpsolve" and n > PARDISO_LIMIT):
                    continue
                peer = _run([args.peer_python, str(worker), dump, name], 3600)
                entry["peer"][name] = peer
                print(f"[{time.strftime('%H:%M:%S')}] openpnm {name} n={n}: {peer}",
                      file=sys.stderr, flush=True)
                if "wall" not in peer:
                    rows.append([n, f"OpenPNM {name}, run() alone", "failed", "-", "-", "-",
                                 "-", str(peer)[:60]])
                    continue
                rows.append([n, f"OpenPNM {peer['openpnm']} {name}, run() alone",
                             C.fmt_s(peer["wall"]), "(1 run)", C.fmt_s(peer["cpu"]),
                             C.fmt_e(abs(peer["current_top"] / exact - 1)),
                             f"{peer['rss_mb']:.0f}", f"{peer['wall'] / refdem_wall:.2f}"])
            fastest = min((p["wall"] for p in entry["peer"].values() if "wall" in p), default=None)
            entry["fastest_peer_over_refdem"] = fastest / refdem_wall if fastest else None
            data[n] = entry
    report.data["sizes"] = data
    ratio = {n: e["fastest_peer_over_refdem"] for n, e in data.items()}
    report.section(
        "refdem end to end against OpenPNM's solve alone (same networks)",
        C.md_table(["n", "what", "wall (median)", "min-max", "CPU", "error of the current vs "
                    "tight refdem", "peak RSS [MB]", "wall / refdem end to end"], rows),
        "refdem: the whole pipeline from the packing (fresh process each; median of "
        f"{args.repeats}); OpenPNM: only `OhmicConduction.run()` on the network refdem built "
        "(the branches that carry current, refdem's conductances and electrodes), one BLAS/MKL "
        "thread, one fresh process per solver. Fastest OpenPNM solve / refdem end to end: "
        + ", ".join(f"{n}: {r:.2f}x" if r else f"{n}: -" for n, r in ratio.items())
        + " (issue 11's target: >= 3x at 10^6). Peak RSS of the OpenPNM process includes "
          "building its network.")
    report.save(args.quick)


if __name__ == "__main__":
    C.dispatch(main, refdem_worker)
