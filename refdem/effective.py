"""From a packing to its effective conductivity: the pipeline of the model.

::

    Packing -> find_contacts -> neck radii (rule, cap, correction) -> Scene
    Scene + conductivity law -> branch conductances -> condense -> solve -> Effective

A :class:`Scene` holds everything a parameter sweep over the conductivity
laws does not change (contacts, necks, electrodes, the nodes that carry
current); :meth:`Scene.effective_conductivity` is cheap to call many times.
:func:`effective_conductivity` does both steps at once.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from . import necks as neck_module
from .conductance import ParticleLaw, branch_conductances, particle_law
from .contacts import Contacts, find_contacts
from .electrodes import touching
from .errors import ConvergenceError, InputError, NoContactsError, NonFiniteError
from .explicit import (
    ExplicitOptions,
    particle_capacitances,
    solve_explicit,
    spectral_radius,
    time_step,
)
from .network import (
    Reduction,
    branch_currents,
    condense,
    dissipated_power,
    node_currents,
    reduce_network,
)
from .packing import Packing
from .solvers import SolverReport, solve

__all__ = ["Scene", "Effective", "prepare", "effective_conductivity", "DEFAULT_VOLTAGE"]

#: The paper's applied potential difference [V].
DEFAULT_VOLTAGE = 3.5e-5

NeckRule = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclasses.dataclass(frozen=True)
class Scene:
    """Geometry of a conduction problem: what a conductivity sweep reuses.

    Attributes
    ----------
    packing : Packing
        The spheres.
    contacts : Contacts
        Overlapping pairs.
    neck_radii : (m,) ndarray
        Neck radius of each contact after the cap and the correction [m].
    capped : (m,) bool ndarray
        Contacts whose neck rule had no solution below r_min (a = r_min) [-].
    alpha : (n,) ndarray
        Grain-boundary-fraction correction factor of each particle (1 if none) [-].
    top, bottom : int ndarray
        Electrode particles [-].
    reduction : Reduction
        Floating and dead-end nodes removed before the solve.
    axis : int
        Direction of the current [-].
    length : float
        L: distance between the mean centre positions of the two electrode sets [m].
    area : float
        A: the domain's cross-section normal to the axis [m^2].
    neck : str
        Name of the neck rule [-].
    seconds : dict
        Wall time of each stage [s].
    """

    packing: Packing
    contacts: Contacts
    neck_radii: np.ndarray
    capped: np.ndarray
    alpha: np.ndarray
    top: np.ndarray
    bottom: np.ndarray
    reduction: Reduction
    axis: int
    length: float
    area: float
    neck: str
    seconds: dict

    @property
    def n_capped_necks(self) -> int:
        """Number of contacts flagged by the neck cap [-]."""
        return int(np.count_nonzero(self.capped))

    @property
    def active_contacts(self) -> np.ndarray:
        """Contacts kept for the solve (both ends carry current), shape (m,) [-]."""
        mask = np.zeros(len(self.contacts), dtype=bool)
        mask[self.reduction.branches] = True
        return mask

    @property
    def n_corrected_particles(self) -> int:
        """Number of particles whose necks the correction scaled (alpha < 1) [-]."""
        return int(np.count_nonzero(self.alpha < 1.0))

    def conductances(self, *, conductivity: float, particle_law: str | ParticleLaw = "hemisphere",
                     grain_boundary: tuple[float, float] | None = None) -> np.ndarray:
        """Branch conductance of every contact, Eq. 18 [S]."""
        _check_conductivity(conductivity)
        layer = _check_grain_boundary(grain_boundary)
        law = _particle_law(particle_law)
        values = branch_conductances(self.contacts.pairs, self.neck_radii, self.packing.radii,
                                     conductivity=conductivity, law=law,
                                     grain_boundary_layer=layer)
        if not np.all(np.isfinite(values) & (values > 0)):
            bad = int(np.flatnonzero(~(np.isfinite(values) & (values > 0)))[0])
            raise InputError(
                f"the particle law gave a non-positive or non-finite branch conductance "
                f"({values[bad]!r}) at contact {bad}, pair {self.contacts.pairs[bad].tolist()}"
            )
        return values

    def effective_conductivity(self, *, conductivity: float,
                               grain_boundary: tuple[float, float] | None = None,
                               particle_law: str | ParticleLaw = "hemisphere",
                               voltage: float = DEFAULT_VOLTAGE, solver: str = "auto",
                               rtol: float = 1e-10, x0: np.ndarray | None = None,
                               explicit: ExplicitOptions | None = None,
                               max_iterations: int | None = None) -> Effective:
        """Solve the network for one set of conductivity parameters.

        Parameters are those of :func:`effective_conductivity`; ``x0`` may be
        the ``potentials`` of an earlier result (warm start of the iterative
        solvers; NaN entries are ignored).
        """
        start = time.perf_counter()
        k = self.conductances(conductivity=conductivity, particle_law=particle_law,
                              grain_boundary=grain_boundary)
        system = condense(self.contacts.pairs, k, self.packing.n, self.top, self.bottom,
                          voltage=voltage, active=self.reduction.active)
        assembly = time.perf_counter() - start
        guess = None
        if x0 is not None:
            full = np.asarray(x0, dtype=float)
            if full.shape != (self.packing.n,):
                raise InputError(f"x0 must have shape ({self.packing.n},), got {full.shape}")
            guess = np.nan_to_num(full[system.free], nan=0.0)
        if solver == "explicit" and system.rhs.size:
            options = explicit or ExplicitOptions()
            report = self._explicit(system, k, options, rtol, guess)
        elif solver == "explicit":
            # Every active particle is an electrode: nothing to iterate.
            report = solve(system, method="direct")
        else:
            if explicit is not None:
                raise InputError("explicit options are only used with solver='explicit'")
            report = solve(system, method=solver, rtol=rtol, x0=guess,
                           max_iterations=max_iterations)
        solved = system.potentials(report.x)
        i_top, i_bottom = system.electrode_currents(report.x)
        # The current from the dissipated power, summed branch by branch:
        # P = I dV at the solution, second-order accurate for an approximate
        # one, and free of the cancellation that the electrode sums suffer
        # when a strong branch joins nearly equal potentials.
        active = self.reduction.branches
        power = dissipated_power(self.contacts.pairs[active], k[active], solved)
        current = power / voltage
        value = current * self.length / (voltage * self.area)
        if not (np.isfinite(value) and value > 0):
            raise NonFiniteError(f"the solve gave no finite current (kappa_eff = {value})")
        conservation = abs(i_top + i_bottom) / current
        potentials = self.reduction.fill_potentials(solved)
        seconds = dict(self.seconds, assembly=assembly, solve=report.seconds,
                       total=sum(self.seconds.values()) + time.perf_counter() - start)
        return Effective(
            value=float(value),
            current=float(current),
            current_top=i_top,
            current_bottom=i_bottom,
            conservation=conservation,
            voltage=float(voltage),
            length=self.length,
            area=self.area,
            conductivity=float(conductivity),
            potentials=_readonly(potentials),
            conductances=_readonly(k),
            scene=self,
            solver=report,
            seconds=seconds,
        )

    def _explicit(self, system: Any, k: np.ndarray, options: ExplicitOptions, rtol: float,
                  guess: np.ndarray | None) -> SolverReport:
        if options.capacitance == "mass":
            capacitances = particle_capacitances(self.packing.radii[system.free],
                                                 density=options.density,
                                                 specific_capacity=options.specific_capacity)
        else:
            # C_i proportional to sum_j K_ij; the scale is arbitrary, choose
            # the mass-based mean so that dt keeps a physical magnitude.
            mass_based = particle_capacitances(self.packing.radii[system.free],
                                               density=options.density,
                                               specific_capacity=options.specific_capacity)
            diagonal = system.matrix.diagonal()
            capacitances = diagonal * (np.mean(mass_based) / np.mean(diagonal))
        number = np.full(self.packing.n, -1, dtype=np.int64)
        number[system.free] = np.arange(system.free.size)
        keep = self.active_contacts
        dt = time_step(system, capacitances, options.dt,
                       branch_pairs=number[self.contacts.pairs[keep]],
                       branch_conductances=k[keep])
        record = None
        if options.record_nodes:
            nodes = np.asarray(options.record_nodes)
            if np.any((nodes < 0) | (nodes >= self.packing.n)):
                raise InputError("record_nodes out of range")
            record = number[nodes]
            if np.any(record < 0):
                raise InputError("record_nodes must be free (non-electrode, conducting) particles")
        try:
            report = solve_explicit(system, capacitances, dt=dt, stopping=options.stopping,
                                    beta=options.beta, rtol=rtol,
                                    max_iterations=options.max_iterations, record=record,
                                    x0=guess)
        except ConvergenceError as error:
            history = getattr(error, "history", None)
            if history is not None:
                history["dt"] = np.array(dt)
                history["stability_bound"] = np.array(2.0 / spectral_radius(system, capacitances))
            raise
        history = dict(report.history, dt=np.array(dt))
        return dataclasses.replace(report, history=history)


@dataclasses.dataclass(frozen=True)
class Effective:
    """The effective conductivity of a packing and how it was obtained.

    Sign convention: the top electrode is at ``voltage``, the bottom one at
    0 V; electrode currents are positive when they flow into the network,
    so ``current_top > 0 > current_bottom``.

    Attributes
    ----------
    value : float
        kappa_eff = I L / (dV A), Eq. 28 [S/m].
    current : float
        I = P / dV with P = sum K_ij (V_i - V_j)^2 the dissipated power; it
        equals I_top = -I_bottom at the exact solution, is second-order
        accurate for an approximate one, and loses no digits to cancellation [A].
    current_top, current_bottom : float
        Electrode currents of Eq. 16 [A].
    conservation : float
        ``|I_top + I_bottom| / I`` (Eq. 31 demands 0) [-].
    voltage : float
        dV [V].
    length, area : float
        L [m] and A [m^2] of Eq. 28 (convention: docs/conventions.md).
    conductivity : float
        Bulk conductivity kappa used [S/m].
    potentials : (n,) ndarray
        Potential of every particle, NaN for removed (floating) ones [V].
    conductances : (m,) ndarray
        Branch conductance of every contact of ``scene.contacts`` [S].
    scene : Scene
        The geometry (contacts, necks, electrodes, removed particles).
    solver : SolverReport
        Method, iterations, residual norm, error estimate, seconds, history.
    seconds : dict
        Wall time per stage: contacts, necks, electrodes, network, assembly, solve, total [s].
    """

    value: float
    current: float
    current_top: float
    current_bottom: float
    conservation: float
    voltage: float
    length: float
    area: float
    conductivity: float
    potentials: np.ndarray
    conductances: np.ndarray
    scene: Scene
    solver: SolverReport
    seconds: dict

    @property
    def relative(self) -> float:
        """kappa_eff / kappa [-]."""
        return self.value / self.conductivity

    @property
    def n_removed(self) -> int:
        """Particles removed because they float (not joined to both electrodes) [-]."""
        return self.scene.reduction.n_floating

    @property
    def n_pruned(self) -> int:
        """Dead-end particles removed before the solve (no current; potential kept) [-]."""
        return self.scene.reduction.n_pruned

    @property
    def n_capped_necks(self) -> int:
        """Contacts flagged by the neck cap [-]."""
        return self.scene.n_capped_necks

    @property
    def n_corrected_particles(self) -> int:
        """Particles whose necks the correction reduced [-]."""
        return self.scene.n_corrected_particles

    def branch_currents(self) -> np.ndarray:
        """Return the current in each contact, ``pairs[:, 0]`` to ``pairs[:, 1]`` [A].

        Contacts removed before the solve (floating or dead-end) carry 0.
        """
        potentials = np.nan_to_num(self.potentials, nan=0.0)
        flow = branch_currents(self.scene.contacts.pairs, self.conductances, potentials)
        flow[~self.scene.active_contacts] = 0.0
        return flow

    def joule_power(self) -> np.ndarray:
        """Return the Joule power of each particle: half of each incident K dV^2 [W]."""
        heat = 0.5 * self.branch_currents() ** 2 / self.conductances
        return self._per_particle(heat)

    def particle_currents(self) -> np.ndarray:
        """Return the current through each particle: half the sum of |branch currents| [A]."""
        return self._per_particle(0.5 * np.abs(self.branch_currents()))

    def kirchhoff_residuals(self) -> np.ndarray:
        """Return the net current leaving each particle, ``(K V)_i``: ~0 at free particles [A]."""
        potentials = np.nan_to_num(self.potentials, nan=0.0)
        active = np.where(self.scene.active_contacts, self.conductances, 0.0)
        return node_currents(self.scene.contacts.pairs, active, potentials)

    def _per_particle(self, values: np.ndarray) -> np.ndarray:
        pairs, n = self.scene.contacts.pairs, self.scene.packing.n
        return (np.bincount(pairs[:, 0], weights=values, minlength=n)
                + np.bincount(pairs[:, 1], weights=values, minlength=n))

    def summary(self) -> dict[str, Any]:
        """Return the scalar facts as a JSON-ready mapping."""
        scene = self.scene
        return {
            "value": self.value,
            "relative": self.relative,
            "current": self.current,
            "current_top": self.current_top,
            "current_bottom": self.current_bottom,
            "conservation": self.conservation,
            "voltage": self.voltage,
            "length": self.length,
            "area": self.area,
            "conductivity": self.conductivity,
            "axis": scene.axis,
            "neck": scene.neck,
            "n_particles": scene.packing.n,
            "n_contacts": len(scene.contacts),
            "n_top": int(scene.top.size),
            "n_bottom": int(scene.bottom.size),
            "n_removed": self.n_removed,
            "largest_floating_cluster": scene.reduction.largest_floating_cluster,
            "n_pruned": self.n_pruned,
            "n_capped_necks": self.n_capped_necks,
            "n_corrected_particles": self.n_corrected_particles,
            "solver": self.solver.name,
            "iterations": self.solver.iterations,
            "residual_norm": self.solver.residual_norm,
            "error_estimate": self.solver.error_estimate,
            "seconds": dict(self.seconds),
        }

    def __str__(self) -> str:
        s = self.summary()
        lines = [
            f"effective conductivity  {s['value']:.6e} S/m  ({s['relative']:.4%} of bulk)",
            f"current                 {s['current']:.6e} A  (top {s['current_top']:.6e}, "
            f"bottom {s['current_bottom']:.6e})",
            f"conservation            {s['conservation']:.2e}  |I_top + I_bottom| / I",
            f"length, area            {s['length']:.6e} m, {s['area']:.6e} m^2 (axis {s['axis']})",
            f"particles, contacts     {s['n_particles']}, {s['n_contacts']}  "
            f"(electrodes: {s['n_top']} top, {s['n_bottom']} bottom)",
            f"removed particles       {s['n_removed']} floating (largest cluster "
            f"{s['largest_floating_cluster']}), {s['n_pruned']} dead-end pruned",
            f"necks ({s['neck']})  {s['n_capped_necks']} capped at r_min, "
            f"{s['n_corrected_particles']} particles corrected",
            f"solver                  {s['solver']}: {s['iterations']} iterations, residual "
            f"{s['residual_norm']:.2e} A, error estimate {s['error_estimate']:.1e}",
            "time                    " + ", ".join(
                f"{key} {value:.3f} s" for key, value in s["seconds"].items()),
        ]
        return "\n".join(lines)


def _readonly(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _check_conductivity(conductivity: float) -> None:
    if not (isinstance(conductivity, int | float | np.floating) and np.isfinite(conductivity)
            and conductivity > 0):
        raise InputError(f"conductivity must be a finite number > 0 [S/m], got {conductivity!r}")


def _check_grain_boundary(layer: tuple[float, float] | None) -> tuple[float, float] | None:
    if layer is None:
        return None
    try:
        thickness, factor = (float(v) for v in layer)
    except (TypeError, ValueError):
        raise InputError(
            f"grain_boundary must be None or (thickness [m], factor [-]), got {layer!r}"
        ) from None
    if not (np.isfinite(thickness) and thickness > 0 and np.isfinite(factor) and factor > 0):
        raise InputError(
            f"grain_boundary thickness and factor must be finite and > 0, got {layer!r}"
        )
    return thickness, factor


def _particle_law(law: str | ParticleLaw) -> ParticleLaw:
    return particle_law(law)


def _neck_name(neck: str | NeckRule) -> str:
    return neck if isinstance(neck, str) else getattr(neck, "__name__", "callable")


def prepare(packing: Packing, *, neck: str | NeckRule = "constant_volume", correction: bool = True,
            axis: int = 2, electrodes: tuple[np.ndarray, np.ndarray] | None = None,
            prune: bool = True) -> Scene:
    """Build the geometry of the conduction problem (everything but conductances).

    Parameters
    ----------
    packing : Packing
        The spheres.
    neck : {"constant_volume", "coble"} or callable
        Neck rule ``rule(r_i, r_j, h) -> a`` [m].  Results above
        ``min(r_i, r_j)`` are capped there and counted.
    correction : bool
        Apply the grain-boundary-fraction correction (Eqs. 22-25).  Skipped
        (no work) when no particle has f > 1.
    axis : int
        Direction of the current [-].
    electrodes : (top, bottom) int arrays, optional
        Electrode particles; default :func:`refdem.electrodes.touching`.
    prune : bool
        Remove dead-end trees before the solve (they carry no current).

    Returns
    -------
    Scene

    Raises
    ------
    NoContactsError, ElectrodeError, NoPathError, CoincidentCentresError
    """
    if not isinstance(packing, Packing):
        raise InputError(f"packing must be a refdem.Packing, got {type(packing).__name__}")
    if axis not in (0, 1, 2):
        raise InputError(f"axis must be 0, 1 or 2, got {axis!r}")
    rule = neck_module.neck_rule(neck)
    seconds = {}
    start = time.perf_counter()
    contacts = find_contacts(packing)
    seconds["contacts"] = time.perf_counter() - start
    if len(contacts) == 0:
        raise NoContactsError(f"no two of the {packing.n} particles overlap: there is no network")
    start = time.perf_counter()
    necks = neck_module.contact_necks(contacts.pairs, contacts.overlaps, packing.radii, neck=rule,
                                      correction=correction)
    neck_radii, capped, alpha = necks.neck_radii, necks.capped, necks.alpha
    seconds["necks"] = time.perf_counter() - start
    start = time.perf_counter()
    if electrodes is None:
        top, bottom = touching(packing, axis=axis)
    else:
        try:
            top, bottom = (np.asarray(index) for index in electrodes)
        except (TypeError, ValueError):
            raise InputError("electrodes must be None or (top_indices, bottom_indices)") from None
    reduction = reduce_network(contacts.pairs, packing.n, top, bottom, prune=prune)
    top, bottom = np.unique(top), np.unique(bottom)
    seconds["network"] = time.perf_counter() - start
    position = packing.centers[:, axis]
    length = float(np.mean(position[top]) - np.mean(position[bottom]))
    if not length > 0:
        raise InputError(
            f"the top electrode must lie above the bottom one along axis {axis}: "
            f"L = {length:.6g} m"
        )
    return Scene(packing=packing, contacts=contacts, neck_radii=_readonly(neck_radii),
                 capped=_readonly(capped), alpha=_readonly(np.asarray(alpha, dtype=float)),
                 top=_readonly(top), bottom=_readonly(bottom), reduction=reduction, axis=axis,
                 length=length, area=packing.cross_section(axis), neck=_neck_name(neck),
                 seconds=seconds)


def effective_conductivity(packing: Packing, *, conductivity: float,
                           neck: str | NeckRule = "constant_volume", correction: bool = True,
                           grain_boundary: tuple[float, float] | None = None, axis: int = 2,
                           voltage: float = DEFAULT_VOLTAGE,
                           electrodes: tuple[np.ndarray, np.ndarray] | None = None,
                           solver: str = "auto", rtol: float = 1e-10,
                           particle_law: str | ParticleLaw = "hemisphere",
                           explicit: ExplicitOptions | None = None,
                           max_iterations: int | None = None) -> Effective:
    """Effective conductivity of a packing (Eq. 28).

    Parameters
    ----------
    packing : Packing
        The spheres and their domain.
    conductivity : float
        Bulk conductivity kappa [S/m].
    neck : {"constant_volume", "coble"} or callable
        Neck rule (MODEL.md 2).
    correction : bool
        Grain-boundary-fraction correction (Eqs. 22-25).
    grain_boundary : (thickness [m], factor [-]) or None
        Grain-boundary layer of Eq. 26; None leaves it out.
    axis : int
        Direction of the current [-].
    voltage : float
        Potential of the top electrode; the bottom one is at 0 V [V].
    electrodes : (top, bottom) int arrays, optional
        Electrode particles; default: those touching the planes
        (:mod:`refdem.electrodes`).
    solver : {"auto", "direct", "direct-cholmod", "direct-superlu", "cg", "amg", "explicit"}
        Linear solver (:func:`refdem.solvers.solve`, :mod:`refdem.explicit`).
    rtol : float
        Target relative accuracy of kappa_eff for the iterative solvers [-].
    particle_law : str or callable
        Particle conductance law, default Eq. 19 ("hemisphere").
    explicit : ExplicitOptions, optional
        Options of the explicit scheme.
    max_iterations : int, optional
        Budget of the CG solvers [-].

    Returns
    -------
    Effective
    """
    scene = prepare(packing, neck=neck, correction=correction, axis=axis, electrodes=electrodes)
    return scene.effective_conductivity(conductivity=conductivity, grain_boundary=grain_boundary,
                                        particle_law=particle_law, voltage=voltage, solver=solver,
                                        rtol=rtol, explicit=explicit,
                                        max_iterations=max_iterations)
