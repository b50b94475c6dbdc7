r"""Particle-size distributions: truncated log-normal and tabulated CDFs.

A size distribution is a law of the particle **diameter** d [m] on a finite
range [d_min, d_max].  Two kinds are provided, both usable as number-based
(the fraction of particles finer than d) or volume-based (the fraction of
solid volume in particles finer than d, what laser diffraction and sieving
report):

- :class:`LogNormal`: ln d normal with median ``median`` and standard
  deviation ``sigma``, truncated to [d_min, d_max] and renormalised.  A
  volume-based log-normal is the number-based one with
  :math:`\ln d_{50,n} = \ln d_{50,v} - 3\sigma^2` (Hatch-Choate), and the
  truncation keeps that exact, so both bases share one closed form.
- :class:`Tabulated`: a user's cumulative distribution at given diameters,
  interpolated linearly in d between the points (a piecewise-constant
  density in the stated basis).

Every distribution exposes the **number-based** ``cdf``, its inverse ``ppf``,
``volume_cdf``, the raw number moments ``moment(k) = E[d^k]`` (closed forms),
and sampling by inverse CDF with an explicit :class:`numpy.random.Generator`.

:data:`NIAL_PSD` is the default, NiAl-like distribution (the paper's measured
distribution is not published, MODEL.md 6): number-based log-normal, median
3.87 um, sigma 0.5, on [1.5, 20] um (max/min 15).  Its mean sphere volume is
such that 17,000 particles at 65 % relative density fill the paper's cylinder
(diameter 123.6 um, height 202 um): ``E[pi d^3 / 6] = 0.65 V / 17000``.
Its volume-based median is 8.0 um (number-based, truncated: 3.94 um).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
from scipy.special import ndtr, ndtri

from .errors import SizeDistributionError

__all__ = ["SizeDistribution", "LogNormal", "Tabulated", "NIAL_PSD", "sample_to_volume"]

Basis = Literal["number", "volume"]


def _check_range(d_min: float, d_max: float) -> tuple[float, float]:
    d_min, d_max = float(d_min), float(d_max)
    if not (np.isfinite(d_min) and np.isfinite(d_max)):
        raise SizeDistributionError(f"d_min and d_max must be finite, got {d_min}, {d_max}")
    if not d_min > 0:
        raise SizeDistributionError(f"d_min must be > 0, got {d_min}")
    if not d_min < d_max:
        raise SizeDistributionError(f"the size range needs d_min < d_max, got d_min = {d_min:.6g} m "
                                    f">= d_max = {d_max:.6g} m")
    return d_min, d_max


def _check_basis(basis: str) -> None:
    if basis not in ("number", "volume"):
        raise SizeDistributionError(f"basis must be 'number' or 'volume', got {basis!r}")


class SizeDistribution:
    """Common interface of the size distributions (number-based unless stated).

    Subclasses implement :meth:`cdf`, :meth:`ppf` and :meth:`moment`; the rest
    follows from them.
    """

    d_min: float
    d_max: float

    def cdf(self, diameters: np.ndarray) -> np.ndarray:
        """Number fraction of particles with diameter <= d [-]."""
        raise NotImplementedError

    def ppf(self, quantiles: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`cdf`: the diameter below which a fraction ``u`` of particles lie [m]."""
        raise NotImplementedError

    def moment(self, k: float) -> float:
        """Raw number moment ``E[d^k]`` [m^k]."""
        raise NotImplementedError

    def volume_cdf(self, diameters: np.ndarray) -> np.ndarray:
        """Volume fraction of the solid in particles with diameter <= d [-]."""
        raise NotImplementedError

    @property
    def mean_volume(self) -> float:
        """Mean sphere volume ``pi E[d^3] / 6`` [m^3]."""
        return float(np.pi / 6.0 * self.moment(3))

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` diameters by inverse CDF from ``rng.random(n)`` [m].

        Parameters
        ----------
        n : int
            Number of particles [-], >= 0.
        rng : numpy.random.Generator
            The source of uniform numbers (explicit, never a global seed).

        Returns
        -------
        (n,) ndarray
            Diameters in [d_min, d_max] [m].
        """
        if int(n) != n or n < 0:
            raise SizeDistributionError(f"n must be an integer >= 0, got {n!r}")
        if not isinstance(rng, np.random.Generator):
            raise SizeDistributionError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        return np.clip(self.ppf(rng.random(int(n))), self.d_min, self.d_max)


@dataclasses.dataclass(frozen=True)
class LogNormal(SizeDistribution):
    r"""Log-normal diameter law truncated to [d_min, d_max].

    .. math:: f_n(d) \propto \frac{1}{d \sigma} \varphi\!\left(\frac{\ln d - \mu}{\sigma}\right),
              \quad d_{min} \le d \le d_{max}

    Parameters
    ----------
    median : float
        Median of the parent (untruncated) log-normal, ``exp(mu)`` [m], in
        the stated ``basis``.
    sigma : float
        Standard deviation of ln d [-], > 0.
    d_min, d_max : float
        Truncation range [m], ``0 < d_min < d_max``.
    basis : {"number", "volume"}
        Whether ``median`` is that of the number or of the volume
        distribution; a volume-based log-normal is the number-based one with
        ``mu_n = mu_v - 3 sigma^2``.

    Notes
    -----
    Raw number moments (closed form of the truncated log-normal), with
    :math:`\alpha = (\ln d_{min} - \mu)/\sigma`, :math:`\beta = (\ln d_{max} - \mu)/\sigma`:

    .. math:: E[d^k] = e^{k\mu + k^2\sigma^2/2}
              \frac{\Phi(\beta - k\sigma) - \Phi(\alpha - k\sigma)}{\Phi(\beta) - \Phi(\alpha)}
    """

    median: float
    sigma: float
    d_min: float
    d_max: float
    basis: Basis = "number"

    def __post_init__(self) -> None:
        d_min, d_max = _check_range(self.d_min, self.d_max)
        _check_basis(self.basis)
        if not (np.isfinite(self.median) and self.median > 0):
            raise SizeDistributionError(f"median must be finite and > 0, got {self.median}")
        if not (np.isfinite(self.sigma) and self.sigma > 0):
            raise SizeDistributionError(f"sigma must be finite and > 0, got {self.sigma}")
        object.__setattr__(self, "d_min", d_min)
        object.__setattr__(self, "d_max", d_max)
        object.__setattr__(self, "median", float(self.median))
        object.__setattr__(self, "sigma", float(self.sigma))
        mass = ndtr(self._z(d_max)) - ndtr(self._z(d_min))
        if not mass > 1e-12:
            raise SizeDistributionError(
                f"the log-normal (median {self.median:.6g} m, sigma {self.sigma}) has no mass on "
                f"[{d_min:.6g}, {d_max:.6g}] m")

    @property
    def mu(self) -> float:
        """Mean of ln(d / 1 m) of the parent **number** distribution [-]."""
        shift = 3.0 * self.sigma**2 if self.basis == "volume" else 0.0
        return float(np.log(self.median) - shift)

    def _z(self, d):
        return (np.log(d) - self.mu) / self.sigma

    def _bounds(self) -> tuple[float, float]:
        return float(ndtr(self._z(self.d_min))), float(ndtr(self._z(self.d_max)))

    def cdf(self, diameters: np.ndarray) -> np.ndarray:
        """Number fraction of particles with diameter <= d [-]."""
        d = np.clip(np.asarray(diameters, dtype=float), self.d_min, self.d_max)
        low, high = self._bounds()
        return np.clip((ndtr(self._z(d)) - low) / (high - low), 0.0, 1.0)

    def ppf(self, quantiles: np.ndarray) -> np.ndarray:
        """Inverse number CDF [m]."""
        u = np.asarray(quantiles, dtype=float)
        low, high = self._bounds()
        return np.clip(np.exp(self.mu + self.sigma * ndtri(low + u * (high - low))),
                       self.d_min, self.d_max)

    def moment(self, k: float) -> float:
        """Raw number moment ``E[d^k]`` (closed form above) [m^k]."""
        a, b = self._z(self.d_min), self._z(self.d_max)
        s = self.sigma
        return float(np.exp(k * self.mu + 0.5 * (k * s) ** 2)
                     * (ndtr(b - k * s) - ndtr(a - k * s)) / (ndtr(b) - ndtr(a)))

    def volume_cdf(self, diameters: np.ndarray) -> np.ndarray:
        """Volume fraction in particles <= d: a truncated log-normal with mu + 3 sigma^2 [-]."""
        d = np.clip(np.asarray(diameters, dtype=float), self.d_min, self.d_max)
        s = self.sigma
        a, b = self._z(self.d_min) - 3 * s, self._z(self.d_max) - 3 * s
        return np.clip((ndtr(self._z(d) - 3 * s) - ndtr(a)) / (ndtr(b) - ndtr(a)), 0.0, 1.0)


@dataclasses.dataclass(frozen=True, eq=False)
class Tabulated(SizeDistribution):
    r"""A tabulated cumulative distribution, linear in d between the points.

    Parameters
    ----------
    diameters : (k,) array_like
        Strictly increasing diameters [m], k >= 2; the first is d_min and
        the last d_max.
    cdf : (k,) array_like
        Non-decreasing cumulative fractions at ``diameters`` from 0 to 1 [-]
        (a table that does not start at 0 or end at 1 is rescaled).
    basis : {"number", "volume"}
        What the fractions count: particles, or solid volume.

    Notes
    -----
    In the stated basis the density is constant, ``c_k``, on each interval
    ``[d_k, d_{k+1}]``.  A volume-based table has the number density
    ``c_k d^{-3} / Z`` there (``Z = sum_k c_k (d_k^{-2} - d_{k+1}^{-2}) / 2``),
    so the number CDF, its inverse and every moment are closed forms.
    """

    diameters: np.ndarray
    cdf_values: np.ndarray
    basis: Basis = "number"

    def __init__(self, diameters, cdf, basis: Basis = "number") -> None:
        d = np.array(diameters, dtype=float).reshape(-1)
        f = np.array(cdf, dtype=float).reshape(-1)
        _check_basis(basis)
        if d.shape != f.shape or d.size < 2:
            raise SizeDistributionError(f"diameters and cdf need the same length >= 2, got "
                                        f"{np.shape(diameters)} and {np.shape(cdf)}")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(f))):
            raise SizeDistributionError("diameters and cdf must be finite")
        _check_range(d[0], d[-1])
        if np.any(np.diff(d) <= 0):
            k = int(np.flatnonzero(np.diff(d) <= 0)[0])
            raise SizeDistributionError(f"diameters must increase strictly; d[{k}] = {d[k]:.6g} m >= "
                                        f"d[{k + 1}] = {d[k + 1]:.6g} m")
        if np.any(np.diff(f) < 0):
            k = int(np.flatnonzero(np.diff(f) < 0)[0])
            raise SizeDistributionError(f"cdf must not decrease; cdf[{k}] = {f[k]} > "
                                        f"cdf[{k + 1}] = {f[k + 1]}")
        if not f[-1] > f[0]:
            raise SizeDistributionError("cdf must rise between the first and the last diameter")
        f = (f - f[0]) / (f[-1] - f[0])
        object.__setattr__(self, "diameters", d)
        object.__setattr__(self, "cdf_values", f)
        object.__setattr__(self, "basis", basis)
        object.__setattr__(self, "d_min", float(d[0]))
        object.__setattr__(self, "d_max", float(d[-1]))
        d.flags.writeable = False
        f.flags.writeable = False
        slopes = np.diff(f) / np.diff(d)
        if basis == "number":
            knots = f.copy()
        else:
            parts = slopes * (d[:-1] ** -2 - d[1:] ** -2) / 2.0
            knots = np.concatenate([[0.0], np.cumsum(parts)])
            slopes = slopes / knots[-1]
            knots = knots / knots[-1]
        object.__setattr__(self, "_slopes", slopes)
        object.__setattr__(self, "_knots", knots)

    def __repr__(self) -> str:
        return (f"Tabulated({self.diameters.size} points on [{self.d_min:.4g}, {self.d_max:.4g}] m, "
                f"basis={self.basis!r})")

    def _segment(self, d: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.diameters, d, side="right") - 1, 0, self.diameters.size - 2)

    def cdf(self, diameters: np.ndarray) -> np.ndarray:
        """Number fraction of particles with diameter <= d [-]."""
        d = np.clip(np.asarray(diameters, dtype=float), self.d_min, self.d_max)
        k = self._segment(d)
        lo, c = self.diameters[k], self._slopes[k]
        if self.basis == "number":
            part = c * (d - lo)
        else:
            part = c * (lo**-2 - d**-2) / 2.0
        return np.clip(self._knots[k] + part, 0.0, 1.0)

    def ppf(self, quantiles: np.ndarray) -> np.ndarray:
        """Inverse number CDF [m] (closed form on each interval)."""
        u = np.clip(np.asarray(quantiles, dtype=float), 0.0, 1.0)
        # Intervals of zero mass are skipped: side="right" picks the last knot <= u.
        k = np.clip(np.searchsorted(self._knots, u, side="right") - 1, 0, self.diameters.size - 2)
        lo, c, rest = self.diameters[k], self._slopes[k], u - self._knots[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.basis == "number":
                d = np.where(c > 0, lo + rest / c, lo)
            else:
                d = np.where(c > 0, (lo**-2 - 2.0 * rest / c) ** -0.5, lo)
        return np.clip(d, self.d_min, self.d_max)

    def _power_integrals(self, p: float) -> np.ndarray:
        """Integral of d^p over each interval [m^(p+1)]."""
        lo, hi = self.diameters[:-1], self.diameters[1:]
        if abs(p + 1.0) < 1e-12:
            return np.log(hi / lo)
        return (hi ** (p + 1) - lo ** (p + 1)) / (p + 1)

    def moment(self, k: float) -> float:
        """Raw number moment ``E[d^k]`` (closed form) [m^k]."""
        weight = 0.0 if self.basis == "number" else 3.0
        return float(np.sum(self._slopes * self._power_integrals(k - weight)))

    def volume_cdf(self, diameters: np.ndarray) -> np.ndarray:
        """Volume fraction of the solid in particles with diameter <= d [-]."""
        d = np.clip(np.asarray(diameters, dtype=float), self.d_min, self.d_max)
        k = self._segment(d)
        lo, c = self.diameters[k], self._slopes[k]
        if self.basis == "volume":
            return np.clip(self.cdf_values[k] + (d - lo) * np.diff(self.cdf_values)[k]
                           / np.diff(self.diameters)[k], 0.0, 1.0)
        parts = self._slopes * self._power_integrals(3.0)
        knots = np.concatenate([[0.0], np.cumsum(parts)]) / np.sum(parts)
        return np.clip(knots[k] + c * (d**4 - lo**4) / 4.0 / np.sum(parts), 0.0, 1.0)


#: The default NiAl-like distribution (number-based log-normal, median 3.87 um,
#: sigma 0.5, truncated to [1.5, 20] um); see the module docstring.
NIAL_PSD = LogNormal(median=3.87e-6, sigma=0.5, d_min=1.5e-6, d_max=20e-6)


def sample_to_volume(psd: SizeDistribution, volume: float, rng: np.random.Generator, *,
                     chunk: int | None = None) -> np.ndarray:
    """Draw diameters one by one until their sphere volumes add up to ``volume``.

    The particle count is the one whose cumulative volume is closest to
    ``volume`` (so the shortfall or excess is at most half the last
    particle's volume).  Draws come from ``psd.sample`` in chunks, and the
    stream is consumed in order, so the result depends only on the rng state.

    Parameters
    ----------
    psd : SizeDistribution
        The law of the diameters.
    volume : float
        Target total sphere volume [m^3], > 0.
    rng : numpy.random.Generator
        Source of randomness.
    chunk : int, optional
        Draws per call to ``psd.sample`` [-]; default about 1.1 times the
        expected count (a fixed function of ``volume`` and ``psd``).

    Returns
    -------
    (n,) ndarray
        Diameters [m], n >= 1.
    """
    if not (np.isfinite(volume) and volume > 0):
        raise SizeDistributionError(f"volume must be finite and > 0, got {volume}")
    expected = volume / psd.mean_volume
    chunk = int(max(16, np.ceil(1.1 * expected) + 16)) if chunk is None else int(chunk)
    drawn: list[np.ndarray] = []
    total = 0.0
    while True:
        block = psd.sample(chunk, rng)
        drawn.append(block)
        cumulative = total + np.cumsum(np.pi / 6.0 * block**3)
        if cumulative[-1] >= volume:
            k = int(np.searchsorted(cumulative, volume))  # cumulative[k] >= volume
            before = cumulative[k - 1] if k > 0 else total
            keep = k + 1 if (cumulative[k] - volume) <= (volume - before) else k
            diameters = np.concatenate(drawn)[: (len(drawn) - 1) * chunk + keep]
            if diameters.size == 0:
                diameters = block[:1]
            return diameters
        total = float(cumulative[-1])
