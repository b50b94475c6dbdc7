"""The solver registry: every method that solves a condensed system, by name.

Every method takes a :class:`Problem` (the system, its electrode forms and
the accuracy asked for) and returns a :class:`SolverReport`; :data:`SOLVERS`
maps the documented names to them, and :func:`refdem.solve` is the one
dispatch for networks (the paper's explicit scheme, :mod:`.explicit`,
included).  The iterative methods are the one CG loop of :mod:`.krylov` with
refdem's stopping rule in the quantity the user asked for: it stops when

1. the energy-norm error ``||e||_K^2 = P(V) - P*`` (P the dissipated power,
   which the exact solution minimises), estimated from below and bounded
   from above, is below ``rtol`` times the power; and
2. the three measurements of the current, ``I_top``, ``-I_bottom`` and
   ``P / dV``, agree to ``rtol``

(the forms that measure them: :mod:`.forms`); the direct methods factorise
once (:mod:`.direct`) and refine one step.
"""

from __future__ import annotations

import dataclasses
import functools
import time
import types
from collections.abc import Callable, Mapping

import numpy as np
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from ..errors import ConvergenceError, InputError, SingularSystemError
from ..network.graph import LinearSystem
from ..parallel import one_blas_thread, row_block_matvec
from . import distributed
from .direct import factorise, has_cholmod
from .forms import ElectrodeForms
from .krylov import BLAS, ESTIMATE_DELAY, EnergyRule, cg
from .problem import Problem, SolverReport

__all__ = ["SolverReport", "Problem", "SOLVERS", "AUTO_DIRECT_LIMIT", "AUTO_AGGREGATION_LIMIT",
           "ESTIMATE_DELAY"]

#: ``solver="auto"`` factorises systems up to this many unknowns; above, it
#: runs Jacobi-preconditioned CG for at most :data:`AUTO_CG_BUDGET`
#: iterations (from :data:`AUTO_AGGREGATION_LIMIT` unknowns on, CG with the
#: aggregation V-cycle for at most :data:`AUTO_AGGREGATION_BUDGET`) and, if
#: that is not enough (ill-conditioned networks), goes on with AMG-preconditioned
#: CG from where it stopped (docs/performance.md).
AUTO_DIRECT_LIMIT = 5_000
#: Unit round-off of float64 [-].
EPS = float(np.finfo(float).eps)
#: Iteration budget of the first (Jacobi-CG) stage of ``solver="auto"``.
AUTO_CG_BUDGET = 3_000
#: From this many unknowns on, ``solver="auto"`` starts with "aggregation", not "cg".
AUTO_AGGREGATION_LIMIT = 10_000
#: Iteration budget of the first ("aggregation") stage of ``solver="auto"``.
AUTO_AGGREGATION_BUDGET = 500



def _direct(problem: Problem, backend: str = "auto") -> SolverReport:
    start = time.perf_counter()
    if backend == "cholmod" and not has_cholmod():
        raise InputError("solver 'direct-cholmod' needs scikit-sparse (pip install "
                         "'refdem[cholmod]'); use 'direct' or 'direct-superlu'")
    with threadpool_limits(limits=1, user_api="blas"):
        return _factorise_and_solve(problem, backend, start)


def _factorise_and_solve(problem: Problem, backend: str, start: float) -> SolverReport:
    matrix, rhs = problem.system.matrix, problem.system.rhs
    try:
        apply, backend = factorise(matrix, backend)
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
    power = problem.forms.power(x, residual)
    estimate = abs(float(residual @ x)) / power if power > 0 else np.inf
    magnitude = np.abs(x)
    if problem.m_matrix:
        # |K_uu| |x| = 2 D |x| - K_uu |x| (positive diagonal D, non-positive off-diagonal).
        scale = 2.0 * matrix.diagonal() * magnitude - matrix @ magnitude + np.abs(rhs)
    else:
        scale = abs(matrix) @ magnitude + np.abs(rhs)
    # eps max_i (A^-1 (|A| |x| + |b|))_i: a bound where A^-1 >= 0 (a Stieltjes matrix), a
    # first-order estimate otherwise.
    bound = EPS * float(np.max(np.abs(apply(scale)), initial=0.0))
    return SolverReport(x=x, name=f"direct-{backend}", iterations=2,
                        residual_norm=float(np.linalg.norm(residual)),
                        error_estimate=estimate, seconds=time.perf_counter() - start,
                        potential_roundoff=bound)


def _pcg(problem: Problem, preconditioner: Callable[[np.ndarray], np.ndarray] | None, name: str,
         max_iterations: int, start: float, x0: np.ndarray | None,
         matvec: Callable[[np.ndarray, np.ndarray], None] | None = None,
         product: np.ndarray | None = None) -> SolverReport:
    """Preconditioned CG (:func:`refdem.solvers.krylov.cg`) with refdem's stopping rule.

    The rule is :class:`refdem.solvers.krylov.EnergyRule` on the problem's
    forms, with the look-ahead :data:`ESTIMATE_DELAY` of the preconditioner.
    ``preconditioner=None`` is Jacobi, run as CG on the symmetrically scaled
    system ``S K S y = S I_res`` with ``S = diag(K)^{-1/2}`` and ``x = S y``
    (the same iterates in exact arithmetic, one vector pass fewer), with the
    mat-vec on every thread (:func:`refdem.parallel.row_block_matvec`) and
    the updates in place.  ``matvec(x, out)`` is a product with the matrix
    already split into row blocks (a preconditioner's, shared); by default
    the CG splits its own.  ``product`` is the buffer of ``A p`` (default a
    new one): its contents are dead from the residual's update to the next
    product, so a preconditioner may use it as its work vector.

    Raises
    ------
    ConvergenceError
        If the rule is not met within ``max_iterations``; its ``report``
        holds the last iterate and the history.
    """
    with one_blas_thread():
        system, forms, rtol = problem.system, problem.forms, problem.rtol
        scale = None
        if preconditioner is None:
            scale = 1.0 / np.sqrt(system.matrix.diagonal())
            system, forms = _scaled(system, forms, scale)
        matrix, rhs = system.matrix, system.rhs
        if matvec is None or scale is not None:
            matvec = row_block_matvec(matrix)
        if x0 is None:
            x = np.zeros_like(rhs)
        else:
            x = np.array(x0, dtype=float)
            if scale is not None:
                x /= scale
        product = np.empty_like(rhs) if product is None else product

        def apply(p: np.ndarray) -> np.ndarray:
            matvec(p, product)
            return product

        rule = EnergyRule(forms, rtol, ESTIMATE_DELAY[name])
        run = cg(apply, rhs, x, rule=rule, max_iterations=max_iterations,
                 precondition=preconditioner, ops=BLAS, residual=rhs - matrix @ x)
        if scale is not None:
            x *= scale
        # The true residual of the original system for the report (unscaled: with the CG's
        # own products, into its product's buffer, the same numbers as matrix @ x)
        if scale is None:
            matvec(x, product)
            r = np.subtract(problem.system.rhs, product, out=product)
        else:
            r = problem.system.rhs - problem.system.matrix @ x
    report = SolverReport(x=x, name=name, iterations=run.state.iteration,
                          residual_norm=float(np.linalg.norm(r)),
                          error_estimate=float(rule.estimate),
                          seconds=time.perf_counter() - start, converged=run.converged,
                          history=rule.history)
    if not run.converged:
        raise ConvergenceError(
            f"{name} did not meet rtol={rtol:g} after {run.state.iteration} iterations "
            f"(energy error estimate {rule.estimate:.3g}, current mismatch {rule.mismatch:.3g}); "
            "raise max_iterations or rtol, or use solver='direct'", report)
    return report


def _scaled(system: LinearSystem, forms: ElectrodeForms,
            scale: np.ndarray) -> tuple[LinearSystem, ElectrodeForms]:
    """The system ``S K S y = S I_res`` and forms in ``y = x / S`` (``S = scale`` diagonal).

    Power and currents are the same numbers: ``x.I_res = y.(S I_res)`` and
    ``x.r = y.(S r)``; the electrode weights take the factor ``S``.
    """
    matrix = system.matrix.tocsr()
    rows = np.repeat(np.arange(matrix.shape[0]), np.diff(matrix.indptr))
    data = matrix.data * scale[rows] * scale[matrix.indices]
    scaled_matrix = sp.csr_matrix((data, matrix.indices, matrix.indptr), shape=matrix.shape)
    scaled_system = dataclasses.replace(system, matrix=scaled_matrix, rhs=system.rhs * scale)
    return scaled_system, forms.scaled(scaled_system, scale)


def _jacobi(problem: Problem, max_iterations: int | None = None,
            x0: np.ndarray | None = None) -> SolverReport:
    start = time.perf_counter()
    budget = max_iterations or problem.max_iterations or max(1000, 20 * problem.system.rhs.size)
    return _pcg(problem, None, "cg", budget, start, problem.x0 if x0 is None else x0)


def _amg(problem: Problem, x0: np.ndarray | None = None) -> SolverReport:
    import pyamg

    start = time.perf_counter()
    with one_blas_thread():
        hierarchy = pyamg.smoothed_aggregation_solver(
            problem.system.matrix, symmetry="symmetric", max_coarse=500,
        )
    cycle = hierarchy.aspreconditioner(cycle="V")
    budget = problem.max_iterations or max(500, problem.system.rhs.size)
    return _pcg(problem, cycle.matvec, "amg", budget, start, problem.x0 if x0 is None else x0)


def _aggregation(problem: Problem, max_iterations: int | None = None,
                 x0: np.ndarray | None = None) -> SolverReport:
    from .aggregation import AggregationCycle

    start = time.perf_counter()
    with one_blas_thread():
        cycle = AggregationCycle(problem.system.matrix)
    budget = max_iterations or problem.max_iterations or max(500, problem.system.rhs.size)
    return _pcg(problem, cycle, "aggregation", budget, start, problem.x0 if x0 is None else x0,
                matvec=cycle.matvec)


def _auto(problem: Problem) -> SolverReport:
    size = problem.system.rhs.size
    if size <= AUTO_DIRECT_LIMIT:
        return _direct(problem)
    start = time.perf_counter()
    first, budget = ((_aggregation, AUTO_AGGREGATION_BUDGET) if size >= AUTO_AGGREGATION_LIMIT
                     else (_jacobi, AUTO_CG_BUDGET))
    try:
        return first(problem, min(budget, problem.max_iterations or budget))
    except ConvergenceError as error:
        partial = error.report
    report = _amg(problem, partial.x)
    return dataclasses.replace(report, name=f"{partial.name}+amg",
                               iterations=partial.iterations + report.iterations,
                               seconds=time.perf_counter() - start)


#: The linear solvers by name (:func:`refdem.solve` adds ``"explicit"``):
#: "direct": sparse Cholesky (CHOLMOD, if scikit-sparse is installed) or SuperLU
#: with a symmetric minimum-degree ordering ("direct-cholmod" and
#: "direct-superlu" choose one); "cg": CG with Jacobi preconditioning; "amg": CG
#: preconditioned by a pyamg smoothed-aggregation V-cycle; "aggregation": CG
#: preconditioned by the unsmoothed-aggregation V-cycle of :mod:`refdem.aggregation`
#: (cheap set-up); "auto": direct up to :data:`AUTO_DIRECT_LIMIT` unknowns, else
#: "cg" (from :data:`AUTO_AGGREGATION_LIMIT` unknowns on "aggregation"), continued
#: by "amg" if that needs more than :data:`AUTO_CG_BUDGET` (:data:`AUTO_AGGREGATION_BUDGET`)
#: iterations; "petsc": CG on MPI ranks with PETSc (:mod:`refdem.solvers.distributed`).
SOLVERS: Mapping[str, Callable[[Problem], SolverReport]] = types.MappingProxyType({
    "auto": _auto,
    "direct": _direct,
    "direct-cholmod": functools.partial(_direct, backend="cholmod"),
    "direct-superlu": functools.partial(_direct, backend="superlu"),
    "cg": _jacobi,
    "amg": _amg,
    "aggregation": _aggregation,
    "petsc": distributed.solve,
})
