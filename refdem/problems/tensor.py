r"""The effective conductivity tensor: kappa along x, y and z in one call.

::

    Packing -> contacts, necks, conductances (once: one Network)
        box:       electrodes on the x, y and z planes -> three solves -> diag(kappa)
        cylinder:  electrodes on the z planes of the cylinder -> kappa_zz;
                   the largest inscribed box (square, side R sqrt 2, full height)
                   -> kappa_xx, kappa_yy (and its own kappa_zz, for a like-with-like ratio)
        periodic:  minimum-image contacts (refdem.periodic), a jump across the periodic
                   faces -> the full tensor (refdem.homogenisation);
                   electrodes along the axes that do not wrap

With electrodes each solve gives one diagonal entry: the side walls are
insulated, so no net current flows across them and the off-diagonal entries
are not measured (NaN).  Periodic axes give the full block by homogenisation,
with its symmetry as a check.  Each axis's electrode value carries its own
boundary layer (the particle layers held at the electrode potentials), which
is larger for the shorter sample; ``docs/tensor.md`` measures it against the
periodic value.
"""

from __future__ import annotations

import dataclasses
import time
import types
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry.contacts import Contacts
from ..geometry.domain import describe_domain, domain_line
from ..geometry.necks import Necks, rule_name
from ..geometry.packing import Box, Cylinder, Packing
from ..geometry.periodic import periodic_axes
from ..io.tables import domain_facts, provenance
from ..models.base import DEFAULT_RTOL, Model
from ..models.conductance import GrainBoundary, check_conductivity, check_grain_boundary, check_layer
from ..models.registry import resolve
from ..models.results import Effective
from ..models.scene import Geometry, geometry
from ..solvers.solution import DEFAULT_VOLTAGE, check_iterations, check_rtol, check_voltage

__all__ = ["ConductivityTensor", "conductivity_tensor", "inscribed_box"]

NeckRule = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
AXES = "xyz"


def inscribed_box(cylinder: Cylinder) -> Box:
    """The largest box inside a z-axis cylinder: square section of side R sqrt 2, full height [m]."""
    half = cylinder.radius / np.sqrt(2.0)
    center = cylinder.center
    return Box([center[0] - half, center[1] - half, cylinder.z_min],
               [center[0] + half, center[1] + half, cylinder.z_max])


@dataclasses.dataclass(frozen=True, eq=False)
class ConductivityTensor:
    """The effective conductivity tensor of a packing (:func:`conductivity_tensor`).

    Attributes
    ----------
    tensor : (3, 3) ndarray
        kappa [S/m]: electrode solves fill the diagonal, homogenisation the
        block of the periodic axes; entries not measured are NaN.
    conductivity : float
        Bulk conductivity kappa [S/m].
    methods : tuple of str
        How each diagonal entry was obtained: "electrodes" or "periodic".
    domains : tuple of str
        The domain of each diagonal entry ("box", "cylinder", "inscribed box",
        "periodic cell").
    results : mapping of str to Effective
        The electrode solves by axis letter ("x", "y", "z"), and "z_box" for
        the inscribed box's own z solve of a cylinder.
    homogenised : refdem.homogenisation.Homogenised or None
        The periodic solve, if any axis wraps.
    contacts : Contacts
        Contacts of the packing (minimum image if periodic).
    necks : Necks
        Their necks.
    seconds : mapping
        Wall time: contacts, necks, network, each solve, total [s].
    model : Model
        The model solved, with its parameters.
    solver : str
        The method asked for the electrode solves [-].
    grain_boundary : GrainBoundary or None
        The grain-boundary layer solved with.
    domain : Box, Cylinder or None
        The packing's domain.
    domain_description : dict or None
        :func:`refdem.geometry.domain.describe_domain` of the packing (kind,
        size, and whether the domain was given or inferred); printed and in
        :meth:`summary`.

    Notes
    -----
    :attr:`warnings` flags every diagonal entry above a bound of a porous
    body (Hashin-Shtrikman, parallel, bulk): an electrode entry by its own
    result's warnings (the union porosity of the part it was solved on), a
    periodic entry by the homogenised tensor's, at the cell's union porosity
    (images of the wrapping spheres included).  :attr:`bounds` holds them
    per entry.
    """

    tensor: np.ndarray
    conductivity: float
    methods: tuple[str, str, str]
    domains: tuple[str, str, str]
    results: Mapping[str, Effective]
    homogenised: Any
    contacts: Contacts
    necks: Necks
    seconds: Mapping[str, float]
    model: Model
    solver: str = "auto"
    grain_boundary: GrainBoundary | None = None
    domain: Any = None
    domain_description: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        self.tensor.flags.writeable = False
        object.__setattr__(self, "results", types.MappingProxyType(dict(self.results)))
        object.__setattr__(self, "seconds", types.MappingProxyType(dict(self.seconds)))

    @property
    def diagonal(self) -> np.ndarray:
        """kappa_xx, kappa_yy, kappa_zz [S/m]."""
        return np.diag(self.tensor).copy()

    @property
    def relative(self) -> np.ndarray:
        """The tensor over the bulk conductivity, (3, 3) [-]."""
        return self.tensor / self.conductivity

    @property
    def anisotropy(self) -> float:
        """kappa_zz / mean(kappa_xx, kappa_yy) [-] (1 for an isotropic packing)."""
        xx, yy, zz = self.diagonal
        return float(zz / (0.5 * (xx + yy)))

    @property
    def box_anisotropy(self) -> float | None:
        """For a cylinder: the same ratio with kappa_zz of the inscribed box (like with like) [-]."""
        if "z_box" not in self.results:
            return None
        xx, yy, _ = self.diagonal
        return float(self.results["z_box"].value / (0.5 * (xx + yy)))

    def _entry(self, axis: int) -> tuple[str, Any]:
        """What measured the diagonal entry ``axis``: ("electrodes", Effective) or ("periodic", h)."""
        if self.methods[axis] == "periodic":
            return "periodic", self.homogenised
        return "electrodes", self.results[AXES[axis]]

    @property
    def bounds(self) -> dict[str, dict[str, float | None]]:
        """Upper bounds of each diagonal entry ("xx", "yy", "zz") at its porosity [S/m]."""
        return {AXES[k] * 2: self._entry(k)[1].bounds for k in range(3)}

    @property
    def warnings(self) -> tuple[str, ...]:
        """One line per diagonal entry and bound it exceeds, naming the entry (empty if none)."""
        lines: list[str] = []
        for k in range(3):
            how, source = self._entry(k)
            if how == "periodic":
                name = f"kappa_{AXES[k] * 2} (periodic cell)"
                lines += [line for line in source.warnings if line.startswith(name)]
            else:
                lines += [f"kappa_{AXES[k] * 2} ({self.domains[k]}): {line}"
                          for line in source.warnings]
        return tuple(lines)

    @property
    def asymmetry(self) -> float | None:
        """``max |kappa - kappa^T| / max |diag|`` over the periodic block, None without one [-]."""
        return None if self.homogenised is None else self.homogenised.asymmetry

    def summary(self) -> dict[str, Any]:
        """Return the facts as a JSON-ready mapping (NaN entries as None by refdem.tables)."""
        facts: dict[str, Any] = provenance(
            model=self.model.name, model_parameters=self.model.parameters(),
            neck=self.necks.rule, correction=self.necks.corrected,
            grain_boundary=None if self.grain_boundary is None else {
                "thickness": self.grain_boundary.thickness, "factor": self.grain_boundary.factor},
            solver=self.solver, domain=(dict(self.domain_description)
                                        if self.domain_description is not None
                                        else domain_facts(self.domain)))
        facts.update({
            "tensor": self.tensor.tolist(),
            "relative": self.relative.tolist(),
            "conductivity": self.conductivity,
            "anisotropy": self.anisotropy,
            "box_anisotropy": self.box_anisotropy,
            "methods": list(self.methods),
            "domains": list(self.domains),
            "n_particles": self.contacts.n_particles,
            "n_contacts": len(self.contacts),
            "n_capped_necks": self.necks.n_capped,
            "n_corrected_particles": self.necks.n_corrected_particles,
            "seconds": dict(self.seconds),
            "bounds": self.bounds,
            "warnings": list(self.warnings),
        })
        per_axis = {}
        for key, result in self.results.items():
            per_axis[key] = {"value": result.value, "length": result.length, "area": result.area,
                             "value_interior": result.value_interior,
                             "n_particles": int(result.potentials.size),
                             "conservation": result.conservation, "solver": result.solver.name,
                             "iterations": result.solver.iterations,
                             "error_estimate": result.solver.error_estimate,
                             "bounds": result.bounds, "warnings": list(result.warnings)}
        facts["electrodes"] = per_axis
        if self.homogenised is not None:
            h = self.homogenised
            facts["periodic"] = {"axes": "".join(a for a, p in zip(AXES, h.periodic, strict=True)
                                                 if p),
                                 "asymmetry": h.asymmetry, "error_estimate": h.error_estimate,
                                 "energy_diagonal": h.energy_diagonal.tolist(),
                                 "conservation": h.conservation, "solver": h.solver,
                                 "n_wrapping_contacts": h.contacts.n_wrapping,
                                 "n_copies": h.contacts.n_copies,
                                 "n_components": h.n_components,
                                 "check": None if h.check is None else dataclasses.asdict(h.check),
                                 "bounds": h.bounds, "warnings": list(h.warnings)}
        return facts

    def __repr__(self) -> str:
        diagonal = ", ".join(f"{v:.4e}" for v in self.diagonal)
        return (f"ConductivityTensor(diag [{diagonal}] S/m, anisotropy {self.anisotropy:.4f}, "
                f"{'/'.join(self.methods)})")

    def __str__(self) -> str:
        lines = ["effective conductivity tensor [S/m] (NaN: not measured)"]
        for row, name in zip(self.tensor, AXES, strict=True):
            lines.append(f"  {name}  " + "  ".join(f"{value:12.5e}" for value in row))
        lines.append("axis  kappa [S/m]   kappa/bulk  method      domain")
        for k, name in enumerate(AXES):
            lines.append(f"  {name}   {self.tensor[k, k]:.5e}  {self.relative[k, k]:9.4f}   "
                         f"{self.methods[k]:<11} {self.domains[k]}")
        lines.append(f"anisotropy kappa_zz / mean(kappa_xx, kappa_yy) = {self.anisotropy:.4f}")
        if self.box_anisotropy is not None:
            zbox = self.results["z_box"].value
            lines.append(f"  on the inscribed box alone (its kappa_zz {zbox:.5e} S/m): "
                         f"{self.box_anisotropy:.4f}")
        if self.homogenised is not None:
            h = self.homogenised
            lines.append(f"periodic: asymmetry {h.asymmetry:.1e}, flux vs energy "
                         f"{h.error_estimate:.1e}, {h.contacts.n_wrapping} contacts across the "
                         f"faces, {h.solver}")
            if h.check is not None:
                lines.append(f"  check: {h.check}")
        if self.domain_description is not None:
            lines.append(f"domain                  {domain_line(self.domain_description)}")
        lines.append(f"particles, contacts      {self.contacts.n_particles}, {len(self.contacts)}"
                     f"  ({self.necks.n_capped} necks capped, {self.necks.n_corrected_particles} "
                     "particles corrected)")
        lines += [f"WARNING                 {line}" for line in self.warnings]
        lines.append("time                    " + ", ".join(
            f"{key} {value:.3f} s" for key, value in self.seconds.items()))
        return "\n".join(lines)


def _check_prepared(prepared: Geometry, packing: Packing, neck, correction: bool) -> Geometry:
    """``prepared`` if it is this packing's whole geometry with this neck rule and correction."""
    if not isinstance(prepared, Geometry):
        raise InputError(f"prepared must be a refdem.models.scene.Geometry, got "
                         f"{type(prepared).__name__}")
    if prepared.packing is not packing or prepared.material is not None:
        raise InputError("prepared must be the geometry of this packing (refdem.models.scene."
                         "geometry(packing, ...)), not of another packing or a part cut out")
    if (prepared.necks.rule, prepared.necks.corrected) != (rule_name(neck), bool(correction)):
        raise InputError(f"prepared was made with neck={prepared.necks.rule!r}, correction="
                         f"{prepared.necks.corrected}; this call asks for neck="
                         f"{rule_name(neck)!r}, correction={bool(correction)}")
    return prepared


def conductivity_tensor(packing: Packing, *, conductivity: float,
                        neck: str | NeckRule = "constant_volume", correction: bool = True,
                        grain_boundary: GrainBoundary | None = None,
                        particle_law: str | Callable[..., Any] | Model = "hemisphere",
                        voltage: float = DEFAULT_VOLTAGE, solver: Any = "auto",
                        rtol: float = DEFAULT_RTOL, max_iterations: int | None = None,
                        periodic: Any = "auto", region: Box | None = None,
                        prepared: Geometry | None = None) -> ConductivityTensor:
    """Effective conductivity along x, y and z, sharing contacts and necks (every model).

    Parameters
    ----------
    packing : Packing
        The spheres in a Box or a Cylinder (or without a domain: its bounding box).
    conductivity : float
        Bulk conductivity kappa [S/m].
    neck, correction, grain_boundary, particle_law
        The model, as in :func:`refdem.effective_conductivity`.
    voltage : float
        Top electrode potential, or the jump across a periodic cell [V].
    solver : str or ExplicitOptions
        Method of the electrode solves (one the model accepts); the periodic
        solve factorises (or uses AMG-CG when ``solver="amg"``).
    rtol : float
        Target relative accuracy of each kappa [-].
    max_iterations : int, optional
        Budget of the iterative solvers [-].
    periodic : "auto", None, str or three booleans
        Which axes wrap (:func:`refdem.periodic.periodic_axes`); "auto" reads
        a LAMMPS dump's boundary flags from ``metadata["boundary"]``.
    region : Box, optional
        Solve all three axes on the particles whose centres lie in this box,
        with electrodes on its planes (which cut the packing) and the necks
        (and bodies) of the whole packing (e.g. a central cube: the same length
        and the same kind of electrode along every axis).  Not with a periodic axis.
    prepared : Geometry, optional
        The packing's contacts and necks already computed
        (:func:`refdem.models.scene.geometry` of this packing with this
        ``neck`` and ``correction``, e.g. ``scene.geometry`` of a prepared
        scene), reused with what is cached on it (the fill share, the exact
        model's patterns): a sweep over layers or models does not recompute
        them.  Not with a periodic axis.

    Returns
    -------
    ConductivityTensor
        For a box, diag(kappa) from electrode solves along x, y and z; for a
        cylinder, kappa_zz of the cylinder and kappa_xx, kappa_yy of the
        largest inscribed box (:func:`inscribed_box`, cut out of the same
        material: :meth:`refdem.models.scene.Geometry.cut`), with that box's
        own kappa_zz in ``results["z_box"]``; for a periodic packing, the
        block of the periodic axes by homogenisation.

    Raises
    ------
    NoContactsError, ElectrodeError, NoPathError, InputError
        As :func:`refdem.effective_conductivity`, per axis.
    """
    model = resolve(particle_law)
    if not isinstance(packing, Packing):
        raise InputError(f"packing must be a refdem.Packing, got {type(packing).__name__}")
    conductivity = check_conductivity(conductivity)
    layer = check_grain_boundary(grain_boundary)
    check_layer(layer, packing.radii)
    # checked once here, before any work (every solve checks them again)
    voltage, rtol = check_voltage(voltage), check_rtol(rtol)
    max_iterations = check_iterations(max_iterations)
    solver = model.check_method(solver)
    axes = periodic_axes(packing, periodic)
    options: dict[str, Any] = {"conductivity": conductivity, "grain_boundary": layer,
                               "voltage": voltage, "solver": solver, "rtol": rtol,
                               "max_iterations": max_iterations}
    begin = time.perf_counter()
    if any(axes):
        if region is not None:
            raise InputError("region= applies to packings without periodic axes")
        if prepared is not None:
            raise InputError("prepared= applies to packings without periodic axes (a periodic "
                             "cell builds its own contacts across the faces)")
        return _periodic_tensor(packing, axes, model, neck, correction, options, begin)
    whole = (geometry(packing, neck=neck, correction=correction) if prepared is None
             else _check_prepared(prepared, packing, neck, correction))
    seconds: dict[str, float] = dict(whole.seconds)
    tensor = np.full((3, 3), np.nan)
    results: dict[str, Effective] = {}

    def one(part: Geometry, axis: int, key: str) -> float:
        start = time.perf_counter()
        results[key] = model.effective_conductivity(part.scene(axis=axis), **options)
        seconds[f"solve {key}"] = time.perf_counter() - start
        return results[key].value

    if region is not None:
        if not isinstance(region, Box):
            raise InputError(f"region must be a refdem.Box, got {type(region).__name__}")
        part = whole.cut(region.contains(packing.centers), region)
        for axis in range(3):
            tensor[axis, axis] = one(part, axis, AXES[axis])
        domains = ("region",) * 3
    elif isinstance(packing.domain, Cylinder):
        tensor[2, 2] = one(whole, 2, "z")
        box = inscribed_box(packing.domain)
        part = whole.cut(box.contains(packing.centers), box)
        for axis in (0, 1):
            tensor[axis, axis] = one(part, axis, AXES[axis])
        one(part, 2, "z_box")
        domains = ("inscribed box", "inscribed box", "cylinder")
    else:
        for axis in range(3):
            tensor[axis, axis] = one(whole, axis, AXES[axis])
        domains = ("box",) * 3 if packing.domain is not None else ("bounding box",) * 3
    seconds["total"] = time.perf_counter() - begin
    return ConductivityTensor(tensor=tensor, conductivity=conductivity,
                              methods=("electrodes",) * 3, domains=domains, results=results,
                              homogenised=None, contacts=whole.contacts, necks=whole.necks,
                              seconds=seconds, model=model, solver=_solver_name(solver),
                              grain_boundary=layer, domain=packing.domain,
                              domain_description=describe_domain(packing))


def _periodic_tensor(packing: Packing, axes: tuple[bool, bool, bool], model: Model,
                     neck: Any, correction: bool, options: dict[str, Any],
                     begin: float) -> ConductivityTensor:
    """Homogenisation along the periodic axes, electrodes along the others (same contacts)."""
    from .homogenisation import homogenise

    method = "amg" if options["solver"] == "amg" else "auto"
    homogenised = homogenise(packing, conductivity=options["conductivity"], periodic=axes,
                             neck=neck, correction=correction,
                             grain_boundary=options["grain_boundary"], particle_law=model,
                             voltage=options["voltage"], solver=method,
                             rtol=min(options["rtol"], 1e-10))
    seconds = dict(homogenised.seconds)
    tensor = np.array(homogenised.tensor)
    results: dict[str, Effective] = {}
    walls = "".join(a for a, p in zip(AXES, axes, strict=True) if not p)
    for axis in np.flatnonzero(~np.array(axes)):
        key = AXES[axis]
        start = time.perf_counter()
        results[key] = model.effective_conductivity(homogenised.geometry.scene(axis=int(axis)),
                                                    **options)
        seconds[f"solve {key}"] = time.perf_counter() - start
        tensor[axis, axis] = results[key].value
    seconds["total"] = time.perf_counter() - begin
    methods = tuple("periodic" if p else "electrodes" for p in axes)
    domains = tuple("periodic cell" if p else f"box (walls along {walls}, periodic sides)"
                    for p in axes)
    return ConductivityTensor(tensor=tensor, conductivity=options["conductivity"],
                              methods=methods, domains=domains,  # type: ignore[arg-type]
                              results=results, homogenised=homogenised,
                              contacts=homogenised.contacts.contacts, necks=homogenised.necks,
                              seconds=seconds, model=model, solver=_solver_name(options["solver"]),
                              grain_boundary=options["grain_boundary"], domain=packing.domain,
                              domain_description=describe_domain(packing))


def _solver_name(solver: Any) -> str:
    """The solver asked for, as JSON names it (an ExplicitOptions by its scheme)."""
    return solver if isinstance(solver, str) else "explicit"
