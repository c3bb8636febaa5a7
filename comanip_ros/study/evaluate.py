"""Evaluating a study: every case's ellipsoid, torque-limit zonotope and (when asked) friction set.

Each case is evaluated at zero velocity, as :class:`~comanip_ros.core.analyzer.ManipulabilityAnalyzer`
``.compute(q, contacts=...)`` evaluates it, on the case's robot variant (effort limits and link masses
scaled); the torque-limit set is that result's ``feasible`` zonotope; the friction set comes from
:class:`~comanip_ros.feasible.friction.FrictionSetSolver` with the same state. The results are a numpy
structured array, one row per case (:data:`METRICS` for the numbers; see :func:`table_fields`).

For the paper's planar chains (motion in the world's xy plane, no gravity by default) the
"horizontal" quantities are those of the chain's plane: the ellipse, the torque polygon and its area.
"""

from __future__ import annotations

import collections
import dataclasses
import time
import warnings
from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from ..conversion.values import block_values, friction_values, torque_values
from ..core import metrics
from ..core.batch import BatchEvaluator
from ..core.feasible_set import FeasibleSet
from ..core.model import RobotModel
from ..exceptions import ConfigurationError, ModelError, PlaceholderLimitWarning, WeightingError
from ..feasible.evaluation import ManipulabilityAnalyzer, row_torque_set
from ..feasible.friction import FrictionSetSolver
from .cases import Case, generate_cases
from .robot import StudyRobot
from .spec import StudyRobotError, StudySpec, StudySpecError, StudyWarning, clip_argument, load_spec, located

#: Robot variants (with their analyzer and friction solvers) kept at once: a sweep's cases use few at a
#: time, in order; each is a loaded model.
VARIANT_CACHE = 16
#: Cases evaluated together (their ellipsoids batched per robot variant).
BLOCK = 256


@dataclass(frozen=True)
class Metric:
    """A number of the table: its column, unit, meaning, and whether the summary ranks it (higher is
    better for every ranked metric)."""

    name: str
    unit: str
    meaning: str
    ranked: bool = True
    nearer_one: bool = False  # better the nearer to 1 (a ratio of sizes), not the higher


#: The table's columns that describe a case (study/cases.py; make_table), not its evaluation.
CASE_FIELDS = ("case", "label", "contacts", "off_ground", "lift", "tilt", "out_of_limits")

#: The ellipsoid's and the torque-limit zonotope's numbers, in table order (the record's, core/metrics.py).
METRICS = (
    Metric("r1", "m/s^2", "largest radius of the ellipsoid"),
    Metric("r2", "m/s^2", "middle radius"),
    Metric("r3", "m/s^2", "smallest radius"),
    *(Metric(f"axis{i}_{c}", "", f"world {c} of the unit axis of r{i}", ranked=False)
      for i in (1, 2, 3) for c in "xyz"),
    Metric("center_x", "m/s^2", "centre cddot_vg (CoM acceleration at zero torque), world x", ranked=False),
    Metric("center_y", "m/s^2", "centre, world y", ranked=False),
    Metric("center_z", "m/s^2", "centre, world z", ranked=False),
    Metric("com_x", "m", "CoM position, world x (base on the ground)", ranked=False),
    Metric("com_y", "m", "CoM position, world y", ranked=False),
    Metric("com_z", "m", "CoM height above the lowest contact", ranked=False),
    Metric("horizontal_area", "(m/s^2)^2", "area of the ellipsoid's horizontal projection (the balance measure)"),
    Metric("volume", "(m/s^2)^3", "volume of the ellipsoid"),
    Metric("torque_horizontal_area", "(m/s^2)^2", "area of the torque-limit set's horizontal projection"),
    Metric("torque_guaranteed_acceleration", "m/s^2", "largest horizontal acceleration reachable in every direction "
           "(projection)"),
    Metric("torque_level_cut_area", "(m/s^2)^2", "area of the torque-limit set at constant CoM height (cddot_z = 0)"),
    Metric("torque_level_cut_guaranteed_acceleration", "m/s^2", "guaranteed horizontal acceleration at constant CoM "
           "height"),
    Metric("s_in", "", "the ellipsoid scaled by s_in fits inside the torque-limit set", nearer_one=True),
    Metric("s_out", "", "the ellipsoid scaled by s_out contains the torque-limit set (<= 1 for torque_limits)",
           nearer_one=True),
    Metric("torque_volume", "(m/s^2)^3", "volume of the torque-limit set"),
)

#: The friction set's numbers (with ``friction:`` in the study), after :data:`METRICS`.
FRICTION_METRICS = (
    Metric("friction_horizontal_area", "(m/s^2)^2", "area of the friction set's horizontal projection (0 when empty)"),
    Metric("friction_guaranteed_acceleration", "m/s^2", "guaranteed horizontal acceleration of the friction set "
           "(-inf when empty)"),
)


@dataclass(frozen=True)
class CaseGeometry:
    """What the figure draws of a case, in the horizontal plane (world x, y; m/s^2, absolute):
    the ellipse (matrix ``A_xy`` around ``center``), the torque-limit set's projection and level cut,
    and the friction set's projection (None without friction)."""

    ellipse: np.ndarray  # 2 x 2, (m/s^2)^2
    center: np.ndarray  # 2
    zonotope: np.ndarray  # n x 2, counter-clockwise
    level_cut: np.ndarray  # n x 2 (0 rows: empty)
    friction: Optional[np.ndarray]  # n x 2 (0 rows: empty)


@dataclass
class StudyResult:
    """A study evaluated: the spec, its robot, its cases, the table (one row per case), what the figure
    draws, the warnings (one line each) and the evaluation time (s)."""

    spec: StudySpec
    robot: StudyRobot
    cases: list
    table: np.ndarray
    geometry: list
    warnings: list
    seconds: float


def evaluate_study(spec: Union[StudySpec, dict, str], *, clip: Optional[bool] = None) -> StudyResult:
    """Evaluate every case of a study (a :class:`StudySpec`, a dict or a YAML file's path).

    :param clip: clip joint values to the URDF limits (True), warn only (False), or as the file says (None).
    Each warning line is also issued as a :class:`StudyWarning`.
    :raises ComanipError: a bad study (:mod:`.spec`, :mod:`.cases`), a robot that cannot be loaded, a
        missing torque limit (the zonotope needs every actuated joint's).
    """
    if not isinstance(spec, StudySpec):
        spec = load_spec(spec, clip=clip)
    else:
        clip = clip_argument(clip)
        if clip is not None and clip != spec.clip:
            spec = dataclasses.replace(spec, clip=clip)
    start = time.perf_counter()
    try:  # names in the study checked against the model
        robot = StudyRobot(spec.robot)
        check_weighting(spec, robot.base)
        cases, lines = generate_cases(spec, robot)
    except StudySpecError as exc:
        raise located(exc, spec.source) from None
    for line in lines:
        warnings.warn(line, StudyWarning, stacklevel=2)
    evaluator = _Evaluator(spec, robot)
    rows, geometry = [], []
    # Placeholder effort limits are warned about by every variant's analyzer: kept once, as a line.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PlaceholderLimitWarning)
        for start in range(0, len(cases), BLOCK):
            for case, evaluated in evaluator.evaluate_block(cases[start:start + BLOCK]):
                if isinstance(evaluated, ModelError):  # a limit the model refuses only now (scaled, missing)
                    raise located(StudyRobotError(f"{_limit_place(spec, robot, case, evaluated)}: {evaluated}"),
                                  spec.source) from None
                rows.append(evaluated[0])
                geometry.append(evaluated[1])
    for w in caught:
        message = str(w.message)
        if not issubclass(w.category, PlaceholderLimitWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        elif message not in lines:
            lines.append(message)
            warnings.warn(message, PlaceholderLimitWarning, stacklevel=2)
    table = make_table(spec, robot.base, cases, rows)
    return StudyResult(spec, robot, cases, table, geometry, lines, time.perf_counter() - start)


def check_weighting(spec: StudySpec, robot: RobotModel) -> None:
    """The weighting's own parameters fit the robot (their count, their values), checked as the
    analyzer will, at their place in the file. :raises StudySpecError:."""
    weighting = spec.weighting
    try:
        if weighting.name == "diagonal":
            weighting.inverse_diagonal(robot)
        elif weighting.name == "joint_accelerations":
            weighting.joint_weight_matrix(robot)
    except WeightingError as exc:
        key = "weights" if weighting.name == "diagonal" else "joint_weights"
        raise StudySpecError(f"weighting.{key}: {exc}") from None


def _limit_place(spec: StudySpec, robot: StudyRobot, case: Case, error: ModelError) -> str:
    """Where the file sets the effort limit a case's model refuses: the torque-scale axes that scale it
    in that case (and the case), else the effort_limits key (:meth:`StudyRobot.effort_place`)."""
    joints = {name.split("[")[0] for name in getattr(error, "joints", ())} or set(case.torque_scales)
    scaled = [axis.where for axis in spec.axes if axis.kind == "torque_scale"
              and (axis.targets is None or joints & set(axis.targets)) and joints & set(case.torque_scales)]
    return f"{' and '.join(scaled)}: case '{case.label}'" if scaled else robot.effort_place(error)


class _Evaluator:
    """Analyzers and friction solvers of the robot variants, kept for the cases that follow."""

    def __init__(self, spec: StudySpec, robot: StudyRobot):
        self.spec, self.robot = spec, robot
        #: the record's metrics the evaluation gives, in the table's order (the others describe the case)
        self.numbers = tuple(m.name for m in metrics.RECORD if m.study is not None and m.name not in CASE_FIELDS
                             and (m.feasible_set is not FeasibleSet.FRICTION or spec.friction is not None))
        self._variants: collections.OrderedDict = collections.OrderedDict()

    @staticmethod
    def _key(case: Case) -> tuple:
        return (tuple(sorted(case.torque_scales.items())), tuple(sorted(case.mass_scales.items())))

    def _variant(self, case: Case) -> list:
        key = self._key(case)
        entry = self._variants.get(key)
        if entry is None:
            model = self.robot.variant(case.torque_scales, case.mass_scales)
            analyzer = ManipulabilityAnalyzer(model, (), self.spec.weighting)
            entry = [model, analyzer, {}, BatchEvaluator(analyzer)]
            self._variants[key] = entry
            if len(self._variants) > VARIANT_CACHE:
                self._variants.popitem(last=False)
        else:
            self._variants.move_to_end(key)
        return entry

    def evaluate_block(self, cases: list) -> list:
        """``(case, (row, geometry))`` of each of ``cases``, in their order, or ``(case, ModelError)`` for the
        first case whose model refuses a limit (and nothing after it). The ellipsoids of the cases of one
        robot variant are evaluated together (:class:`~comanip_ros.core.batch.BatchEvaluator`, at zero
        velocity), then each case's torque-limit zonotope and friction set."""
        groups: dict = {}  # variant key -> the positions of its cases in the block
        for k, case in enumerate(cases):
            groups.setdefault(self._key(case), []).append(k)
        evaluated: list = [None] * len(cases)
        for positions in sorted(groups.values(), key=lambda found: found[0]):  # in the cases' order
            group = [cases[k] for k in positions]
            try:
                model, analyzer, solvers, batch_evaluator = self._variant(group[0])
                batch = batch_evaluator.evaluate_grouped(np.array([c.q for c in group]), None,
                                                         [c.contacts for c in group])
                tau_max = analyzer.torque_limits()
            except ModelError as exc:
                evaluated[positions[0]] = exc
                continue
            block = block_values(batch)
            for j, (k, case) in enumerate(zip(positions, group)):
                if not batch.valid[j]:  # (the cases' generation makes every q valid)
                    raise ConfigurationError(batch.errors.get(j, f"case '{case.label}' not evaluated"))
                try:
                    evaluated[k] = self._case(case, batch, j, {name: value[j] for name, value in block.items()},
                                              tau_max, model, solvers)
                except ModelError as exc:
                    evaluated[k] = exc
                    break
        out = []
        for case, result in zip(cases, evaluated):
            out.append((case, result))
            if isinstance(result, ModelError):
                break
        return out

    def _case(self, case: Case, batch, j: int, values: dict, tau_max: np.ndarray, model, solvers: dict) -> tuple:
        """A case's row and geometry from row ``j`` of its variant's batch (``values``: its numbers)."""
        z = row_torque_set(batch, j, tau_max)
        projection, cut = z.horizontal, z.level_cut
        values.update(torque_values(z, ("torque_volume",)))
        f = None
        if self.spec.friction is not None:
            solver = solvers.get(case.contacts)
            if solver is None:
                solver = FrictionSetSolver(model, case.contacts, self.spec.friction.for_contacts(case.contacts))
                solvers[case.contacts] = solver
            f = solver.compute(case.q)
            values.update(friction_values(f))
        row = {}
        for name in self.numbers:  # the record's metrics of the table, by their columns
            value = values[name]
            columns = metrics.metric(name).columns
            if len(columns) == 1:
                row[name] = value
            else:
                row.update(zip(columns, np.asarray(value).T.ravel()))  # a matrix column by column
        friction_vertices = f.horizontal.vertices if f is not None else None
        geometry = CaseGeometry(batch.matrix[j][:2, :2].copy(), batch.center[j][:2].copy(),
                                projection.vertices.copy(), cut.vertices.copy(), friction_vertices)
        return row, geometry


# ---------------------------------------------------------------------------------------------- the table
def table_fields(spec: StudySpec) -> list[str]:
    """The table's columns (but ``q``), in the record's order (:func:`~comanip_ros.core.metrics.study_fields`):
    ``case``, ``label``, one per axis (its ``name``), ``contacts``, ``off_ground``, ``lift``, ``tilt``,
    ``out_of_limits``, :data:`METRICS`, then with friction :data:`FRICTION_METRICS`, ``friction_empty`` and
    ``friction_most_violated``."""
    fields = list(metrics.study_fields(spec.friction is not None))
    at = fields.index("label") + 1
    return fields[:at] + [a.name for a in spec.axes] + fields[at:]


def make_table(spec: StudySpec, robot: RobotModel, cases: list, rows: list) -> np.ndarray:
    """The structured array of the cases and their rows of numbers. String columns join names with
    ``|``; ``q`` holds each case's configuration (nq values, Pinocchio order)."""
    records = []
    for case, row in zip(cases, rows):
        record = {"case": case.index, "label": case.label, "contacts": "|".join(c.frame for c in case.contacts),
                  "off_ground": "|".join(case.off_ground), "lift": case.lift, "tilt": case.tilt,
                  "out_of_limits": "|".join(case.out_of_limits), "q": case.q}
        record.update(dict(case.parameters))
        record.update(row)
        records.append(record)
    numeric_axes = {a.name for a in spec.axes if a.numeric}
    dtype: list[tuple] = []  # numpy's structured dtype: (name, type[, shape])
    for name in table_fields(spec):
        if name == "case":
            dtype.append((name, np.int64))
        elif name == "friction_empty":
            dtype.append((name, np.bool_))
        elif name in ("label", "contacts", "off_ground", "out_of_limits", "friction_most_violated") or \
                (name in {a.name for a in spec.axes} and name not in numeric_axes):
            width = max([1] + [len(str(r[name])) for r in records])
            dtype.append((name, f"U{width}"))
        else:
            dtype.append((name, np.float64))
    dtype.append(("q", np.float64, (robot.nq,)))
    names = [d[0] for d in dtype]
    return np.array([tuple(r[n] for n in names) for r in records], dtype=dtype)


__all__ = ["CaseGeometry", "FRICTION_METRICS", "METRICS", "Metric", "StudyResult", "evaluate_study", "make_table",
           "table_fields"]
