"""Packings of spheres and the domains that hold them (MODEL.md section 1).

A :class:`Packing` is the first noun of the pipeline: centres ``(n, 3)`` [m],
radii ``(n,)`` [m] and an optional domain (:class:`Cylinder` or :class:`Box`)
that defines the electrode planes and the cross-section used for the
effective conductivity.

Input is validated here, once.  Arrays must hold real numbers (integers or
floats; not strings, booleans, complex numbers or objects).  Every length
must be representable with room to spare: coordinates and domain planes
satisfy ``|x| <= MAX_LENGTH``, radii (and a cylinder's radius) lie in
``[MIN_LENGTH, MAX_LENGTH]`` and domain extents in ``[MIN_LENGTH, 2 MAX_LENGTH]``.
With ``MAX_LENGTH = 1e100`` m and ``MIN_LENGTH = 1e-100`` m every product of
up to three lengths (a squared distance in the neighbour search, an area, a
volume) is a finite, normal double (1e300 < 1.8e308 and 1e-300 > 2.2e-308), so no stage overflows or
underflows silently.  These are representability bounds, not plausibility
bounds: :func:`refdem.io.plausibility_warnings` says when lengths look like a
unit mistake.  (About 520 lines: the packing, its two domains and the
validation of every array they hold are one noun.)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import (
    EmptyPackingError,
    InputError,
    LengthRangeError,
    NonFiniteError,
    RadiusError,
    ShapeError,
)

__all__ = ["Box", "Cylinder", "Packing", "Domain", "MAX_LENGTH", "MIN_LENGTH"]

#: Largest accepted |coordinate|, radius or domain size [m]: (3 * (2e100)^2) and
#: (2e100)^3 stay far below the largest double, 1.8e308.
MAX_LENGTH = 1e100
#: Smallest accepted radius or domain extent [m]: (1e-100)^3 = 1e-300 stays above the
#: smallest normal double, 2.2e-308.
MIN_LENGTH = 1e-100


def _readonly(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _real_array(name: str, value: Any) -> np.ndarray:
    """Return ``value`` as a new float64 array; refuse non-numbers and ragged nesting."""
    if isinstance(value, str | bytes) or value is None:
        raise InputError(f"{name} must be an array of real numbers, got {value!r}")
    try:
        array = np.array(value)
    except ValueError:  # ragged nesting
        raise ShapeError(f"{name} must be a rectangular array of real numbers; its nested "
                         "sequences have different lengths") from None
    if array.dtype.kind not in "iuf":
        shown = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes",
                 "O": "Python objects", "M": "dates", "m": "time spans"}.get(array.dtype.kind,
                                                                            "non-numbers")
        raise InputError(f"{name} must hold real numbers (integers or floats), got {shown} "
                         f"(dtype {array.dtype})")
    with np.errstate(over="ignore"):  # a long double beyond the float range becomes inf
        return array.astype(np.float64, copy=True)


def _real_scalar(name: str, value: Any) -> float:
    """Return ``value`` as a float; refuse booleans, strings and non-scalars."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer
                                                             | np.floating):
        raise InputError(f"{name} must be a real number, got {value!r}")
    with np.errstate(over="ignore"):
        return float(value)


def _finite_vector(name: str, value: Any, length: int) -> np.ndarray:
    array = _real_array(name, value).reshape(-1)
    if array.shape != (length,):
        raise ShapeError(f"{name} must have {length} components, got shape {np.shape(value)}")
    if not np.all(np.isfinite(array)):
        raise NonFiniteError(f"{name} must be finite, got {array.tolist()}")
    if np.any(np.abs(array) > MAX_LENGTH):
        raise LengthRangeError(f"{name} {array.tolist()} [m] lies beyond the representable bound "
                               f"|x| <= MAX_LENGTH = {MAX_LENGTH:g} m")
    return _readonly(array)


def _check_extent(name: str, extent: float, upper: float = MAX_LENGTH) -> None:
    """Refuse a domain size outside [MIN_LENGTH, upper] (after the sign check)."""
    if not MIN_LENGTH <= extent <= upper:
        raise LengthRangeError(f"{name} {extent:g} m lies outside the representable range "
                               f"[{MIN_LENGTH:g}, {upper:g}] m (MIN_LENGTH, MAX_LENGTH)")


@dataclasses.dataclass(frozen=True)
class _Problem:
    """The first invalid value of a packing: the error to raise and the facts to report.

    Readers use it to name the line and column of the value (see refdem.io).
    """

    error: type[InputError]
    index: int  # particle index
    field: str  # "x", "y", "z" or "radius"
    value: float  # the offending component [m]
    count: int  # how many particles have a problem of this kind
    what: str  # e.g. "are not finite"
    shown: Any  # the radius or the whole centre, as Packing's message shows it

    def message(self) -> str:
        noun = "radius value(s)" if self.field == "radius" else "centre(s)"
        return f"{self.count} {noun} {self.what}, first at index {self.index}: {self.shown}"


def _geometry_problem(centers: np.ndarray, radii: np.ndarray) -> _Problem | None:
    """Return the first invalid centre or radius, or None.

    Order of the checks: non-finite centres, non-finite radii, radii <= 0,
    centres beyond MAX_LENGTH, radii outside [MIN_LENGTH, MAX_LENGTH].
    """
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(centers)
        far = ~(np.abs(centers) <= MAX_LENGTH) & finite
        checks: list[tuple[type[InputError], np.ndarray | None, np.ndarray, str]] = [
            (NonFiniteError, ~finite, ~np.all(finite, axis=1), "are not finite"),
            (NonFiniteError, None, ~np.isfinite(radii), "are not finite"),
            (RadiusError, None, ~(radii > 0), "are <= 0"),
            (LengthRangeError, far, np.any(far, axis=1),
             f"lie beyond the representable bound |x| <= MAX_LENGTH = {MAX_LENGTH:g} m"),
            (LengthRangeError, None, (radii < MIN_LENGTH) | (radii > MAX_LENGTH),
             f"lie outside the representable range [MIN_LENGTH, MAX_LENGTH] = "
             f"[{MIN_LENGTH:g}, {MAX_LENGTH:g}] m"),
        ]
    for error, cells, rows, what in checks:
        bad = np.flatnonzero(rows)
        if not bad.size:
            continue
        index = int(bad[0])
        if cells is None:
            value = float(radii[index])
            return _Problem(error, index, "radius", value, int(bad.size), what, value)
        axis = int(np.flatnonzero(cells[index])[0])
        return _Problem(error, index, "xyz"[axis], float(centers[index, axis]), int(bad.size),
                        what, centers[index].tolist())
    return None


@dataclasses.dataclass(frozen=True, eq=False)
class Cylinder:
    """A cylinder with its axis along z.

    Parameters
    ----------
    radius : float
        Cylinder radius [m].
    z_min, z_max : float
        Bottom and top planes [m]; the electrodes lie on these planes.
    center : (2,) array_like, optional
        Axis position (x, y) [m]; default (0, 0).
    """

    radius: float
    z_min: float
    z_max: float
    center: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        values = [_real_scalar(f"Cylinder {name}", getattr(self, name))
                  for name in ("radius", "z_min", "z_max")]
        if not np.all(np.isfinite(values)):
            raise NonFiniteError(f"Cylinder parameters must be finite, got {values}")
        radius, z_min, z_max = values
        if radius <= 0:
            raise InputError(f"Cylinder radius must be > 0, got {radius}")
        if not z_max > z_min:
            raise InputError(f"Cylinder needs z_max > z_min, got {z_min}, {z_max}")
        _check_extent("Cylinder radius", radius)
        _finite_vector("Cylinder z_min, z_max", [z_min, z_max], 2)
        _check_extent("Cylinder height z_max - z_min", z_max - z_min, 2 * MAX_LENGTH)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "z_min", z_min)
        object.__setattr__(self, "z_max", z_max)
        object.__setattr__(self, "center", _finite_vector("Cylinder center", self.center, 2))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Cylinder):
            return NotImplemented
        return (self.radius, self.z_min, self.z_max) == (other.radius, other.z_min,
                                                         other.z_max) and bool(
            np.array_equal(self.center, other.center))

    __hash__ = None  # type: ignore[assignment]

    def bounds(self, axis: int) -> tuple[float, float]:
        """Return the lower and upper plane along ``axis`` [m] (only axis 2 for a cylinder)."""
        if axis != 2:
            raise InputError(f"a Cylinder has its axis along z (axis=2); got axis={axis}")
        return self.z_min, self.z_max

    def cross_section(self, axis: int) -> float:
        """Return the area normal to ``axis`` [m^2]: pi R^2."""
        self.bounds(axis)
        return float(np.pi * self.radius**2)

    @property
    def volume(self) -> float:
        """Domain volume [m^3]."""
        return float(np.pi * self.radius**2 * (self.z_max - self.z_min))

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Return a boolean mask of the points (k, 3) inside the cylinder."""
        points = np.asarray(points, dtype=float)
        rho2 = np.sum((points[:, :2] - self.center) ** 2, axis=1)
        return (rho2 <= self.radius**2) & (points[:, 2] >= self.z_min) & (points[:, 2] <= self.z_max)

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the lower and upper corners of the axis-aligned bounding box [m]."""
        lower = np.array([self.center[0] - self.radius, self.center[1] - self.radius, self.z_min])
        upper = np.array([self.center[0] + self.radius, self.center[1] + self.radius, self.z_max])
        return lower, upper


@dataclasses.dataclass(frozen=True, eq=False)
class Box:
    """An axis-aligned box.

    Parameters
    ----------
    lower, upper : (3,) array_like
        Opposite corners [m]; ``upper > lower`` in every component.
    """

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        lower = _finite_vector("Box lower", self.lower, 3)
        upper = _finite_vector("Box upper", self.upper, 3)
        if not np.all(upper > lower):
            raise InputError(f"Box needs upper > lower, got {lower.tolist()}, {upper.tolist()}")
        for axis, extent in enumerate((upper - lower).tolist()):
            _check_extent(f"Box extent along axis {axis}", extent, 2 * MAX_LENGTH)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Box):
            return NotImplemented
        return bool(np.array_equal(self.lower, other.lower)
                    and np.array_equal(self.upper, other.upper))

    __hash__ = None  # type: ignore[assignment]

    def bounds(self, axis: int) -> tuple[float, float]:
        """Return the lower and upper plane along ``axis`` [m]."""
        _check_axis(axis)
        return float(self.lower[axis]), float(self.upper[axis])

    def cross_section(self, axis: int) -> float:
        """Return the area normal to ``axis`` [m^2]."""
        _check_axis(axis)
        extent = self.upper - self.lower
        return float(np.prod(np.delete(extent, axis)))

    @property
    def volume(self) -> float:
        """Domain volume [m^3]."""
        return float(np.prod(self.upper - self.lower))

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Return a boolean mask of the points (k, 3) inside the box."""
        points = np.asarray(points, dtype=float)
        return np.all((points >= self.lower) & (points <= self.upper), axis=1)

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the lower and upper corners [m]."""
        return self.lower.copy(), self.upper.copy()


Domain = Cylinder | Box


def covered_by_spheres(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Which points lie in at least one sphere (``|x - c| <= r``): (k,) bool.

    One tree search per size class of spheres (a factor 2 in radius each), so
    that the candidate pairs stay few and arrive as arrays.
    """
    from scipy.spatial import cKDTree

    from ..parallel import map_parts

    covered = np.zeros(points.shape[0], dtype=bool)
    if points.shape[0] == 0 or radii.size == 0:
        return covered
    point_tree = cKDTree(points)
    classes = np.floor(np.log2(float(np.max(radii)) / radii)).astype(np.int64)
    for c in np.unique(classes):
        members = np.flatnonzero(classes == c)
        reach = float(np.max(radii[members]))

        def search(lo: int, hi: int, members=members, reach=reach) -> np.ndarray:
            # the class's spheres in one part per thread (trees built and searched in
            # parallel); every pair is found in one part, with the same distance
            some = members[lo:hi]
            found = point_tree.sparse_distance_matrix(cKDTree(centers[some]), reach,
                                                      output_type="ndarray")
            return found["i"][found["v"] <= radii[some][found["j"]]]

        for hit in map_parts(search, members.size, minimum=PARALLEL_SEARCH):
            covered[hit] = True
    return covered


#: Spheres (or fills) of a size class from which its tree search is split among the
#: threads (:func:`covered_by_spheres`, :func:`refdem.models.bodies.fill_return`) [-].
PARALLEL_SEARCH = 1 << 14


def _check_axis(axis: int) -> None:
    if isinstance(axis, bool | np.bool_) or axis not in (0, 1, 2):
        raise InputError(f"axis must be 0, 1 or 2, got {axis!r}")


def _count(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InputError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise InputError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


@dataclasses.dataclass(frozen=True, eq=False)
class Packing:
    """A set of spheres, optionally inside a domain.

    Parameters
    ----------
    centers : (n, 3) array_like
        Particle centres [m].
    radii : (n,) array_like
        Particle radii [m], all > 0.
    domain : Cylinder or Box, optional
        The container; it defines the electrode planes and the cross-section
        used for the effective conductivity.  Without it, the packing's own
        extent (centres +- radii) is used.
    metadata : mapping, optional
        Free-form facts about the packing (porosity, seed, step, source file).

    Raises
    ------
    ShapeError, NonFiniteError, RadiusError, EmptyPackingError
        For wrong shapes, NaN/inf, radii <= 0, or no particle.
    LengthRangeError
        A coordinate beyond ``MAX_LENGTH`` or a radius outside
        ``[MIN_LENGTH, MAX_LENGTH]`` (see the module docstring).
    InputError
        Arrays that do not hold real numbers, a domain that is not a
        Cylinder or a Box, metadata that is not a mapping.
    """

    centers: np.ndarray
    radii: np.ndarray
    domain: Domain | None = None
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        centers = _real_array("centers", self.centers)
        radii = _real_array("radii", self.radii)
        if centers.ndim != 2 or centers.shape[1:] != (3,):
            raise ShapeError(f"centers must have shape (n, 3), got {centers.shape}")
        if radii.ndim != 1:
            raise ShapeError(f"radii must have shape (n,), got {radii.shape}")
        if radii.shape[0] != centers.shape[0]:
            raise ShapeError(
                f"centers and radii disagree: {centers.shape[0]} centres, {radii.shape[0]} radii"
            )
        if centers.shape[0] == 0:
            raise EmptyPackingError("the packing holds no particle")
        problem = _geometry_problem(centers, radii)
        if problem is not None:
            raise problem.error(problem.message())
        if self.domain is not None and not isinstance(self.domain, Cylinder | Box):
            raise InputError(f"domain must be a Cylinder, a Box or None, got {type(self.domain).__name__}")
        if not isinstance(self.metadata, Mapping):
            raise InputError(f"metadata must be a mapping, got {type(self.metadata).__name__}")
        object.__setattr__(self, "centers", _readonly(centers))
        object.__setattr__(self, "radii", _readonly(radii))
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))

    def __len__(self) -> int:
        return int(self.radii.shape[0])

    def __eq__(self, other: object) -> bool:
        """Same centres, radii and domain, exactly (``metadata`` is not compared)."""
        if not isinstance(other, Packing):
            return NotImplemented
        return bool(np.array_equal(self.centers, other.centers)
                    and np.array_equal(self.radii, other.radii) and self.domain == other.domain)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        lower, upper = self.extent()
        return (f"Packing({self.n} particles, radii {self.radii.min():.4g}..{self.radii.max():.4g} m, "
                f"extent {(upper - lower).tolist()} m, domain {self.domain!r})")

    @property
    def n(self) -> int:
        """Number of particles [-]."""
        return len(self)

    def bounds(self, axis: int = 2) -> tuple[float, float]:
        """Return the electrode planes along ``axis`` [m].

        The domain's planes if there is a domain, else the packing's extent
        ``min(x - r)`` and ``max(x + r)``.
        """
        _check_axis(axis)
        if self.domain is not None:
            return self.domain.bounds(axis)
        column = self.centers[:, axis]
        return float(np.min(column - self.radii)), float(np.max(column + self.radii))

    def cross_section(self, axis: int = 2) -> float:
        """Return the area normal to ``axis`` [m^2].

        The domain's cross-section, else that of the packing's bounding box.
        """
        _check_axis(axis)
        if self.domain is not None:
            return self.domain.cross_section(axis)
        lower, upper = self.extent()
        return float(np.prod(np.delete(upper - lower, axis)))

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the corners of the bounding box of all spheres [m]."""
        lower = np.min(self.centers - self.radii[:, None], axis=0)
        upper = np.max(self.centers + self.radii[:, None], axis=0)
        return lower, upper

    def volume(self) -> float:
        """Return the domain volume [m^3] (the bounding box's without a domain)."""
        if self.domain is not None:
            return self.domain.volume
        lower, upper = self.extent()
        return float(np.prod(upper - lower))

    def solid_volume(self) -> float:
        """Return the sum of the sphere volumes [m^3] (overlaps counted twice)."""
        return float(np.sum(4.0 / 3.0 * np.pi * self.radii**3))

    def porosity(self) -> float:
        """Return the sum-of-sphere-volume porosity ``1 - sum(4/3 pi r^3) / V_domain`` [-].

        Overlaps are counted twice, so this can be negative for dense,
        strongly overlapping packings; see :meth:`union_porosity`.
        """
        return 1.0 - self.solid_volume() / self.volume()

    def union_porosity(self, *, samples: int = 200_000, seed: int = 0) -> tuple[float, float]:
        """Estimate the porosity from the union of the spheres by Monte Carlo.

        Parameters
        ----------
        samples : int
            Number of uniform random points in the domain [-].
        seed : int
            Seed of the random generator [-].

        Returns
        -------
        porosity, standard_error : float
            The estimate and its binomial standard error [-].
        """
        samples = _count("samples", samples, 1)
        rng = np.random.default_rng(seed)
        lower, upper = self.domain.bounding_box() if self.domain is not None else self.extent()
        points = lower + (upper - lower) * rng.random((samples, 3))
        if self.domain is not None:
            points = points[self.domain.contains(points)]
        covered = covered_by_spheres(points, self.centers, self.radii)
        fraction = float(np.mean(covered))
        porosity = 1.0 - fraction
        return porosity, float(np.sqrt(fraction * (1.0 - fraction) / points.shape[0]))

    def with_domain(self, domain: Domain | None) -> Packing:
        """Return a copy with another domain."""
        return dataclasses.replace(self, domain=domain)

    def scaled(self, factor: float) -> Packing:
        """Return a copy with every length (centres, radii, domain) multiplied by ``factor``."""
        factor = _real_scalar("scale factor", factor)
        if not (np.isfinite(factor) and factor > 0):
            raise InputError(f"scale factor must be finite and > 0, got {factor}")
        domain = self.domain
        if isinstance(domain, Cylinder):
            domain = Cylinder(domain.radius * factor, domain.z_min * factor, domain.z_max * factor,
                              center=domain.center * factor)
        elif isinstance(domain, Box):
            domain = Box(domain.lower * factor, domain.upper * factor)
        return Packing(self.centers * factor, self.radii * factor, domain, self.metadata)

    def subset(self, indices: np.ndarray) -> Packing:
        """Return the packing of the particles ``indices`` (same domain and metadata).

        ``indices`` are integer positions (each in ``-n..n-1``; repeats allowed)
        or a boolean mask of length n.
        """
        indices = np.asarray(indices)
        n = len(self)
        if indices.dtype == bool:
            if indices.shape != (n,):
                raise ShapeError(f"a boolean subset mask must have shape ({n},), got "
                                 f"{indices.shape}")
        elif indices.size == 0:
            indices = indices.astype(np.int64)  # refused below as an empty packing
        elif indices.dtype.kind not in "iu":
            raise InputError(f"subset indices must be integers or a boolean mask, got dtype "
                             f"{indices.dtype}")
        elif np.any((indices < -n) | (indices >= n)):
            wrong = indices[(indices < -n) | (indices >= n)].reshape(-1)[0]
            raise InputError(f"subset index {wrong} is out of range for {n} particles")
        return Packing(self.centers[indices], self.radii[indices], self.domain, self.metadata)
