r"""The effective conductivity along a DEM trajectory: every frame of a dump, or a series of files.

::

    dump frames / files --read_frames--> Packing per frame (domain: frame_domain)
        --conductivity_trajectory (a generator)--> FrameResult per frame
             (each solve warm-started from the previous frame's potentials,
              matched by particle id)
        --write_table--> CSV and JSON;  --plot--> kappa against porosity and timestep

:func:`conductivity_trajectory` yields one :class:`FrameResult` per frame as
soon as it is solved.  The warm start matters to the iterative solvers only
(the answer is the same; ``docs/trajectory.md`` measures the iterations it
saves): the previous frame's potential of each particle is the starting
guess of the same particle, matched by ``metadata["ids"]`` when both frames
have ids, by position in the file when both have the same number of
particles and no ids, and not at all otherwise.

:class:`refdem.io.recorder.DumpRecorder` writes frames as a LAMMPS text dump (``ITEM: ATOMS id x
y z radius``, shortest round-trip decimals, the die's bounding box in ``ITEM:
BOX BOUNDS``); :func:`refdem.samples.hot_press` calls it every k-th step
(``refdem generate --trajectory FILE``).  A dump holds a box only; the
``"auto"`` rule of :func:`frame_domain` takes the cylinder inscribed in the
box when the spheres fill it (a cylindrical die; the rule of
:func:`refdem.geometry.domain.inscribed_cylinder`), and the box otherwise.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

import numpy as np

from ..errors import InputError, NoContactsError, NoPathError
from ..geometry.domain import inscribed_cylinder
from ..geometry.packing import Box, Cylinder, Packing
from ..geometry.periodic import periodic_axes
from ..models.base import DEFAULT_RTOL, Model
from ..models.bounds import POROSITY_SAMPLES
from ..models.conductance import GrainBoundary, check_conductivity, check_grain_boundary
from ..models.registry import resolve
from ..models.scene import prepare
from ..samples.progress import Progress
from ..solvers.solution import DEFAULT_VOLTAGE, check_rtol, check_voltage
from .homogenisation import periodic_union_porosity
from .tensor import conductivity_tensor

__all__ = ["COLUMNS", "FrameResult", "UnreadableFrame", "conductivity_trajectory", "frame_domain",
           "plot", "read_frames", "table_rows", "write_table", "WALL_TOLERANCE"]

#: The "auto" domain rule's former tolerance (relative to the cylinder's radius) [-]: the
#: rule is now refdem.geometry.domain.inscribed_cylinder's (5 % of the median radius); the
#: name stays for scripts that import it.
WALL_TOLERANCE = 1e-6
#: Columns of the output table, in order.
#: ``porosity_union`` (with its Monte Carlo standard error) is the porosity of the union of
#: the spheres (the bounds behind ``warnings`` use the modelled solid's: this one less the
#: neck fills' new solid for a neck rule that fills, refdem.models.bounds.solid_porosity;
#: a periodic cell's, this one); ``porosity_sum_of_spheres`` is
#: the paper's ``1 - sum of sphere volumes / domain volume``, which counts overlap lenses
#: twice and turns negative when they exceed the pores.
COLUMNS = ("frame", "timestep", "source", "n_particles", "n_contacts", "porosity_union",
           "porosity_union_error", "porosity_sum_of_spheres", "kappa", "relative",
           "error_estimate", "conservation", "solver", "iterations", "warm_start", "seconds",
           "domain", "warnings", "note")


@dataclasses.dataclass(frozen=True)
class UnreadableFrame:
    """A frame of a dump that cannot be read (truncated, cut off): :func:`read_frames` yields it.

    :func:`conductivity_trajectory` turns it into a row with kappa NaN and the
    reason in ``note``, and goes on with the next frame.

    Attributes
    ----------
    source : str
        The file [-].
    index : int
        Position of the frame in that file, 0 first [-].
    timestep : int or None
        Its ``ITEM: TIMESTEP`` where the file says [-].
    problem : str
        Why it cannot be read (the reader's message, naming the file and line).
    """

    source: str
    index: int
    timestep: int | None
    problem: str


def frame_domain(packing: Packing, rule: str = "auto") -> Packing:
    """Give a frame the domain its porosity and cross-section are measured in.

    Parameters
    ----------
    packing : Packing
        A frame; a dump gives it the Box of its ``ITEM: BOX BOUNDS``.
    rule : {"auto", "box", "cylinder"}
        "box": keep the domain (a frame without one keeps none); "cylinder": the z-axis cylinder inscribed in
        the box (its x and y sides must be equal); "auto": that cylinder when
        the box is square in x-y, not periodic and the spheres fill the
        cylinder (:func:`refdem.geometry.domain.inscribed_cylinder`: every
        sphere inside it and one at its wall, to 5 % of the median radius;
        the rule ``refdem conductivity`` infers a domain by), else the box;
        a frame without a domain gets that cylinder too when the spheres
        fill the one inscribed in their bounding box.

    Returns
    -------
    Packing
        With ``metadata["domain_rule"]`` saying which domain was taken.
    """
    if rule not in ("auto", "box", "cylinder"):
        raise InputError(f"domain rule must be 'auto', 'box' or 'cylinder', got {rule!r}")
    box = packing.domain
    if rule == "auto" and box is None:
        # no domain (a CSV frame): the cylinder the spheres fill, as refdem conductivity infers
        inferred = inscribed_cylinder(packing)
        if inferred is not None:
            return dataclasses.replace(packing.with_domain(inferred), metadata={
                **packing.metadata, "domain_rule": "inscribed cylinder"})
    if rule == "box" or not isinstance(box, Box):
        if rule == "cylinder":
            raise InputError("the 'cylinder' rule needs a frame with a Box domain")
        return dataclasses.replace(packing, metadata={**packing.metadata, "domain_rule": "as given"})
    lower, upper = box.lower, box.upper
    half = 0.5 * (upper[:2] - lower[:2])
    square = abs(half[0] - half[1]) <= 1e-9 * half[0]
    if rule == "cylinder" and not square:
        raise InputError(f"the box is {2 * half[0]:.6g} x {2 * half[1]:.6g} m in x-y: no "
                         "inscribed cylinder (the sides must be equal)")
    cylinder = Cylinder(float(half[0]), float(lower[2]), float(upper[2]),
                        center=0.5 * (lower[:2] + upper[:2]))
    if rule == "auto":
        periodic = any(str(flag).lower() == "pp" for flag in packing.metadata.get("boundary", ()))
        # the rule of every other path (refdem.geometry.domain.infer_domain)
        inferred = None if periodic else inscribed_cylinder(packing)
        if inferred is None:
            return dataclasses.replace(packing, metadata={**packing.metadata,
                                                          "domain_rule": "box"})
        cylinder = inferred
    return dataclasses.replace(packing.with_domain(cylinder),
                               metadata={**packing.metadata, "domain_rule": "inscribed cylinder"})


def read_frames(paths: Sequence[str | os.PathLike], *, length_unit: float | str | None = 1.0,
                format: str | None = None, domain: str = "auto",
                columns: dict[str, str] | None = None) -> Iterator[Packing]:
    """Read the frames of a trajectory: every frame of each dump, one packing per other file.

    Parameters
    ----------
    paths : sequence of paths
        LAMMPS/LIGGGHTS dumps (every frame, in file order) or single-packing
        files (YADE, CSV, VTU, npz), in the order given.
    length_unit : float, str or None
        Length of one file unit [m]; None: each reader's default (the unit a
        CSV header states, else metres).
    format : str, optional
        File format if the extension is not enough (:func:`refdem.io.read_packing`).
    domain : {"auto", "box", "cylinder"}
        :func:`frame_domain` rule.
    columns : dict, optional
        CSV column map (:func:`refdem.io.parse_columns`), for the CSV files
        (the other files of the trajectory are read without it).

    Yields
    ------
    Packing or UnreadableFrame
        An :class:`UnreadableFrame` for each frame of a dump that cannot be
        read (a truncated last frame of a running simulation), in its place.
    """
    from .. import io

    # One pass over each dump, frame by frame, so that one bad frame (a running
    # simulation's last, still being written) spoils only itself.
    unit = 1.0 if length_unit is None else io.length_unit_factor(length_unit)
    options: dict = {} if length_unit is None else {"length_unit": length_unit}
    for path in paths:
        name = os.fspath(path)
        if not is_dump(name, format):
            extra = dict(options)
            if columns is not None and (format or os.path.splitext(name)[1][1:]).lower() == "csv":
                extra["columns"] = columns
            yield frame_domain(io.read_packing(name, format=format, **extra), domain)
            continue
        for listed, frame in io.iter_lammps_dump_frames(name, length_unit=unit):
            if isinstance(frame, InputError):
                yield UnreadableFrame(source=name, index=listed.index, timestep=listed.timestep,
                                      problem=" ".join(str(frame).split()))
                continue
            yield frame_domain(frame, domain)


#: Format names and extensions that refdem.io.read_packing reads as LAMMPS/LIGGGHTS dumps.
DUMP_FORMATS = ("lammps", "lammps_dump", "liggghts", "dump")
DUMP_EXTENSIONS = (".dump", ".lammpstrj", ".liggghts")


def is_dump(name: str, format: str | None) -> bool:
    """Whether a trajectory file is a dump (every frame is read) rather than one packing."""
    if format is not None:
        return format.lower() in DUMP_FORMATS
    return name.lower().endswith(DUMP_EXTENSIONS)


@dataclasses.dataclass(frozen=True, eq=False)
class FrameResult:
    """One frame of a trajectory and its effective conductivity.

    Attributes
    ----------
    frame : int
        Position in the trajectory, 0 first [-].
    timestep : int or None
        The dump's ``ITEM: TIMESTEP`` (None for other files) [-].
    source : str
        The file [-].
    n_particles, n_contacts : int
        Counts [-].
    porosity : float
        Sum-of-spheres porosity in the frame's domain, the paper's definition
        (negative when the overlap lenses exceed the pores) [-]; the table
        calls it ``porosity_sum_of_spheres``.
    kappa : float
        kappa_eff along the axis [S/m]; NaN when no path joins the electrodes.
    relative : float
        kappa / kappa_bulk [-].
    error_estimate : float
        The solver's estimate of the relative error of kappa [-].
    conservation : float
        |I_top + I_bottom| / I, or the periodic solve's net current at the fixed nodes [-].
    solver : str
        Method used [-].
    iterations : int
        Its iterations [-].
    warm_start : float
        Fraction of the particles that started from the previous frame's potential [-].
    seconds : float
        Wall time of the frame (contacts to kappa) [s].
    note : str
        Why kappa is NaN (no path, no contacts, an unreadable frame), or "".
    result : Effective, ConductivityTensor or None
        The full result (None when there is no value).
    porosity_union, porosity_union_error : float
        Porosity of the union of the spheres in the frame's domain (images of
        the spheres that wrap included, for a periodic cell) and its Monte Carlo
        standard error [-] (the bounds behind ``warnings`` use the modelled
        solid's porosity, :attr:`refdem.Effective.solid`: this one less the
        neck fills' new solid for a neck rule that fills); NaN for an
        unreadable frame.
    warnings : tuple of str
        The result's warnings on kappa along the axis (a value above a bound
        of a porous body: physically impossible) [-].
    domain : str
        The frame's domain and how it was chosen (:func:`frame_domain`), e.g.
        "cylinder (inscribed cylinder)" [-].
    """

    frame: int
    timestep: int | None
    source: str
    n_particles: int
    n_contacts: int
    porosity: float
    kappa: float
    relative: float
    error_estimate: float
    conservation: float
    solver: str
    iterations: int
    warm_start: float
    seconds: float
    note: str
    result: Any
    porosity_union: float = math.nan
    porosity_union_error: float = math.nan
    warnings: tuple[str, ...] = ()
    domain: str = ""

    def row(self) -> dict[str, Any]:
        """The table row (:data:`COLUMNS`; ``warnings`` a list)."""
        facts = {name: getattr(self, name) for name in COLUMNS
                 if name not in ("porosity_sum_of_spheres", "warnings")}
        facts.update(porosity_sum_of_spheres=self.porosity, warnings=list(self.warnings))
        return {name: facts[name] for name in COLUMNS}


def _guess(packing: Packing, previous: Packing | None, states: np.ndarray | None
           ) -> tuple[np.ndarray | None, float]:
    """Starting states for ``packing`` from the previous frame's, matched by id [V, V/m].

    ``states`` are the previous result's :attr:`refdem.Effective.states`:
    potentials ``(n,)``, or potentials and body fields ``(n, 4)`` for the exact
    multicontact model; particles without a match start at NaN (0).
    """
    if previous is None or states is None:
        return None, 0.0
    ids, old_ids = packing.metadata.get("ids"), previous.metadata.get("ids")
    states = np.asarray(states, dtype=float)
    if ids is not None and old_ids is not None:
        ids, old_ids = np.asarray(ids), np.asarray(old_ids)
        order = np.argsort(old_ids, kind="stable")
        where = np.searchsorted(old_ids[order], ids)
        where = np.minimum(where, max(old_ids.size - 1, 0))
        same = old_ids[order][where] == ids
        guess = np.full((packing.n, *states.shape[1:]), np.nan)
        guess[same] = states[order[where[same]]]
    elif ids is None and old_ids is None and packing.n == previous.n:
        guess = np.array(states, dtype=float)
    else:
        return None, 0.0
    potentials = guess if guess.ndim == 1 else guess[:, 0]
    return guess, float(np.mean(np.isfinite(potentials)))


def conductivity_trajectory(frames: Iterable[Packing], *, conductivity: float,
                            neck: str | Callable = "constant_volume", correction: bool = True,
                            grain_boundary: GrainBoundary | None = None,
                            particle_law: str | Callable[..., Any] | Model = "hemisphere",
                            axis: int = 2, voltage: float = DEFAULT_VOLTAGE, solver: Any = "auto",
                            rtol: float = DEFAULT_RTOL, periodic: Any = "auto",
                            warm_start: bool = True,
                            progress: Callable | None = None, total: int | None = None
                            ) -> Iterator[FrameResult]:
    """Yield kappa_eff of every frame, each solve warm-started from the previous frame.

    Parameters
    ----------
    frames : iterable of Packing
        The trajectory (:func:`read_frames`, or packings of your own).
    conductivity, neck, correction, grain_boundary, particle_law, voltage, solver, rtol
        The model and solver, as in :func:`refdem.effective_conductivity` (every model;
        the exact multicontact model warm-starts its body fields too).
    axis : int
        Direction of the current [-].
    periodic : see :func:`refdem.periodic.periodic_axes`
        A frame with a periodic axis is solved by :func:`refdem.conductivity_tensor`
        (homogenised along ``axis`` if that axis wraps, else electrodes on the
        minimum-image network), without a warm start.
    warm_start : bool
        Start each solve from the previous frame's states (potentials, and
        the body fields of the exact multicontact model), matched by id.
    progress : callable, optional
        Receives a :class:`refdem.samples.Progress` after every frame
        (``message``: frame i of n, rate, time left).
    total : int, optional
        Number of frames, for the progress reports (default ``len(frames)`` if defined).

    Yields
    ------
    FrameResult
    """
    model = resolve(particle_law)
    # The arguments are checked once, before the first frame (every solve checks them again).
    conductivity = check_conductivity(conductivity)
    grain_boundary = check_grain_boundary(grain_boundary)
    voltage, rtol = check_voltage(voltage), check_rtol(rtol)
    solver = model.check_method(solver)
    if isinstance(axis, bool) or axis not in (0, 1, 2):
        raise InputError(f"axis must be 0, 1 or 2, got {axis!r}")
    if not isinstance(warm_start, bool):
        raise InputError(f"warm_start must be True or False, got {warm_start!r}")
    if total is None and hasattr(frames, "__len__"):
        total = len(frames)  # type: ignore[arg-type]
    started = time.perf_counter()
    previous: Packing | None = None
    states: np.ndarray | None = None
    for index, packing in enumerate(frames):
        start = time.perf_counter()
        if isinstance(packing, UnreadableFrame):
            yield FrameResult(frame=index, timestep=packing.timestep, source=packing.source,
                              n_particles=0, n_contacts=0, porosity=math.nan, kappa=math.nan,
                              relative=math.nan, error_estimate=math.nan, conservation=math.nan,
                              solver="", iterations=0, warm_start=0.0,
                              seconds=time.perf_counter() - start,
                              note=f"unreadable: {packing.problem}", result=None)
            _report(progress, index, total, started, None)
            continue
        if not isinstance(packing, Packing):
            raise InputError(f"frame {index} is not a refdem.Packing, got "
                             f"{type(packing).__name__}")
        axes = periodic_axes(packing, periodic)
        note, result, kappa, estimate, conservation = "", None, math.nan, math.nan, math.nan
        name, iterations, fraction, contacts = "", 0, 0.0, 0
        porosity, warnings = None, ()
        try:
            if any(axes):  # minimum-image contacts: the tensor's solves, no warm start
                result = conductivity_tensor(packing, conductivity=conductivity, neck=neck,
                                             correction=correction, grain_boundary=grain_boundary,
                                             particle_law=model, voltage=voltage,
                                             solver=solver, rtol=rtol, periodic=axes)
                kappa, contacts = float(result.tensor[axis, axis]), len(result.contacts)
                component = f"kappa_{'xyz'[axis] * 2} "
                warnings = tuple(line for line in result.warnings if line.startswith(component))
                if axes[axis]:
                    h = result.homogenised
                    estimate, conservation, name = h.error_estimate, h.conservation, h.solver
                    iterations, porosity = h.iterations, h.porosity
                else:
                    along = result.results["xyz"[axis]]
                    estimate, conservation = along.solver.error_estimate, along.conservation
                    name, iterations = along.solver.name, along.solver.iterations
                    porosity = along.porosity
                states = None
            else:
                scene = prepare(packing, neck=neck, correction=correction, axis=axis)
                contacts = len(scene.contacts)
                guess, fraction = _guess(packing, previous, states) if warm_start else (None, 0.0)
                result = model.effective_conductivity(
                    scene, conductivity=conductivity, grain_boundary=grain_boundary,
                    voltage=voltage, solver=solver, rtol=rtol, x0=guess)
                kappa, estimate = result.value, result.solver.error_estimate
                conservation, name = result.conservation, result.solver.name
                iterations, states = result.solver.iterations, result.states
                porosity, warnings = result.porosity, tuple(result.warnings)
        except NoPathError as error:
            note, states, result = f"no path: {error}", None, None
        except NoContactsError as error:
            note, states, result = f"no contacts: {error}", None, None
        if porosity is None:  # no result: the same estimate as the results' bounds
            porosity = (periodic_union_porosity(packing, axes, samples=POROSITY_SAMPLES)
                        if any(axes) else packing.union_porosity(samples=POROSITY_SAMPLES))
        previous = packing
        timestep = packing.metadata.get("timestep")
        yield FrameResult(frame=index, timestep=None if timestep is None else int(timestep),
                          source=str(packing.metadata.get("source", "")), n_particles=packing.n,
                          n_contacts=contacts, porosity=packing.porosity(), kappa=kappa,
                          relative=kappa / conductivity, error_estimate=estimate,
                          conservation=conservation, solver=name, iterations=iterations,
                          warm_start=fraction, seconds=time.perf_counter() - start, note=note,
                          result=result, porosity_union=float(porosity[0]),
                          porosity_union_error=float(porosity[1]), warnings=warnings,
                          domain=_domain_name(packing))
        _report(progress, index, total, started, packing.porosity())


def _domain_name(packing: Packing) -> str:
    """The frame's domain as the table names it: its kind and the rule that chose it."""
    kind = {Box: "box", Cylinder: "cylinder"}.get(type(packing.domain), "bounding box")
    rule = packing.metadata.get("domain_rule")
    return kind if rule is None else f"{kind} ({rule})"


def _report(progress: Callable | None, index: int, total: int | None, started: float,
            porosity: float | None) -> None:
    """Tell ``progress`` that frame ``index`` is done: frame i of n, rate, time left."""
    if progress is None:
        return
    done = index + 1
    elapsed = time.perf_counter() - started
    rate = done / elapsed if elapsed > 0 else math.inf
    if total:
        left = (total - done) / rate if rate > 0 else math.inf
        message = f"frame {done} of {total}, {rate:.2f} frames/s, {left:.0f} s left"
    else:
        message = f"frame {done}, {rate:.2f} frames/s"
    progress(Progress("trajectory", min(done / total, 1.0) if total else 0.0, done, porosity,
                      message))


def table_rows(results: Iterable[FrameResult]) -> list[dict[str, Any]]:
    """The output table: one row per frame with the :data:`COLUMNS`."""
    return [result.row() for result in results]


def write_table(results: Sequence[FrameResult], *, csv_path: str | os.PathLike | None = None,
                json_path: str | os.PathLike | None = None, overwrite: bool = False,
                facts: dict[str, Any] | None = None) -> list[str]:
    """Write the table as CSV and/or JSON (all or nothing; existing files only with ``overwrite``).

    Parameters
    ----------
    results : sequence of FrameResult
        The frames.
    csv_path, json_path : path, optional
        Targets.
    overwrite : bool
        Replace existing regular files.
    facts : dict, optional
        Extra entries of the JSON file (the model, the command).

    Returns
    -------
    list of str
        The files written.
    """
    from ..io import write_outputs

    rows = table_rows(results)
    facts = {**trajectory_provenance(results), **(facts or {})}
    outputs = table_outputs(rows, csv_path=csv_path, json_path=json_path, facts=facts)
    return write_outputs(outputs, overwrite=overwrite)


def trajectory_provenance(results: Sequence[FrameResult]) -> dict[str, Any]:
    """Return refdem's version, the model, its parameters, neck rule and correction of a trajectory.

    From the first frame that has a result (none: the version alone); the
    solver and the domain of every frame are columns of the table.
    """
    from ..io.tables import provenance

    for frame in results:
        result = frame.result
        if result is None:
            continue
        model = result.model
        necks = result.necks if hasattr(result, "necks") else result.scene.necks
        return provenance(model=None if model is None else model.name,
                          model_parameters={} if model is None else model.parameters(),
                          neck=necks.rule, correction=necks.corrected)
    return provenance()


def table_outputs(rows: Sequence[dict[str, Any]], *, csv_path: str | os.PathLike | None = None,
                  json_path: str | os.PathLike | None = None,
                  facts: dict[str, Any] | None = None) -> list[tuple[Any, Callable[[str], None]]]:
    """The (target, writer) pairs of :func:`write_table`, for :func:`refdem.io.write_outputs`.

    A caller that writes more files with the table (``refdem trajectory``: the
    figure) passes all of them to one :func:`~refdem.io.write_outputs`, so
    that the set is replaced whole or not at all.
    """
    import csv

    from ..io.tables import dumps

    outputs = []
    if csv_path is not None:
        def write_csv(target: str) -> None:
            with open(target, "w", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=COLUMNS)
                writer.writeheader()
                for row in rows:
                    writer.writerow({k: ("" if v is None else repr(v) if isinstance(v, float)
                                         else "; ".join(v) if isinstance(v, list) else v)
                                     for k, v in row.items()})
        outputs.append((csv_path, write_csv))
    if json_path is not None:
        text = dumps({**(facts or {}), "columns": list(COLUMNS), "frames": list(rows)},
                     indent=1) + "\n"

        def write_json(target: str) -> None:
            with open(target, "w") as handle:
                handle.write(text)
        outputs.append((json_path, write_json))
    return outputs


def plot(results: Sequence[FrameResult], *, conductivity: float | None = None,
         reference: Sequence[tuple[float, float, str]] = (), title: str = ""):
    """Kappa against porosity and against timestep (frame index without timesteps).

    Parameters
    ----------
    results : sequence of FrameResult
        The frames.
    conductivity : float, optional
        Bulk kappa [S/m]: plot kappa / kappa_bulk when given.
    reference : sequence of (porosity, kappa, label)
        Points to mark (e.g. the four bundled snapshots), the porosity the
        sum-of-spheres one, as the plot's [-, S/m, -].
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Frames whose value exceeds a bound of a porous body (``warnings``)
        are marked with a red cross in both panels.
    """
    from matplotlib.figure import Figure

    scale = 1.0 / conductivity if conductivity else 1.0
    label = "kappa_eff / kappa" if conductivity else "kappa_eff [S/m]"
    porosity = np.array([r.porosity for r in results])
    kappa = np.array([r.kappa for r in results]) * scale
    steps = np.array([r.frame if r.timestep is None else r.timestep for r in results], dtype=float)
    figure = Figure(figsize=(9, 3.6))
    left, right = figure.subplots(1, 2)
    flagged = np.array([bool(r.warnings) for r in results], dtype=bool)
    left.plot(porosity, kappa, ".-", label="trajectory")
    for k, (p, value, text) in enumerate(reference):
        left.plot([p], [value * scale], "s", ms=7, color=f"C{k + 1}", label=text)
    if flagged.any():
        left.plot(porosity[flagged], kappa[flagged], "x", ms=8, color="red",
                  label="above a bound (see warnings)")
        right.plot(steps[flagged], kappa[flagged], "x", ms=8, color="red")
    left.set_xlabel("porosity (sum of spheres)")
    left.set_ylabel(label)
    left.invert_xaxis()
    if reference or flagged.any():
        left.legend(fontsize=7)
    right.plot(steps, kappa, ".-")
    right.set_xlabel("timestep" if any(r.timestep is not None for r in results) else "frame")
    right.set_ylabel(label)
    twin = right.twinx()
    twin.plot(steps, porosity, ":", color="0.5")
    twin.set_ylabel("porosity (sum of spheres)", color="0.5")
    if title:
        figure.suptitle(title, fontsize=9)
    figure.tight_layout()
    return figure
