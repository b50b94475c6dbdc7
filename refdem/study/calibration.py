"""Calibration of the grain-boundary layer (Eq. 26): one parameter, eps / delta_gb.

The grain-boundary conductance ``K_c = eps kappa pi a^2 / delta_gb`` depends
on the ratio ``lam = eps / delta_gb`` [1/m] only.  :func:`calibrate` finds the
ratio that matches a measured kappa_eff on one sample (Brent's method, with
the sensitivity d ln lam / d ln kappa); :func:`ratio_curve` tabulates
kappa_eff(lam) on a range as a Chebyshev interpolant in ``log lam`` from
exact, warm-started solves, so that a (delta_gb, eps) map
(:func:`calibration_map`) costs a handful of solves instead of one per point.
Every function takes a :class:`~refdem.effective.Scene`: contacts, necks and
electrodes are computed once.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from scipy import optimize

from ..data.experiment import BULK_CONDUCTIVITY
from ..errors import ConvergenceError, InputError
from ..models.base import Model
from ..models.conductance import GrainBoundary
from ..models.registry import resolve
from ..models.results import Effective
from ..models.scene import Scene

__all__ = [
    "BULK_CONDUCTIVITY",
    "Calibration",
    "MAP_FACTORS",
    "MAP_THICKNESSES",
    "PAPER_EPS",
    "PAPER_THICKNESS",
    "RTOL",
    "RatioCurve",
    "calibrate",
    "calibration_map",
    "check_estimator",
    "kappa_at_ratio",
    "measured",
    "ratio_curve",
]

#: The paper's chosen pair on the calibration map (section 4.3): eps [-], delta_gb [m].
PAPER_EPS = 0.16
PAPER_THICKNESS = 0.23e-6
#: The paper's parametric study (Fig. 9): delta_gb 0.1-0.3 um, eps 0.1-0.5.
MAP_THICKNESSES = (0.1e-6, 0.3e-6)
MAP_FACTORS = (0.1, 0.5)
#: Target relative accuracy of every kappa_eff in the study (refdem.paper).
RTOL = 1e-10


def check_estimator(estimator: str) -> str:
    """``estimator`` if it names a kappa of :class:`~refdem.models.results.Effective`, else InputError."""
    if estimator not in ("value", "value_interior"):
        raise InputError(f"estimator must be 'value' (electrode to electrode) or "
                         f"'value_interior' (the interior estimator), got {estimator!r}")
    return estimator


def measured(result: Effective, estimator: str) -> float:
    """The kappa of ``result`` named by ``estimator`` ("value" or "value_interior") [S/m].

    Raises
    ------
    InputError
        For another name, or an interior value that is not finite (too few particles
        in the window).
    """
    value = float(getattr(result, check_estimator(estimator)))
    if not math.isfinite(value):
        raise InputError(f"the {estimator} of this solve is not finite (too few conducting "
                         "particles in the interior window?)")
    return value


def kappa_at_ratio(scene: Scene, ratio: float | None, *, conductivity: float = BULK_CONDUCTIVITY,
                   particle_law: str | Model = "hemisphere", x0: np.ndarray | None = None,
                   rtol: float = RTOL, solver: str | None = None) -> Effective:
    """kappa_eff of ``scene`` with the grain-boundary ratio ``eps / delta_gb`` [1/m] (None: none).

    ``solver=None`` is the model's warm-startable iterative method
    (:attr:`refdem.models.Model.sweep_method`: Jacobi-CG for the networks,
    affine-aggregation CG for the exact multicontact model).
    """
    if ratio is not None and not (math.isfinite(ratio) and ratio > 0):
        raise InputError(f"eps / delta_gb must be finite and > 0 [1/m], got {ratio!r}")
    model = resolve(particle_law)
    return model.effective_conductivity(
        scene, conductivity=conductivity,
        grain_boundary=None if ratio is None else GrainBoundary.from_ratio(ratio),
        solver=model.sweep_method if solver is None else solver, rtol=rtol, x0=x0)


@dataclasses.dataclass(frozen=True)
class RatioCurve:
    """kappa_eff as a function of ``lam = eps / delta_gb`` on ``[low, high]`` for one scene.

    A Chebyshev interpolant in ``log lam`` through exact solves at its nodes;
    ``check_error`` is its largest relative error at the check points
    (exact solves between the nodes).
    """

    low: float
    high: float
    nodes: np.ndarray  # lam at the Chebyshev nodes [1/m]
    values: np.ndarray  # kappa_eff there [S/m]
    check_ratios: np.ndarray
    check_error: float
    solves: int
    seconds: float

    def __call__(self, ratio: float | np.ndarray) -> np.ndarray:
        """Interpolated kappa_eff [S/m] at ``ratio`` [1/m] inside ``[low, high]``."""
        lam = np.asarray(ratio, dtype=float)
        if np.any(lam < self.low * (1 - 1e-12)) or np.any(lam > self.high * (1 + 1e-12)):
            raise InputError(f"eps / delta_gb outside the curve's range [{self.low:.4g}, "
                             f"{self.high:.4g}] 1/m")
        return _barycentric(self._t(self.nodes), self.values, self._t(lam))

    def _t(self, lam: np.ndarray) -> np.ndarray:
        a, b = math.log(self.low), math.log(self.high)
        return (2.0 * np.log(lam) - a - b) / (b - a)


def _chebyshev_points(m: int) -> np.ndarray:
    """Chebyshev points of the second kind on [-1, 1], ascending."""
    return -np.cos(np.pi * np.arange(m) / (m - 1))


def _barycentric(t_nodes: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Barycentric interpolation at Chebyshev points of the second kind (Berrut-Trefethen)."""
    m = t_nodes.size
    weights = np.ones(m)
    weights[1::2] = -1.0
    weights[0] *= 0.5
    weights[-1] *= 0.5
    t = np.atleast_1d(t)
    diff = t[:, None] - t_nodes[None, :]
    exact = diff == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        w = weights / diff
        result = (w @ values) / w.sum(axis=1)
    hit = exact.any(axis=1)
    result[hit] = values[np.argmax(exact[hit], axis=1)]
    return result


def ratio_curve(scene: Scene, low: float, high: float, *, tolerance: float = 1e-6,
                rtol: float = 1e-8, conductivity: float = BULK_CONDUCTIVITY,
                particle_law: str | Model = "hemisphere", start_nodes: int = 9, max_nodes: int = 65,
                x0: np.ndarray | None = None, estimator: str = "value") -> RatioCurve:
    """Build the :class:`RatioCurve` of ``scene``, refining until the check error <= tolerance.

    Each node is an exact solve to ``rtol`` (kept well below ``tolerance``),
    warm-started from its neighbour's states (:attr:`refdem.Effective.states`: the
    potentials, and the exact model's body fields; the first from ``x0`` if given).
    ``estimator`` is the :class:`~refdem.models.results.Effective` field
    tabulated: ``"value"`` (electrode to electrode) or ``"value_interior"``.

    The nodes of a Chebyshev grid of ``m`` points are reused by the grid of
    ``2m - 1``; the check points are the midpoints (in the Chebyshev angle) of
    the current grid, which are the new nodes of the next one, so no solve is
    wasted.  Raises :class:`InputError` for a bad range and
    :class:`~refdem.errors.ConvergenceError` if ``max_nodes`` is not enough.
    """
    if not (0 < low < high and math.isfinite(high)):
        raise InputError(f"need 0 < low < high for the ratio range, got {low!r}, {high!r}")
    start = time.perf_counter()
    particle_law = resolve(particle_law)
    a, b = math.log(low), math.log(high)
    cache: dict[float, float] = {}
    guess = x0

    def kappa(t: float) -> float:
        nonlocal guess
        if t not in cache:
            lam = math.exp(0.5 * (a + b) + 0.5 * (b - a) * t)
            result = kappa_at_ratio(scene, lam, conductivity=conductivity,
                                    particle_law=particle_law, x0=guess, rtol=rtol)
            guess = result.states
            cache[t] = measured(result, estimator)
        return cache[t]

    m = start_nodes
    while True:
        t_nodes = _chebyshev_points(m)
        # midpoints in angle: the nodes the next grid adds
        t_check = -np.cos(np.pi * (np.arange(m - 1) + 0.5) / (m - 1))
        # solve in ascending order, so that each warm start comes from a neighbour
        for t in sorted(set(map(float, t_nodes)) | set(map(float, t_check))):
            kappa(t)
        values = np.array([kappa(float(t)) for t in t_nodes])
        exact = np.array([kappa(float(t)) for t in t_check])
        error = float(np.max(np.abs(_barycentric(t_nodes, values, t_check) / exact - 1.0)))
        if error <= tolerance or 2 * m - 1 > max_nodes:
            break
        m = 2 * m - 1
    if error > tolerance:
        raise ConvergenceError(f"kappa(eps/delta) interpolant error {error:.2e} > {tolerance:.1e} "
                               f"with {m} nodes")
    return RatioCurve(low, high, np.exp(0.5 * (a + b) + 0.5 * (b - a) * t_nodes), values,
                      np.exp(0.5 * (a + b) + 0.5 * (b - a) * t_check), error, len(cache),
                      time.perf_counter() - start)


@dataclasses.dataclass(frozen=True)
class Calibration:
    """The fitted grain-boundary ratio and what it means on the paper's map."""

    eps_over_delta: float  # [1/m]
    eps: float  # at delta_gb = PAPER_THICKNESS [-]
    delta_gb: float  # = PAPER_THICKNESS [m]
    target: float  # the experimental kappa matched [S/m]
    kappa: float  # model kappa at the fit [S/m]
    sensitivity: float  # d ln lam / d ln kappa at the fit [-]
    paper_ratio: float  # the paper's eps / delta_gb [1/m]
    kappa_at_paper_pair: float  # model kappa of the calibration sample at the paper's pair
    solves: int
    seconds: float
    potentials: np.ndarray = dataclasses.field(repr=False, default=None)  # at the fit [V]

    @property
    def per_percent(self) -> float:
        """Relative change of eps/delta_gb per 1 % error of the measured kappa [-]."""
        return self.sensitivity * 0.01


def calibrate(scene: Scene, target: float, *, low: float = 1e4, high: float = 1e9,
              conductivity: float = BULK_CONDUCTIVITY, particle_law: str | Model = "hemisphere",
              estimator: str = "value") -> Calibration:
    """The ratio ``eps / delta_gb`` whose kappa_eff equals ``target`` on ``scene``.

    ``estimator``: the :class:`~refdem.models.results.Effective` field matched,
    ``"value"`` (electrode to electrode, Eq. 28) or ``"value_interior"`` (the
    interior estimator, the four-point probe's counterpart).

    kappa_eff grows monotonically with the ratio (Rayleigh: every K_c grows), from
    0 to the value without grain boundary, so the root is unique; it is found by
    Brent's method on ``log lam`` to a relative kappa mismatch of ~1e-9.  One
    sample and one parameter: the least-squares fit is this root.

    Raises
    ------
    InputError
        If ``target`` is not below kappa_eff without grain boundary (no ratio can
        reach it) or the root lies outside ``[low, high]``.
    """
    start = time.perf_counter()
    particle_law = resolve(particle_law)
    solves = 0
    previous: Effective | None = None

    def kappa(lam: float) -> float:
        nonlocal previous, solves
        previous = kappa_at_ratio(scene, lam, conductivity=conductivity,
                                  particle_law=particle_law,
                                  x0=None if previous is None else previous.states)
        solves += 1
        return measured(previous, estimator)

    check_estimator(estimator)
    ceiling = kappa_at_ratio(scene, None, conductivity=conductivity, particle_law=particle_law)
    solves += 1
    if not target < measured(ceiling, estimator):
        raise InputError(f"the experimental kappa {target:.4g} S/m is not below the model's "
                         f"kappa without grain boundary ({measured(ceiling, estimator):.4g} "
                         "S/m): no grain-boundary resistance can reach it")
    f_low, f_high = kappa(low) - target, kappa(high) - target
    if not (f_low < 0 < f_high):
        raise InputError(f"the ratio matching {target:.4g} S/m is outside [{low:.3g}, {high:.3g}] 1/m")
    root = optimize.brentq(lambda s: kappa(math.exp(s)) - target, math.log(low), math.log(high),
                           xtol=1e-12, rtol=1e-12)
    lam = math.exp(root)
    at = kappa_at_ratio(scene, lam, conductivity=conductivity, particle_law=particle_law,
                        x0=previous.states)
    step = 1e-4
    up = measured(kappa_at_ratio(scene, lam * math.exp(step), conductivity=conductivity,
                                 particle_law=particle_law, x0=at.states), estimator)
    down = measured(kappa_at_ratio(scene, lam * math.exp(-step), conductivity=conductivity,
                                   particle_law=particle_law, x0=at.states), estimator)
    sensitivity = 2 * step / (math.log(up) - math.log(down))
    paper = measured(kappa_at_ratio(scene, PAPER_EPS / PAPER_THICKNESS, conductivity=conductivity,
                                    particle_law=particle_law, x0=at.states), estimator)
    solves += 4  # at, up, down, paper
    return Calibration(lam, lam * PAPER_THICKNESS, PAPER_THICKNESS, target,
                       measured(at, estimator),
                       sensitivity, PAPER_EPS / PAPER_THICKNESS, paper, solves,
                       time.perf_counter() - start, at.potentials)


def calibration_map(curve: RatioCurve, thicknesses: np.ndarray, factors: np.ndarray) -> np.ndarray:
    """kappa_eff on the grid ``(factor, thickness)`` (rows: factors) from a ratio curve [S/m]."""
    ratio = np.asarray(factors, dtype=float)[:, None] / np.asarray(thicknesses, dtype=float)[None, :]
    return curve(ratio.ravel()).reshape(ratio.shape)
