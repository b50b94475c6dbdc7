"""The paper's study (Nisar et al. 2024, section 4; MODEL.md 7): calibration and validation.

Pipeline::

    four snapshots (Table 1 porosities) --prepare--> Scene per sample (geometry, once;
        the paper's electrodes: the particles touching the planes)
        --kappa without grain boundary--> Fig. 8
        --calibrate eps / delta_gb on sample 2--> Fig. 9 (map), the fitted line
        --validate on samples 1, 3, 4--> Fig. 10
        --ablations, explicit run (Fig. 7), neck statistics (Fig. 6)

The grain-boundary conductance (Eq. 26) is ``K_c = eps kappa pi a^2 / delta_gb``:
only the ratio ``lam = eps / delta_gb`` [1/m] enters, so the calibration has
one parameter and the map's iso-lines are straight lines ``eps = lam delta_gb``
through the origin (:mod:`refdem.calibration`).  Every sweep over ``lam``
reuses each sample's contacts, necks and electrodes (a
:class:`~refdem.scene.Scene`) and warm-starts the solver from the previous
potentials.  Table 1 and the bulk conductivity come from
:mod:`refdem.experiment`.  (About 420 lines: the study's typed rows sit with
the code that fills them.)

:func:`run_study` does the whole study; :mod:`refdem.paper_report` writes its
folder (figures, ``summary.json``, ``summary.md``).
"""

from __future__ import annotations

import dataclasses
import math
import time
import types
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from scipy import optimize

from ..data.experiment import BULK_CONDUCTIVITY, TABLE1, Measurement
from ..errors import ConvergenceError, InputError, NonFiniteError, SolutionCheckError
from ..geometry.electrodes import layers, touching
from ..geometry.necks import NeckStatistics, neck_statistics
from ..geometry.packing import Packing
from ..models import ExactModel, Model, NetworkModel, StarModel
from ..models.bounds import SolidPorosity, solid_porosity
from ..models.conductance import GrainBoundary
from ..models.results import Effective
from ..models.scene import Scene, prepare
from ..problems.tensor import conductivity_tensor
from ..solvers.explicit import ExplicitOptions
from .calibration import (
    MAP_FACTORS,
    MAP_THICKNESSES,
    PAPER_EPS,
    PAPER_THICKNESS,
    RTOL,
    Calibration,
    RatioCurve,
    calibrate,
    calibration_map,
    check_estimator,
    kappa_at_ratio,
    measured,
    ratio_curve,
)
from .laws import LAWS, law_ratios

__all__ = [
    "AblationRow",
    "ESTIMATORS",
    "Need",
    "TensorRow",
    "BULK_CONDUCTIVITY",
    "CALIBRATION_SAMPLE",
    "Calibration",
    "ExplicitRun",
    "ExplicitStudy",
    "MAP_FACTORS",
    "MAP_THICKNESSES",
    "MODELS",
    "Measurement",
    "ModelStudy",
    "NECK_BINS",
    "PAPER_EPS",
    "PAPER_THICKNESS",
    "RTOL",
    "RatioCurve",
    "SampleResult",
    "Study",
    "TABLE1",
    "calibrate",
    "calibration_map",
    "paper_scene",
    "hashin_shtrikman_upper",
    "kappa_at_ratio",
    "ratio_curve",
    "run_study",
]

#: Sample the calibration is done on (Table 1 numbering).
CALIBRATION_SAMPLE = 2
#: The models of the study, (name, model): the paper's first.
MODELS = (("paper (1.08 half-particle per contact)", NetworkModel("hemisphere")),
          ("multicontact (refdem.models.star)", StarModel()),
          ("exact multicontact (refdem.models.exact)", ExactModel()))
#: Histogram edges of a / r_min for the study's neck statistics (Fig. 6) [-].
NECK_BINS = np.linspace(0.0, 1.0, 41)
#: What the study can compare with Table 1: the :class:`Effective` field and why.
ESTIMATORS = {
    "value": "electrode to electrode (Eq. 28, the paper's definition)",
    "value_interior": ("the interior estimator (the potential's slope over the central half "
                       "of the height): the counterpart of the four-point probe that measured "
                       "Table 1, free of the electrode layers"),
}


def hashin_shtrikman_upper(porosity: float | np.ndarray, conductivity: float = BULK_CONDUCTIVITY):
    """Hashin-Shtrikman upper bound for insulating pores: ``kappa 2 (1 - p) / (2 + p)`` [S/m]."""
    p = np.asarray(porosity, dtype=float)
    return conductivity * 2.0 * (1.0 - p) / (2.0 + p)


@dataclasses.dataclass(frozen=True)
class SampleResult:
    """One sample of the study."""

    sample: int
    porosity: float  # of the snapshot (sum of sphere volumes)
    porosity_target: float  # Table 1
    kappa_experiment: float
    kappa_no_gb: float
    kappa_gb: float
    rel_error: float  # (kappa_gb - kappa_experiment) / kappa_experiment
    rel_error_no_gb: float
    role: str  # "calibration" or "validation"
    n_particles: int
    n_contacts: int
    n_removed: int
    n_capped_necks: int
    n_corrected_particles: int
    conservation: float
    #: what ``porosity`` is: "sum of spheres" (the paper's) or "union" (a mass-conserving sample)
    porosity_definition: str = "sum of spheres"
    #: both estimators of the solves (``kappa_no_gb`` and ``kappa_gb`` are the compared one) [S/m]
    kappa_electrodes_no_gb: float = math.nan
    kappa_electrodes_gb: float = math.nan
    kappa_interior_no_gb: float = math.nan
    kappa_interior_gb: float = math.nan


@dataclasses.dataclass(frozen=True)
class Need:
    """What one sample needs of the grain boundary to meet Table 1 exactly (one model).

    ``share`` is the part of the sample's resistance the layer must carry,
    ``1 - kappa_experiment / kappa_no_gb`` (the compared estimator); ``ratio``
    the eps / delta_gb [1/m] that meets the sample alone (None where no ratio
    can: the model is below the experiment without grain boundary).
    """

    sample: int
    share: float  # [-]
    ratio: float | None  # [1/m]


@dataclasses.dataclass(frozen=True)
class LawResult:
    """A one-parameter grain-boundary law (:mod:`refdem.study.laws`) calibrated on sample 2.

    ``ratios`` are the eps / delta_gb of the samples [1/m], ``kappa`` the
    compared estimator at them [S/m], ``rel_error`` against Table 1;
    ``parameter`` the law's one fitted number (its unit in the law's text).
    """

    name: str
    title: str
    parameter_name: str
    parameter: float
    ratios: tuple[float, ...]
    kappa: tuple[float, ...]
    rel_error: tuple[float, ...]

    @property
    def max_validation_error(self) -> float:
        """The largest |error| over the validation samples [-]."""
        return max(abs(e) for k, e in enumerate(self.rel_error) if k != CALIBRATION_SAMPLE - 1)


@dataclasses.dataclass(frozen=True)
class TensorRow:
    """kappa_zz and kappa_xx of one sample and model (:func:`refdem.conductivity_tensor`) [S/m].

    The cylinder's z solve and the inscribed box's x, y and z solves, each
    electrode to electrode (the tensor's default electrodes, the outer
    layers) and by the interior estimator; ``grain_boundary`` None or the
    model's calibrated ratio [1/m].
    """

    sample: int
    particle_law: str
    ratio: float | None
    zz: float
    zz_interior: float
    xx: float
    xx_interior: float
    yy: float
    yy_interior: float
    zz_box: float
    zz_box_interior: float

    @property
    def anisotropy_interior(self) -> float:
        """kappa_zz / kappa_xx of the inscribed box by the interior estimator (like with like) [-]."""
        return self.zz_box_interior / (0.5 * (self.xx_interior + self.yy_interior))


@dataclasses.dataclass(frozen=True)
class AblationRow:
    """One variant of the model, recalibrated on sample 2 (kappa in S/m, errors relative).

    ``eps_over_delta``, ``kappa_gb``, ``rel_error`` and ``max_validation_error``
    are None when the variant cannot be calibrated (``note`` says why).
    """

    name: str
    kappa_no_gb: tuple[float, ...]
    eps_over_delta: float | None = None  # [1/m]
    kappa_gb: tuple[float, ...] | None = None
    rel_error: tuple[float, ...] | None = None
    max_validation_error: float | None = None
    note: str = ""


@dataclasses.dataclass(frozen=True, eq=False)
class ExplicitRun:
    """One run of the paper's explicit scheme (Fig. 7) against a converged reference."""

    label: str
    outcome: str  # "stopped", "stopped; refused by the solution check: ..." or "failed: ..."
    iterations: int
    kappa: float  # at the stop [S/m] (NaN when it failed)
    error_at_stop: float  # |kappa / reference - 1| [-]
    iterations_to_target: int | None  # first iteration after which the error stays <= target
    seconds: float
    dt: float | None  # [s]
    history: Mapping[str, np.ndarray] = dataclasses.field(repr=False)
    kappa_history: np.ndarray = dataclasses.field(repr=False)  # [S/m]
    error_history: np.ndarray = dataclasses.field(repr=False)  # [-]


@dataclasses.dataclass(frozen=True, eq=False)
class ExplicitStudy:
    """The paper's scheme on the calibration sample: where its rule stops and what 1e-6 takes."""

    paper_rule: ExplicitRun  # g_max <= beta, Gershgorin dt
    currents_rule: ExplicitRun  # currents agree to the target, Gershgorin dt
    paper_dt: ExplicitRun  # g_max <= beta, Eq. 43 applied per contact
    record_nodes: tuple[int, ...]
    reference: float  # kappa_eff of a converged CG solve [S/m]
    target: float
    beta: float
    potentials: np.ndarray = dataclasses.field(repr=False)  # of the reference [V]
    stability_bound: float | None = None  # 2 / lambda_max(C^-1 K) [s]

    @property
    def runs(self) -> tuple[ExplicitRun, ExplicitRun, ExplicitRun]:
        """The three runs in report order."""
        return (self.paper_rule, self.currents_rule, self.paper_dt)


@dataclasses.dataclass(frozen=True, eq=False)
class ModelStudy:
    """One network model through the study: kappa without gb, calibration, validation."""

    name: str
    particle_law: str
    samples: tuple[SampleResult, ...]  # kappa_gb and the errors NaN when not calibrated
    calibration: Calibration | None  # None: no ratio reaches sample 2 (see note)
    kappa_interior: tuple[float, ...]  # interior estimator of the no-gb solves [S/m]
    note: str = ""
    needs: tuple[Need, ...] = ()  # what each sample needs to meet Table 1 alone
    tensors: tuple[TensorRow, ...] = ()  # per sample without and with the calibrated layer
    laws: tuple[LawResult, ...] = ()  # the other one-parameter laws, calibrated on sample 2


@dataclasses.dataclass(frozen=True, eq=False)
class Study:
    """Everything :func:`run_study` computed (see :mod:`refdem.paper_report`)."""

    samples: tuple[SampleResult, ...]
    calibration: Calibration
    least_squares_all: Mapping[str, float]
    curve: RatioCurve
    map_thicknesses: np.ndarray
    map_factors: np.ndarray
    map_values: np.ndarray
    map_seconds: float
    ablations: tuple[AblationRow, ...]
    explicit: ExplicitStudy | None
    necks: tuple[NeckStatistics, ...]
    seconds: Mapping[str, float]
    scenes: tuple[Scene, ...] = dataclasses.field(repr=False, default=())
    #: every model of the study, the paper's first (its rows are ``samples`` above)
    models: tuple[ModelStudy, ...] = ()
    #: the porosity of the solid the model represents, per sample (the bounds use it)
    solids: tuple[SolidPorosity, ...] = ()
    #: the Effective field compared with Table 1 (:data:`ESTIMATORS`)
    estimator: str = "value"
    #: the samples' neck rule and correction
    neck: str = "constant_volume"
    correction: bool = True


def sample_number(packing: Packing, position: int) -> int:
    """The Table 1 sample a snapshot stands for: ``metadata["route"]["sample"]``, else its position + 1."""
    route = packing.metadata.get("route")
    if isinstance(route, Mapping) and "sample" in route:
        return int(route["sample"])
    return position + 1


def _check_snapshots(snapshots: Sequence[Packing]) -> list[Packing]:
    """The snapshots in Table 1 order, each matched to its row by its sample number."""
    if len(snapshots) != len(TABLE1):
        raise InputError(f"the study needs {len(TABLE1)} snapshots in Table 1 order, "
                         f"got {len(snapshots)}")
    for k, packing in enumerate(snapshots):
        if not isinstance(packing, Packing):
            raise InputError(f"snapshot {k + 1} is not a refdem.Packing")
        if packing.metadata.get("porosity") is None:
            raise InputError(f"snapshot {k + 1} has no metadata['porosity']")
    numbers = [sample_number(p, k) for k, p in enumerate(snapshots)]
    if sorted(numbers) != [row.sample for row in TABLE1]:
        raise InputError(f"the snapshots stand for samples {numbers} (metadata['route']"
                         f"['sample'] or their order); the study needs each of "
                         f"{[row.sample for row in TABLE1]} once")
    return [snapshots[numbers.index(row.sample)] for row in TABLE1]


def porosity_definition(packing: Packing) -> str:
    """What a snapshot's ``metadata["porosity"]`` is: "union" or "sum of spheres" (the paper's)."""
    return "union" if packing.metadata.get("porosity_definition") == "union" else "sum of spheres"


def paper_scene(packing: Packing, **options) -> Scene:
    """The scene of a sample with the paper's electrodes: the particles in contact with the planes.

    :func:`refdem.geometry.electrodes.touching`, passed explicitly: the
    default rule (:func:`refdem.geometry.electrodes.outer_layers`) adds the
    particles within 0.05 median diameters of the outermost surface, +0.2 to
    +0.4 % in kappa_eff on these snapshots, and the study reproduces the
    paper as it defines its electrodes.
    """
    return prepare(packing, electrodes=touching(packing), **options)


def _solve_samples(scenes, ratio, *, particle_law="hemisphere", conductivity=BULK_CONDUCTIVITY):
    return [kappa_at_ratio(s, ratio, particle_law=particle_law, conductivity=conductivity)
            for s in scenes]


def _sample_rows(snapshots, scenes, no_gb, with_gb, estimator="value"
                 ) -> tuple[SampleResult, ...]:
    rows = []
    for packing, scene, row, a, b in zip(snapshots, scenes, TABLE1, no_gb, with_gb, strict=True):
        k_no_gb, k_gb = getattr(a, estimator), getattr(b, estimator)
        rows.append(SampleResult(
            sample=row.sample, porosity=float(packing.metadata["porosity"]),
            porosity_target=row.porosity, kappa_experiment=row.kappa, kappa_no_gb=k_no_gb,
            kappa_gb=k_gb, rel_error=(k_gb - row.kappa) / row.kappa,
            rel_error_no_gb=(k_no_gb - row.kappa) / row.kappa,
            role="calibration" if row.sample == CALIBRATION_SAMPLE else "validation",
            n_particles=packing.n, n_contacts=len(scene.contacts), n_removed=a.n_removed,
            n_capped_necks=scene.n_capped_necks, n_corrected_particles=scene.n_corrected_particles,
            conservation=max(a.conservation, b.conservation),
            porosity_definition=porosity_definition(packing),
            kappa_electrodes_no_gb=a.value, kappa_electrodes_gb=b.value,
            kappa_interior_no_gb=a.value_interior, kappa_interior_gb=b.value_interior))
    return tuple(rows)


def _needs(scenes, law, estimator) -> tuple[Need, ...]:
    """What each sample needs to meet Table 1 alone: its resistance share and its own ratio."""
    out = []
    for scene, row in zip(scenes, TABLE1, strict=True):
        ceiling = measured(kappa_at_ratio(scene, None, particle_law=law), estimator)
        try:
            ratio = calibrate(scene, row.kappa, particle_law=law, estimator=estimator).eps_over_delta
        except InputError:
            ratio = None
        out.append(Need(row.sample, 1.0 - row.kappa / ceiling, ratio))
    return tuple(out)


def _laws(scenes, law, calibration: Calibration, estimator: str) -> tuple[LawResult, ...]:
    """Every law of :data:`refdem.study.laws.LAWS` but Eq. 26, from the sample-2 calibration."""
    i_cal = CALIBRATION_SAMPLE - 1
    porosities = [row.porosity for row in TABLE1]
    out = []
    for gb_law in LAWS[1:]:
        ratios = law_ratios(gb_law, calibration.eps_over_delta, porosities, i_cal)
        kappa = [measured(kappa_at_ratio(s, r, particle_law=law), estimator)
                 for s, r in zip(scenes, ratios, strict=True)]
        out.append(LawResult(
            gb_law.name, gb_law.title, gb_law.parameter,
            gb_law.from_ratio(calibration.eps_over_delta, porosities[i_cal]), tuple(ratios),
            tuple(kappa), tuple((k - row.kappa) / row.kappa
                                for k, row in zip(kappa, TABLE1, strict=True))))
    return tuple(out)


def _tensor_rows(snapshots, scenes, law, ratio, *, neck, correction) -> tuple[TensorRow, ...]:
    """kappa_zz (cylinder, inscribed box) and kappa_xx, kappa_yy (inscribed box) per sample.

    On the samples' own geometries (``scenes``: their contacts, necks, fill shares and
    patterns are reused, not recomputed per layer and model).
    """
    rows = []
    layer = None if ratio is None else GrainBoundary.from_ratio(ratio)
    for packing, scene, row in zip(snapshots, scenes, TABLE1, strict=True):
        t = conductivity_tensor(packing, conductivity=BULK_CONDUCTIVITY, neck=neck,
                                correction=correction, particle_law=law, grain_boundary=layer,
                                rtol=RTOL, prepared=scene.geometry)
        r = t.results
        rows.append(TensorRow(row.sample, law.name, ratio, r["z"].value, r["z"].value_interior,
                              r["x"].value, r["x"].value_interior, r["y"].value,
                              r["y"].value_interior, r["z_box"].value,
                              r["z_box"].value_interior))
    return tuple(rows)


def _model_study(name: str, law: Model, snapshots, scenes, *, estimator="value", needs=False,
                 tensors=False, neck="constant_volume", correction=True,
                 no_gb: Sequence[Effective] | None = None,
                 calibration: Calibration | None = None) -> ModelStudy:
    """Run kappa without gb, the calibration on sample 2 and the validation for one model."""
    if no_gb is None:
        no_gb = _solve_samples(scenes, None, particle_law=law)
    interior = tuple(e.value_interior for e in no_gb)
    i_cal = CALIBRATION_SAMPLE - 1
    extra = {}
    if needs:
        extra["needs"] = _needs(scenes, law, estimator)
    if calibration is None:
        try:
            calibration = calibrate(scenes[i_cal], TABLE1[i_cal].kappa, particle_law=law,
                                    estimator=estimator)
        except InputError as error:
            rows = tuple(dataclasses.replace(s, kappa_gb=math.nan, rel_error=math.nan)
                         for s in _sample_rows(snapshots, scenes, no_gb, no_gb, estimator))
            if tensors:
                extra["tensors"] = _tensor_rows(snapshots, scenes, law, None, neck=neck,
                                                correction=correction)
            return ModelStudy(name, law.name, rows, None, interior, note=str(error), **extra)
    with_gb = _solve_samples(scenes, calibration.eps_over_delta, particle_law=law)
    extra["laws"] = _laws(scenes, law, calibration, estimator)
    if tensors:
        extra["tensors"] = (_tensor_rows(snapshots, scenes, law, None, neck=neck,
                                         correction=correction)
                            + _tensor_rows(snapshots, scenes, law, calibration.eps_over_delta,
                                           neck=neck, correction=correction))
    return ModelStudy(name, law.name, _sample_rows(snapshots, scenes, no_gb, with_gb, estimator),
                      calibration, interior, **extra)


def _fit_all(scenes: Sequence[Scene], low: float, high: float, estimator: str = "value"
             ) -> dict[str, float]:
    """Least squares in log kappa over all four samples for the one ratio (an ablation)."""
    targets = np.log([row.kappa for row in TABLE1])
    cache: dict[float, np.ndarray] = {}

    def residuals(s: float) -> np.ndarray:
        if s not in cache:
            cache[s] = np.log([measured(e, estimator)
                               for e in _solve_samples(scenes, math.exp(s))]) - targets
        return cache[s]

    best = optimize.minimize_scalar(lambda s: float(residuals(s) @ residuals(s)),
                                    bounds=(math.log(low), math.log(high)), method="bounded",
                                    options={"xatol": 1e-6})
    r = residuals(best.x)
    return {"eps_over_delta": math.exp(best.x), "rms_log_error": float(np.sqrt(np.mean(r**2))),
            "max_rel_error": float(np.max(np.abs(np.expm1(r)))), "evaluations": len(cache)}


def _row(name: str, no_gb: Sequence[float], ratio: float | None = None,
         with_gb: Sequence[float] | None = None, note: str = "") -> AblationRow:
    """One ablation row: kappa without gb, the calibrated ratio and the errors with it."""
    if ratio is None:
        return AblationRow(name, tuple(no_gb), note=note)
    errors = tuple((k - row.kappa) / row.kappa for k, row in zip(with_gb, TABLE1, strict=True))
    i_cal = CALIBRATION_SAMPLE - 1
    return AblationRow(name, tuple(no_gb), ratio, tuple(with_gb), errors,
                       max(abs(e) for i, e in enumerate(errors) if i != i_cal), note)


def _ablation(name: str, scenes: Sequence[Scene], *, particle_law: str | Model = "hemisphere",
              length_factor: Sequence[float] | None = None,
              no_gb: Sequence[float] | None = None, estimator: str = "value") -> AblationRow:
    """Kappa_eff without gb, the recalibrated ratio and the validation errors for one variant.

    ``no_gb`` (kappa without gb of these scenes and this law, before ``length_factor``)
    saves the solves when the caller has them.
    """
    if no_gb is None:
        no_gb = [measured(kappa_at_ratio(s, None, particle_law=particle_law), estimator)
                 for s in scenes]
    factor = list(length_factor) if length_factor is not None else [1.0] * len(scenes)
    no_gb = [k * f for k, f in zip(no_gb, factor, strict=True)]
    i_cal = CALIBRATION_SAMPLE - 1
    target = TABLE1[i_cal].kappa / factor[i_cal]
    try:
        cal = calibrate(scenes[i_cal], target, particle_law=particle_law, estimator=estimator)
    except InputError as error:
        return _row(name, no_gb, note=str(error))
    with_gb = [measured(kappa_at_ratio(s, cal.eps_over_delta, particle_law=particle_law),
                        estimator) * f
               for s, f in zip(scenes, factor, strict=True)]
    return _row(name, no_gb, cal.eps_over_delta, with_gb)


def _record_nodes(scene: Scene, count: int = 5) -> tuple[int, ...]:
    """Free particles nearest the axis at evenly spaced heights (Fig. 7b)."""
    packing = scene.packing
    z = packing.centers[:, scene.axis]
    free = np.setdiff1d(np.flatnonzero(scene.reduction.active), np.concatenate([scene.top,
                                                                                  scene.bottom]))
    low, high = z[scene.bottom].mean(), z[scene.top].mean()
    lateral = np.delete(packing.centers, scene.axis, axis=1)
    chosen = []
    for f in np.linspace(0.1, 0.9, count):
        target = low + f * (high - low)
        score = np.abs(z[free] - target) + 0.25 * np.linalg.norm(lateral[free], axis=1)
        chosen.append(int(free[np.argmin(score)]))
    return tuple(chosen)


def _explicit_run(scene: Scene, reference: Effective, label: str, options: ExplicitOptions,
                  target: float) -> ExplicitRun:
    start = time.perf_counter()
    scale = scene.length / (reference.voltage ** 2 * scene.area)
    try:
        result = scene.effective_conductivity(conductivity=reference.conductivity,
                                              solver=options, rtol=target)
        history = result.solver.history
        outcome = "stopped"
        value = result.value
    except SolutionCheckError as error:
        # The rule stopped, but the solution check refuses the result (Fig. 7's point).
        history = error.report.history
        outcome = f"stopped; refused by the solution check: {error.check.violations[0]}"
        value = error.check.current * scene.length / (reference.voltage * scene.area)
    except (ConvergenceError, NonFiniteError) as error:
        report = getattr(error, "report", None)
        history = report.history if report is not None else {}
        outcome = f"failed: {type(error).__name__}: {error}"
        value = math.nan
    dt = float(history["dt"]) if "dt" in history else None
    kappa = np.asarray(history.get("power", []), dtype=float) * scale
    error_k = np.abs(kappa / reference.value - 1.0)
    # the first iteration after which the error stays <= target (None: never in this run)
    above = np.flatnonzero(error_k > target)
    reached = int(above[-1]) + 1 if above.size else 0
    if reached >= error_k.size:
        reached = None
    return ExplicitRun(
        label=label, outcome=outcome, iterations=int(kappa.size), kappa=value,
        error_at_stop=float(abs(value / reference.value - 1)) if math.isfinite(value)
        else math.nan,
        iterations_to_target=reached, seconds=time.perf_counter() - start, dt=dt,
        history=types.MappingProxyType({k: np.asarray(v) for k, v in history.items()}),
        kappa_history=kappa, error_history=error_k)


def _explicit_study(scene: Scene, reference: Effective, *, beta: float = 2e-4,
                    target: float = 1e-6, budget: int = 200_000) -> ExplicitStudy:
    """The paper's scheme on one sample: where its rule stops and what 1e-6 takes."""
    nodes = _record_nodes(scene)
    paper_rule = _explicit_run(scene, reference, "paper rule, Gershgorin dt", ExplicitOptions(
        stopping="paper", beta=beta, record_nodes=nodes, max_iterations=budget), target)
    currents_rule = _explicit_run(scene, reference, "currents rule 1e-6, Gershgorin dt",
                                  ExplicitOptions(stopping="currents", record_nodes=nodes,
                                                  max_iterations=budget), target)
    paper_dt = _explicit_run(scene, reference, "paper rule, paper dt (Eq. 43 per contact)",
                             ExplicitOptions(stopping="paper", beta=beta, dt="paper",
                                             record_nodes=nodes, max_iterations=budget), target)
    bounds = [float(run.history["stability_bound"]) for run in (paper_rule, currents_rule, paper_dt)
              if "stability_bound" in run.history]
    return ExplicitStudy(paper_rule, currents_rule, paper_dt, nodes, reference.value, target, beta,
                         reference.potentials, bounds[0] if bounds else None)


def run_study(snapshots: Sequence[Packing], *, neck: str = "constant_volume",
              correction: bool = True, estimator: str = "value", explicit: bool = True,
              ablations: bool = True, needs: bool = True, tensors: bool = True,
              progress: Callable[[str], None] | None = None) -> Study:
    """Run the paper's study on four snapshots, one per Table 1 sample.

    Parameters
    ----------
    snapshots : sequence of Packing
        Samples 1-4, each with ``metadata["porosity"]``; matched to Table 1 by
        ``metadata["route"]["sample"]`` where the snapshot has it, else by
        their order.
    neck, correction
        The samples' neck rule and grain-boundary-fraction correction
        (:func:`refdem.prepare`): the paper's constant volume with the
        correction (default), or ``neck="geometric", correction=False`` for
        mass-conserving samples, whose solid is the union of the spheres.
    estimator : {"value", "value_interior"}
        What is compared with Table 1 (:data:`ESTIMATORS`): electrode to
        electrode (Eq. 28, the paper's; default) or the interior estimator
        (the four-point probe's counterpart).  Both are reported.
    explicit : bool
        Also run the paper's explicit scheme on the calibration sample (Fig. 7).
    ablations : bool
        Also compute the ablation rows.
    needs : bool
        Also calibrate each model on each sample alone (:class:`Need`).
    tensors : bool
        Also solve kappa_zz and kappa_xx of each sample and model
        (:func:`refdem.conductivity_tensor`, without and with the calibrated layer).
    progress : callable, optional
        Called with a short text before each stage.

    Returns
    -------
    Study
    """
    snapshots = _check_snapshots(snapshots)
    check_estimator(estimator)
    say = progress or (lambda text: None)
    seconds: dict[str, float] = {}
    start = time.perf_counter()
    say("geometry: contacts, necks, electrodes of the four samples")
    scenes = [paper_scene(p, neck=neck, correction=correction) for p in snapshots]
    solids = tuple(solid_porosity(scene) for scene in scenes)
    seconds["prepare"] = time.perf_counter() - start

    say("kappa_eff without grain boundary (Fig. 8)")
    t0 = time.perf_counter()
    no_gb = _solve_samples(scenes, None)
    seconds["no_gb"] = time.perf_counter() - t0

    say("calibration on sample 2 (Fig. 9)")
    t0 = time.perf_counter()
    i_cal = CALIBRATION_SAMPLE - 1
    calibration = calibrate(scenes[i_cal], TABLE1[i_cal].kappa, estimator=estimator)
    seconds["calibration"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    low = MAP_FACTORS[0] / MAP_THICKNESSES[1]
    high = MAP_FACTORS[1] / MAP_THICKNESSES[0]
    curve = ratio_curve(scenes[i_cal], low, high, x0=calibration.potentials, estimator=estimator)
    thicknesses = np.linspace(*MAP_THICKNESSES, 21)
    factors = np.linspace(*MAP_FACTORS, 21)
    values = calibration_map(curve, thicknesses, factors)
    seconds["map"] = time.perf_counter() - t0

    say("validation on samples 1, 3, 4 (Fig. 10)")
    t0 = time.perf_counter()
    with_gb = _solve_samples(scenes, calibration.eps_over_delta)
    seconds["validation"] = time.perf_counter() - t0
    samples = _sample_rows(snapshots, scenes, no_gb, with_gb, estimator)
    options = {"estimator": estimator, "needs": needs, "tensors": tensors, "neck": neck,
               "correction": correction}
    t0 = time.perf_counter()
    models = [_model_study(MODELS[0][0], MODELS[0][1], snapshots, scenes, no_gb=no_gb,
                           calibration=calibration, **options)]
    seconds[f"model {MODELS[0][1].name} (needs, tensors)"] = time.perf_counter() - t0
    for name, law in MODELS[1:]:
        say(f"the study with the {law.name} model")
        t0 = time.perf_counter()
        models.append(_model_study(name, law, snapshots, scenes, **options))
        seconds[f"model {law.name}"] = time.perf_counter() - t0

    rows: list[AblationRow] = []
    fit_all: dict[str, float] = {}
    if ablations:
        say("ablations")
        t0 = time.perf_counter()
        fit_all = _fit_all(scenes, 1e4, 1e9, estimator)
        kappa_no_gb = [measured(a, estimator) for a in no_gb]
        baseline = (f"baseline: {neck.replace('_', '-')} neck, "
                    f"{'correction' if correction else 'no correction'}, 1.08 law")
        rows.append(_row(baseline, kappa_no_gb, calibration.eps_over_delta,
                         [measured(b, estimator) for b in with_gb]))
        if neck != "coble":
            rows.append(_ablation("Coble neck", [paper_scene(p, neck="coble",
                                                             correction=correction)
                                                 for p in snapshots], estimator=estimator))
        rows.append(_ablation("no grain-boundary-fraction correction" if correction else
                              "with the grain-boundary-fraction correction",
                              [paper_scene(p, neck=neck, correction=not correction)
                               for p in snapshots], estimator=estimator))
        rows.append(_ablation("particle law: FEM table", scenes, particle_law="fem",
                              estimator=estimator))
        if estimator == "value":
            # kappa scales with L: the electrode planes' distance over the centre distance
            planes = []
            for packing, scene in zip(snapshots, scenes, strict=True):
                z_low, z_high = packing.bounds(scene.axis)
                planes.append((z_high - z_low) / scene.length)
            rows.append(_ablation("L = domain height (electrode planes), not centre distance",
                                  scenes, length_factor=planes, no_gb=kappa_no_gb))
        else:
            rows.append(_ablation("compared electrode to electrode (Eq. 28), not interior",
                                  scenes, estimator="value"))
        for thickness in (5e-6, 10e-6):
            rows.append(_ablation(
                f"electrodes: layers {thickness * 1e6:g} um thick",
                [prepare(p, neck=neck, correction=correction,
                         electrodes=layers(p, thickness=thickness)) for p in snapshots],
                estimator=estimator))
        seconds["ablations"] = time.perf_counter() - t0

    necks = tuple(neck_statistics(s.packing, contacts=s.contacts, necks=s.necks, bins=NECK_BINS)
                  for s in scenes)
    explicit_result: ExplicitStudy | None = None
    if explicit:
        say("the paper's explicit scheme on sample 2 (Fig. 7)")
        t0 = time.perf_counter()
        explicit_result = _explicit_study(scenes[i_cal], no_gb[i_cal])
        seconds["explicit"] = time.perf_counter() - t0
    seconds["total"] = time.perf_counter() - start
    return Study(samples, calibration, types.MappingProxyType(fit_all), curve, thicknesses,
                 factors, values, seconds["map"], tuple(rows), explicit_result, necks,
                 types.MappingProxyType(seconds), tuple(scenes), tuple(models), solids,
                 estimator, scenes[0].necks.rule, correction)
