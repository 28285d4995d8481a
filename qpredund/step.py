"""One control step of the model path: the state, the terms of cost (3) and the limits, built once.

Every model-mode step (the :class:`~qpredund.servo.Servo`, the simulation through it, the
service's model mode, the benchmarks) is made here and nowhere else:

* :class:`StepSpec` holds what does not change from step to step: the robot, the terms of cost (3)
  other than the task (explicit references, the reference law, link references, a posture term),
  the limits (the velocity box first, then those of the :class:`~qpredund.limits.ConstraintOptions`),
  the obstacles, the control period and ``k_n``. :func:`step_spec` builds one from plain values.
* :meth:`StepSpec.at` (:func:`build_step`) makes the :class:`Step` at ``q`` for ``Xd_n``: one
  :class:`~qpredund.state.StepState` (``q`` validated once, the kinematics computed once and
  shared by every term and limit), the terms plus the :class:`~qpredund.terms.EndEffectorTask`,
  and the limits. Everything that can be wrong with the step's values is raised here, at the edge,
  naming the field (the rows and the terms are evaluated once, in :func:`build_step`).

:func:`qpredund.formulation.formulate` turns a :class:`Step` into the QP;
:meth:`qpredund.problem.Problem.from_step` into the raw-mode value that travels in a payload (the
same QP, bit for bit).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from .arrays import FloatArray
from .errors import InvalidProblem
from .geometry.obstacles import Obstacle
from .kkt import EIGENVALUE_FLOOR
from .limits import ConstraintOptions, InequalityRows, Limit, VelocityLimit, assemble_limits
from .posture import Posture
from .problem import Problem, Term
from .references import ReferenceLaw
from .robots.base import Robot
from .state import StepState
from .terms import CostTerm, EndEffectorTask, GivenReferences, ReferenceTerm, stacked_rows
from .terms.law import LawReferences, LinkReferences
from .terms.posture import PostureTerm

#: The control period of a step built without one, s.
DEFAULT_DT = 0.01


@dataclass(frozen=True, eq=False)
class Step:
    """The parts of one step's QP (Pink's configuration, tasks and limits).

    Attributes:
        state: the robot at ``q`` with ``dt``, the previous command and the obstacles.
        terms: the terms of cost (3); exactly one is the task (the end-effector equality).
        limits: the limits in row order (the velocity box first, when there is one).
    """

    state: StepState
    terms: tuple[CostTerm, ...]
    limits: tuple[Limit, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", tuple(self.terms))
        object.__setattr__(self, "limits", tuple(self.limits))

    @cached_property
    def task(self) -> CostTerm:
        """The one term that gives the equality (an :class:`~qpredund.terms.EndEffectorTask`)."""
        tasks = [term for term in self.terms if isinstance(term, EndEffectorTask)
                 or type(term).equality is not CostTerm.equality]
        if len(tasks) != 1:
            raise InvalidProblem(f"terms: expected exactly one task (an EndEffectorTask), got "
                                 f"{len(tasks)}")
        return tasks[0]

    @cached_property
    def equality(self) -> tuple[FloatArray, FloatArray]:
        """``(J_n, Xd_n)`` of the task at the state."""
        found = self.task.equality(self.state)
        assert found is not None  # the task is the term that gives one
        return found

    @property
    def ee_weight(self) -> float:
        """``k_n`` of Eq. (12) (0 for a task without a weight)."""
        return float(getattr(self.task, "weight", 0.0))

    @cached_property
    def reference_terms(self) -> tuple[Term, ...]:
        """Every term's rows of cost (3) at the state, in the order of :attr:`terms`."""
        found: list[Term] = []
        for term in self.terms:
            found.extend(term.terms(self.state))
        return tuple(found)

    @cached_property
    def reference_rows(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:attr:`reference_terms` stacked: ``(J, Xd, k per row)``."""
        return stacked_rows(self.reference_terms, self.state.dof)

    @cached_property
    def limit_rows(self) -> tuple[FloatArray, FloatArray, InequalityRows]:
        """``(lb, ub, rows)`` of :func:`~qpredund.limits.assemble_limits`."""
        return assemble_limits(self.state, self.limits)

    @property
    def eigenvalue_floor(self) -> float:
        """The floor of the regularisation terms (:data:`~qpredund.kkt.EIGENVALUE_FLOOR` by
        default, as in raw mode)."""
        floors = [floor for term in self.terms if (floor := term.regularisation()) is not None]
        return max(floors) if floors else EIGENVALUE_FLOOR

    @property
    def bounded(self) -> bool:
        """Whether a limit gives the QP's variable bounds (the velocity box)."""
        return any(limit.bounds_variables for limit in self.limits)

    @property
    def size(self) -> tuple[int, int, int]:
        """``(dof, task rows, extra rows)``: what a solver workspace is set up for."""
        return self.state.dof, int(self.equality[1].size), self.limit_rows[2].count

    def evaluate(self) -> Step:
        """This step with its task, terms and rows computed, each checked against the robot's
        joints (an :class:`~qpredund.errors.InvalidProblem` naming the field otherwise)."""
        dof = self.state.dof
        A, _ = self.equality
        if A.shape[1] != dof:
            raise InvalidProblem(f"ee_jacobian: has {A.shape[1]} columns, expected {dof} (the DoF)")
        for index, term in enumerate(self.reference_terms):
            if term.jacobian.shape[1] != dof:
                raise InvalidProblem(f"terms[{index}].jacobian ({term.point!r}): has "
                                     f"{term.jacobian.shape[1]} columns, expected {dof} (the DoF)")
        self.reference_rows  # noqa: B018 - cached_property, computed here, at the edge
        rows = self.limit_rows[2]
        if rows.matrix.shape[1] != dof:
            raise InvalidProblem(f"inequality_matrix: has {rows.matrix.shape[1]} columns, "
                                 f"expected {dof} (the DoF)")
        return self


def build_step(robot: Robot, q: ArrayLike, ee_velocity: ArrayLike, *,
               terms: Sequence[CostTerm] = (), limits: Sequence[Limit] = (),
               obstacles: Sequence[Obstacle] = (), dt: float = DEFAULT_DT,
               qdot_previous: ArrayLike | None = None, ee_weight: float = 1.0) -> Step:
    """The :class:`Step` of ``robot`` at ``q`` (rad) for the end-effector velocity ``ee_velocity``
    (m/s), evaluated (module docstring): the one model-mode builder.

    Raises:
        InvalidProblem: a malformed ``q``, ``ee_velocity`` or term (naming the field).
        InvalidScenario: an obstacle or an option that does not fit the robot (naming it).
    """
    previous = None if qdot_previous is None else np.asarray(qdot_previous, dtype=np.float64)
    state = StepState(robot, np.asarray(q, dtype=np.float64), dt, previous, tuple(obstacles))
    task = EndEffectorTask(np.asarray(ee_velocity, dtype=np.float64), ee_weight)
    return Step(state, (*terms, task), tuple(limits)).evaluate()


@dataclass(frozen=True, eq=False)
class StepSpec:
    """What a run's steps share (module docstring); :meth:`at` makes one step.

    Attributes:
        robot: the kinematic model.
        terms: the terms of cost (3) but the task, in row order.
        limits: the limits in row order (the velocity box first, when there is one).
        obstacles: the obstacles the references and the collision limits read.
        dt: the control period, s.
        ee_weight: ``k_n`` of Eq. (12).
    """

    robot: Robot
    terms: tuple[CostTerm, ...] = ()
    limits: tuple[Limit, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    dt: float = DEFAULT_DT
    ee_weight: float = 1.0

    def at(self, q: ArrayLike, ee_velocity: ArrayLike, *,
           qdot_previous: ArrayLike | None = None, dt: float | None = None) -> Step:
        """:func:`build_step` with this spec's parts (``dt``: this step's period, default the
        spec's)."""
        return build_step(self.robot, q, ee_velocity, terms=self.terms, limits=self.limits,
                          obstacles=self.obstacles, dt=self.dt if dt is None else dt,
                          qdot_previous=qdot_previous, ee_weight=self.ee_weight)

    def with_obstacles(self, obstacles: Sequence[Obstacle]) -> StepSpec:
        """The same spec with ``obstacles`` (a new world)."""
        return replace(self, obstacles=tuple(obstacles))


def velocity_limit(robot: Robot, qdot_min: ArrayLike | None = None,
                   qdot_max: ArrayLike | None = None, *, use_velocity_limits: bool = True,
                   scale: float = 1.0) -> VelocityLimit | None:
    """The velocity box of a step: explicit ``qdot_min``/``qdot_max`` (rad/s) win; a side left
    ``None`` is the robot's limit times ``scale`` when ``use_velocity_limits``, else unbounded
    (``None`` for no box at all)."""
    if qdot_min is None and qdot_max is None and not use_velocity_limits:
        return None
    dof = robot.dof
    lower = None if qdot_min is None else np.asarray(qdot_min, dtype=np.float64)
    upper = None if qdot_max is None else np.asarray(qdot_max, dtype=np.float64)
    if not use_velocity_limits:
        lower = np.full(dof, -np.inf) if lower is None else lower
        upper = np.full(dof, np.inf) if upper is None else upper
    return VelocityLimit(lower, upper, scale)


def reference_terms(*, references: Mapping[str, ArrayLike] | None = None,
                    weights: Mapping[str, float] | None = None,
                    law: ReferenceLaw | None = None, law_points: Sequence[str] = (),
                    along_links: bool = False, link_weight: float = 1.0,
                    link_radius: float = 0.0, posture: Posture | None = None,
                    extra: Sequence[Term] = ()) -> tuple[CostTerm, ...]:
    """The terms of cost (3) but the task, in row order: explicit ``references`` (point -> ``Xd_i``,
    m/s) or the reference ``law`` on ``law_points``, with ``weights`` (``k_i``, default 1); the link
    references of ``law`` when ``along_links``; the ``posture`` term; ``extra`` given terms."""
    weights = dict(weights or {})
    terms: list[CostTerm] = []
    if references or (weights and law is None):
        # every weight is checked against the robot's points, also one without a reference
        terms.append(ReferenceTerm({point: np.asarray(v, dtype=np.float64)
                                    for point, v in (references or {}).items()}, weights))
    if law is not None:
        if law_points:
            terms.append(LawReferences(law, tuple(law_points),
                                       {point: weights.get(point, 1.0) for point in law_points}))
        if along_links:
            terms.append(LinkReferences(law, link_radius, link_weight))
    if posture is not None:
        terms.append(PostureTerm(posture))
    if extra:
        terms.append(GivenReferences(tuple(extra)))
    return tuple(terms)


def step_spec(robot: Robot, *, terms: Sequence[CostTerm] = (),
              qdot_min: ArrayLike | None = None, qdot_max: ArrayLike | None = None,
              use_velocity_limits: bool = True, velocity_scale: float = 1.0,
              constraints: ConstraintOptions | None = None,
              obstacles: Sequence[Obstacle] = (), dt: float | None = None,
              ee_weight: float = 1.0) -> StepSpec:
    """A :class:`StepSpec` from plain values: the velocity box (:func:`velocity_limit`) followed by
    the limits of ``constraints``; ``dt``: the period (default the options' ``dt``, else
    :data:`DEFAULT_DT`)."""
    box = velocity_limit(robot, qdot_min, qdot_max, use_velocity_limits=use_velocity_limits,
                         scale=velocity_scale)
    limits: tuple[Limit, ...] = () if box is None else (box,)
    if constraints is not None:
        limits += tuple(constraints.limits)
        if dt is None:
            dt = float(constraints.dt)
    return StepSpec(robot, tuple(terms), limits, tuple(obstacles),
                    DEFAULT_DT if dt is None else float(dt), float(ee_weight))


def build_problem(robot: Robot, q: ArrayLike, references: Mapping[str, ArrayLike],
                  weights: Mapping[str, float], ee_velocity: ArrayLike, *,
                  qdot_min: ArrayLike | None = None, qdot_max: ArrayLike | None = None,
                  ee_weight: float = 1.0, use_velocity_limits: bool = True,
                  obstacles: Sequence[Obstacle] = (),
                  constraints: ConstraintOptions | None = None) -> Problem:
    """The raw-mode :class:`~qpredund.Problem` of cost (3) with constraint (7) for ``robot`` at
    ``q`` (rad): :meth:`Problem.from_step` of the step of these values (the same QP).

    One term ``k_i |Xd_i - J_i qd|^2`` per entry of ``references`` (point -> ``Xd_i``, m/s), in
    order, ``k_i = weights[point]`` (default 1.0); the task ``J_n qd = Xd_n`` with ``Xd_n =
    ee_velocity``; the bounds of :func:`velocity_limit`; the rows of ``constraints`` for
    ``obstacles`` (with the options' ``dt`` and ``qdot_previous``).

    Raises:
        InvalidProblem: an unknown point, a reference on the end-effector, a malformed value.
    """
    spec = step_spec(robot, terms=reference_terms(references=references, weights=weights),
                     qdot_min=qdot_min, qdot_max=qdot_max,
                     use_velocity_limits=use_velocity_limits, constraints=constraints,
                     obstacles=obstacles, ee_weight=ee_weight)
    previous = None if constraints is None else constraints.qdot_previous
    return Problem.from_step(spec.at(q, ee_velocity, qdot_previous=previous))
