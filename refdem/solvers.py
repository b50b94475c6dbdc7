"""Solvers for the condensed network equations K_uu V_u = I_res (Eq. 8).

All solvers share one interface, :func:`solve`, and return a
:class:`SolverReport`.  Their stopping rule is stated in terms of the
effective conductivity, the quantity the user asked for: an iterative
solver stops when

1. the Hestenes-Stiefel estimate of the energy-norm error,
   ``||e||_K^2 = P(V) - P*`` (P the dissipated power, which the exact
   solution minimises), is below ``rtol`` times the power; and
2. the three measurements of the current, ``I_top``, ``-I_bottom`` and
   ``P / dV``, agree to ``rtol``.

The paper's explicit scheme (Eqs. 10-15) lives in :mod:`refdem.explicit`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse.linalg as spla
from threadpoolctl import threadpool_limits

from .errors import ConvergenceError, InputError, SingularSystemError
from .network import CondensedSystem

__all__ = ["SolverReport", "solve", "SOLVERS", "AUTO_DIRECT_LIMIT", "has_cholmod"]

#: ``solver="auto"`` factorises systems up to this many unknowns; above, it
#: runs Jacobi-preconditioned CG for at most :data:`AUTO_CG_BUDGET`
#: iterations and, if that is not enough (ill-conditioned networks), goes on
#: with AMG-preconditioned CG from where CG stopped (docs/performance.md).
AUTO_DIRECT_LIMIT = 5_000
#: Iteration budget of the first (Jacobi-CG) stage of ``solver="auto"``.
AUTO_CG_BUDGET = 3_000

#: Extra iterations used by the Hestenes-Stiefel error estimate, per
#: preconditioner: the estimate of step k needs steps k..k+d-1, and its
#: neglected tail shrinks like rho^(2d) with rho the contraction per step
#: (~0.9 for Jacobi-CG here, ~0.1-0.2 for AMG-CG; docs/performance.md).
ESTIMATE_DELAY = {"cg": 8, "amg": 3}


@dataclasses.dataclass(frozen=True)
class SolverReport:
    """What a solver did.

    Attributes
    ----------
    x : ndarray
        The unknown potentials V_u [V].
    name : str
        The method used ("direct-cholmod", "direct-superlu", "cg", "amg", "explicit").
    iterations : int
        Iterations (1 for a direct solve, plus refinement steps) [-].
    residual_norm : float
        ``||I_res - K_uu V_u||_2`` [A].
    error_estimate : float
        Estimated relative error of the dissipated power, hence of kappa_eff [-]
        (the direct solvers report the residual-based bound ``|r . x| / P``).
    seconds : float
        Wall time of the solve, set-up included [s].
    converged : bool
        Whether the stopping rule was met.
    history : dict of str to ndarray
        Per-iteration records where the method keeps them.
    """

    x: np.ndarray
    name: str
    iterations: int
    residual_norm: float
    error_estimate: float
    seconds: float
    converged: bool = True
    history: dict = dataclasses.field(default_factory=dict)


def has_cholmod() -> bool:
    """Return whether CHOLMOD (scikit-sparse) is importable."""
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


def _direct(system: CondensedSystem, rtol: float, x0: np.ndarray | None,
            backend: str | None = None) -> SolverReport:
    del rtol, x0
    start = time.perf_counter()
    matrix, rhs = system.matrix, system.rhs
    with threadpool_limits(limits=1, user_api="blas"):
        return _factorise_and_solve(system, matrix, rhs, backend, start)


def _factorise_and_solve(system: CondensedSystem, matrix: Any, rhs: np.ndarray,
                         backend: str | None, start: float) -> SolverReport:
    if backend is None:
        backend = "cholmod" if has_cholmod() else "superlu"
    if backend not in ("cholmod", "superlu"):
        raise InputError(f"unknown direct backend {backend!r}; use 'cholmod' or 'superlu'")
    try:
        if backend == "cholmod":
            from sksparse.cholmod import CholmodError, cholesky

            try:
                factor = cholesky(matrix.tocsc(), ordering_method="default")
            except CholmodError as error:
                raise RuntimeError(str(error)) from error
            apply: Callable[[np.ndarray], np.ndarray] = factor
        else:
            # A symmetric fill-reducing ordering and no pivoting: K_uu is SPD.
            lu = spla.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
            apply = lu.solve
    except RuntimeError as error:
        diagonal = matrix.diagonal()
        raise SingularSystemError(
            f"the conductance matrix K_uu is numerically singular ({error}); the diagonal spans "
            f"{diagonal.min():.3g}..{diagonal.max():.3g} S: float64 cannot resolve this "
            "conductance contrast"
        ) from error
    x = apply(rhs)
    residual = rhs - matrix @ x
    # One step of iterative refinement with the same factor.
    x = x + apply(residual)
    residual = rhs - matrix @ x
    power = system.power(x, residual)
    estimate = abs(float(residual @ x)) / power if power > 0 else np.inf
    return SolverReport(x=x, name=f"direct-{backend}", iterations=2,
                        residual_norm=float(np.linalg.norm(residual)),
                        error_estimate=estimate, seconds=time.perf_counter() - start)


def _smallest_ritz_value(alphas: list[float], betas: list[float]) -> float:
    """Smallest eigenvalue of the Lanczos tridiagonal built from the PCG coefficients."""
    from scipy.linalg import eigvalsh_tridiagonal

    a = np.asarray(alphas)
    b = np.asarray(betas[: len(alphas) - 1])
    diagonal = 1.0 / a
    diagonal[1:] += b / a[:-1]
    off = np.sqrt(b) / a[:-1]
    if a.size == 1:
        return float(diagonal[0])
    return float(eigvalsh_tridiagonal(diagonal, off, select="i", select_range=(0, 0),
                                      lapack_driver="stebz")[0])


def _pcg(system: CondensedSystem, rtol: float, x0: np.ndarray | None,
         preconditioner: Callable[[np.ndarray], np.ndarray], name: str, max_iterations: int,
         start: float) -> SolverReport:
    """Preconditioned CG with the stopping rule of the module docstring.

    The energy error ``||e_k||_K^2 = P(x_k) - P*`` is estimated from below by
    the Hestenes-Stiefel sum over the next ``d`` steps and from above by
    ``r_k . z_k / theta_min``, with theta_min the smallest Ritz value of the
    preconditioned operator (which approaches lambda_min from above, so this
    bound holds once the extreme Ritz value has converged); the rule uses the
    larger of the two.  The upper bound costs a tridiagonal eigenvalue, so it
    is computed only at iterations where the lower estimate and the current
    mismatch already meet ``rtol``; the history's ``energy_error_estimate``
    is the lower estimate elsewhere.
    """
    matrix, rhs = system.matrix, system.rhs
    x = np.zeros_like(rhs) if x0 is None else np.array(x0, dtype=float)
    r = rhs - matrix @ x
    z = preconditioner(r)
    p = z.copy()
    gamma = float(r @ z)
    # alpha_k * gamma_k is the decrease of ||e||_K^2 at step k (Hestenes-Stiefel).
    decrease: list[float] = []
    alphas: list[float] = []
    betas: list[float] = []
    gammas: list[float] = []
    powers: list[float] = []
    estimates: list[float] = []
    mismatches: list[float] = []
    residuals: list[float] = []
    dv = system.voltage
    delay = ESTIMATE_DELAY[name]
    converged = False
    iteration = 0
    estimate = np.inf
    with threadpool_limits(limits=1, user_api="blas"):
        while iteration < max_iterations:
            power = system.power(x, r)
            powers.append(power)
            gammas.append(gamma)
            residuals.append(float(np.linalg.norm(r)))
            i_top, i_bottom = system.electrode_currents(x)
            i_energy = power / dv
            mismatch = max(abs(i_top + i_bottom), abs(i_top - i_energy),
                           abs(-i_bottom - i_energy)) / abs(i_energy) if power > 0 else np.inf
            mismatches.append(mismatch)
            if iteration >= delay and powers[iteration - delay] > 0:
                lag = iteration - delay
                estimate = sum(decrease[lag:iteration]) / powers[lag]
                # The upper bound needs a tridiagonal eigenvalue: only where it can stop.
                if estimate <= rtol and mismatch <= rtol:
                    above = gammas[lag] / _smallest_ritz_value(alphas, betas) / powers[lag]
                    estimate = max(estimate, above)
            estimates.append(estimate)
            if gamma == 0.0 or (estimate <= rtol and mismatch <= rtol):
                converged = mismatch <= rtol
                break
            q = matrix @ p
            curvature = float(p @ q)
            if not curvature > 0:
                break
            alpha = gamma / curvature
            decrease.append(alpha * gamma)
            alphas.append(alpha)
            x += alpha * p
            r -= alpha * q
            z = preconditioner(r)
            gamma_new = float(r @ z)
            if not gamma_new >= 0:
                break
            betas.append(gamma_new / gamma)
            p *= gamma_new / gamma
            p += z
            gamma = gamma_new
            iteration += 1
    # Replace the recursive residual by the true one for the report.
    r = rhs - matrix @ x
    history = {
        "power": np.array(powers),
        "energy_error_estimate": np.array(estimates),
        "current_mismatch": np.array(mismatches),
        "residual_norm": np.array(residuals),
    }
    report = SolverReport(x=x, name=name, iterations=iteration,
                          residual_norm=float(np.linalg.norm(r)), error_estimate=float(estimate),
                          seconds=time.perf_counter() - start, converged=converged,
                          history=history)
    if not converged:
        error = ConvergenceError(
            f"{name} did not meet rtol={rtol:g} after {iteration} iterations "
            f"(energy error estimate {estimate:.3g}, current mismatch {mismatches[-1]:.3g}); "
            "raise max_iterations or rtol, or use solver='direct'"
        )
        error.report = report  # type: ignore[attr-defined]
        raise error
    return report


def _jacobi(system: CondensedSystem, rtol: float, x0: np.ndarray | None,
            max_iterations: int | None = None) -> SolverReport:
    start = time.perf_counter()
    inverse_diagonal = 1.0 / system.matrix.diagonal()

    def preconditioner(r: np.ndarray) -> np.ndarray:
        return inverse_diagonal * r

    budget = max_iterations or max(1000, 20 * system.rhs.size)
    return _pcg(system, rtol, x0, preconditioner, "cg", budget, start)


def _amg(system: CondensedSystem, rtol: float, x0: np.ndarray | None,
         max_iterations: int | None = None) -> SolverReport:
    import pyamg

    start = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        hierarchy = pyamg.smoothed_aggregation_solver(
            system.matrix, symmetry="symmetric", max_coarse=500,
        )
    cycle = hierarchy.aspreconditioner(cycle="V")
    budget = max_iterations or max(500, system.rhs.size)
    return _pcg(system, rtol, x0, cycle.matvec, "amg", budget, start)


def _auto_iterative(system: CondensedSystem, rtol: float, x0: np.ndarray | None,
                    max_iterations: int | None) -> SolverReport:
    start = time.perf_counter()
    try:
        return _jacobi(system, rtol, x0, min(AUTO_CG_BUDGET, max_iterations or AUTO_CG_BUDGET))
    except ConvergenceError as error:
        partial = error.report  # type: ignore[attr-defined]
    report = _amg(system, rtol, partial.x, max_iterations)
    return dataclasses.replace(report, name="cg+amg",
                               iterations=partial.iterations + report.iterations,
                               seconds=time.perf_counter() - start)


SOLVERS: dict[str, Callable[..., SolverReport]] = {
    "direct": _direct,
    "cg": _jacobi,
    "amg": _amg,
}


def solve(system: CondensedSystem, *, method: str = "auto", rtol: float = 1e-10,
          x0: np.ndarray | None = None, max_iterations: int | None = None) -> SolverReport:
    """Solve K_uu V_u = I_res.

    Parameters
    ----------
    system : CondensedSystem
        The condensed network (see :func:`refdem.network.condense`).
    method : {"auto", "direct", "direct-cholmod", "direct-superlu", "cg", "amg"}
        "direct": sparse Cholesky (CHOLMOD, if scikit-sparse is installed)
        or SuperLU with a symmetric minimum-degree ordering ("direct-cholmod"
        and "direct-superlu" choose one); "cg": CG with
        Jacobi preconditioning; "amg": CG preconditioned by a pyamg
        smoothed-aggregation V-cycle; "auto": direct up to
        :data:`AUTO_DIRECT_LIMIT` unknowns, else "cg", continued by "amg"
        if CG needs more than :data:`AUTO_CG_BUDGET` iterations.
    rtol : float
        Target relative accuracy of the effective conductivity [-]
        (iterative solvers; the direct ones are exact to round-off).
    x0 : ndarray, optional
        Starting guess for the iterative solvers (warm start) [V].
    max_iterations : int, optional
        Iteration budget of the iterative solvers [-].

    Returns
    -------
    SolverReport

    Raises
    ------
    ConvergenceError
        If an iterative solver exhausts its budget.
    """
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise InputError(f"rtol must lie in (0, 1), got {rtol}")
    if method == "auto":
        if system.rhs.size <= AUTO_DIRECT_LIMIT:
            method = "direct"
        else:
            return _auto_iterative(system, rtol, x0, max_iterations)
    backend = None
    if method in ("direct-cholmod", "direct-superlu"):
        method, backend = method.split("-")
    if method not in SOLVERS:
        raise InputError(f"unknown solver {method!r}; use 'auto', {', '.join(map(repr, SOLVERS))}"
                         " or 'explicit'")
    if system.rhs.size == 0:
        return SolverReport(x=np.zeros(0), name=method, iterations=0, residual_norm=0.0,
                            error_estimate=0.0, seconds=0.0)
    if x0 is not None and np.shape(x0) != system.rhs.shape:
        raise InputError(f"x0 must have shape {system.rhs.shape}, got {np.shape(x0)}")
    if method == "direct":
        return _direct(system, rtol, x0, backend)
    return SOLVERS[method](system, rtol, x0, max_iterations)

