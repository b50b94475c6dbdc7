"""Typed errors of the sample generator.

All derive from :class:`refdem.errors.InputError` (hence from
:class:`ValueError`): each is an impossible request, and its message names the
offending value and what the method can do instead.
"""

from __future__ import annotations

from ..errors import InputError

__all__ = [
    "SizeDistributionError",
    "TooFewParticlesError",
    "UnreachableDensityError",
    "PorosityTargetError",
]


class SizeDistributionError(InputError):
    """A size distribution is ill-defined (d_min >= d_max, a non-monotone CDF, ...)."""


class TooFewParticlesError(InputError):
    """The particles cannot fill the domain to the requested density (or are too few)."""


class UnreachableDensityError(InputError):
    """The requested density is above what the packing method can reach without overlaps."""


class PorosityTargetError(InputError):
    """A porosity target is not below the current porosity, out of (0, 1), or not decreasing."""
