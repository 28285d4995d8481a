"""The public step API: a stateful controller that a user's own loop calls once per period.

A :class:`Servo` is what a ros2_control velocity controller, a vendor driver or a simulator loop
calls every control period with the arm's measured ``q``::

    servo = Servo.from_scenario(load_scenario("harvest_panda"))
    q = read_joint_positions()
    while not servo.done:
        command = servo.step(q)                 # or servo.step(q, ee_velocity=...) without a path
        send_joint_velocities(command.qdot)     # rad/s, finite; zeros when no answer (hold still)
        q = read_joint_positions()

One step, at ``q`` (rad) with the period ``dt`` (s):

1. the end-effector velocity: the one given (``ee_velocity``, m/s), or from the path at the path
   clock ``tau`` with closed-loop tracking, ``Xd_n = xdot_d(tau) + K (x_d(tau) - x(q))``;
2. the :class:`~qpredund.step.Step` of the spec at ``q`` (:meth:`~qpredund.step.StepSpec.at`),
   with the previous command as ``qdot_previous`` (the acceleration rows read it);
3. the :class:`~qpredund.Controller`'s answer (its solver workspace kept warm across steps);
4. the path clock advances by the answer's task scale: ``tau += s dt`` (``s = 0`` without an
   answer), so a scaled step slows the path instead of letting the target run ahead.

The :class:`Command` carries ``qdot``, the status and the task scale, the path time after the
clock advanced, the binding rows' labels and the smallest clearances. ``update_obstacles``
replaces the world between steps; ``reset`` starts again at rest with the clock at 0.

:func:`qpredund.simulation.simulate` is a loop of ``Servo.step`` that integrates ``q += qd dt``
itself; a user's loop that integrates in the same way gets the same trace, bit for bit
(tests/test_servo.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .arrays import FloatArray, as_vector
from .controller import Controller
from .errors import InvalidProblem
from .geometry.obstacles import Obstacle
from .result import DEFAULT_SOLVER, Method, Result, Solver, Status
from .step import Step, StepSpec
from .trajectory import Trajectory

if TYPE_CHECKING:
    from .scenario import Scenario


@dataclass(frozen=True, eq=False)
class Command:
    """What one :meth:`Servo.step` returns.

    Attributes:
        qdot: the joint velocities to send (dof,), rad/s: finite always, zeros when the step got
            no answer (``answered`` False; the arm holds still).
        status: the controller's status (``ok``, ``scaled``, ``infeasible``, ...).
        task_scale: ``s`` of ``J_n qd = s Xd_n`` (0 without an answer).
        path_time: the path clock after this step, s (the time of the target on the path; for a
            servo without a path, the sum of ``s dt``).
        active_constraints: labels of the binding rows (``damper:<segment>/<obstacle>``, ...).
        ee_velocity: ``Xd_n`` asked of this step, m/s.
        x, x_desired: the end-effector position at ``q`` and its target on the path, m (``None``
            without a path).
        answered: whether the controller gave a ``qd``.
        solve_time_s: the controller's solve time, s.
        bound_active: whether a joint-velocity bound binds.
        acceleration_relaxation: ``sigma`` (the acceleration limits were widened by ``sigma
            qddot_max dt``).
        step: the step that was solved (its state, terms and rows).
        result: the controller's :class:`~qpredund.Result`.
    """

    qdot: FloatArray
    status: Status
    task_scale: float
    path_time: float
    active_constraints: tuple[str, ...]
    ee_velocity: FloatArray
    x: FloatArray | None = None
    x_desired: FloatArray | None = None
    answered: bool = True
    solve_time_s: float = 0.0
    bound_active: bool = False
    acceleration_relaxation: float = 0.0
    step: Step | None = field(default=None, repr=False)
    result: Result | None = field(default=None, repr=False)
    link_radius: float = 0.0
    link_radii: Mapping[str, float] = field(default_factory=dict, repr=False)

    @cached_property
    def clearances(self) -> dict[str, tuple[str, float]]:
        """Obstacle id -> ``(segment, clearance m)`` of the nearest link segment at this step's
        ``q`` (the link radii counted; computed when first read, shared with the collision rows
        when they used the same radii)."""
        if self.step is None:
            return {}
        nearest: dict[str, tuple[str, float]] = {}
        for found in self.step.state.clearances(self.link_radius, self.link_radii):
            current = nearest.get(found.obstacle_id)
            if current is None or found.distance < current[1]:
                nearest[found.obstacle_id] = (found.segment, float(found.distance))
        return nearest


class Servo:
    """The stateful step API (module docstring).

    Args:
        spec: the run's :class:`~qpredund.step.StepSpec` (robot, terms, limits, obstacles, ``dt``).
        path: the end-effector path to follow with the path clock (``None``: ``ee_velocity`` is
            given to every :meth:`step`).
        duration: when the path is done, s (default: its last waypoint's time).
        tracking_gain: ``K`` of the closed-loop tracking, 1/s.
        method, solver: the controller's (``solver`` for the QP only; default
            :data:`~qpredund.result.DEFAULT_SOLVER`).
        link_radius, link_radii: the link model of :attr:`Command.clearances`, m.
    """

    def __init__(self, spec: StepSpec, *, path: Trajectory | None = None,
                 duration: float | None = None, tracking_gain: float = 0.0, method: Method | str = Method.QP,
                 solver: Solver | str | None = None, link_radius: float = 0.0,
                 link_radii: Mapping[str, float] | None = None) -> None:
        self.spec = spec
        self.path = path
        self.duration = (float(path.times[-1]) if path is not None else 0.0) \
            if duration is None else float(duration)
        self.tracking_gain = float(tracking_gain)
        self.method = Method(method)
        self.solver = (Solver(solver) if solver is not None else DEFAULT_SOLVER) \
            if self.method is Method.QP else None
        self.controller = Controller(self.method, self.solver or DEFAULT_SOLVER)
        self.link_radius = float(link_radius)
        self.link_radii = dict(link_radii or {})
        self._progress = 0.0
        self.previous = np.zeros(spec.robot.dof)

    @classmethod
    def from_scenario(cls, scenario: Scenario, method: Method | str = Method.QP,
                      solver: Solver | str | None = None) -> Servo:
        """A servo of ``scenario``: its terms, bounds, obstacles, path and gain; the limits of its
        ``[constraints]`` for a QP run (the closed forms ignore rows)."""
        method = Method(method)
        spec = scenario.step_spec(constraints=method is Method.QP)
        return cls(spec, path=scenario.path, duration=scenario.duration,
                   tracking_gain=scenario.tracking_gain,
                   method=method, solver=solver, link_radius=scenario.link_radius,
                   link_radii=scenario.link_radii)

    # -- state -------------------------------------------------------------------------------

    @property
    def dt(self) -> float:
        """The control period, s."""
        return self.spec.dt

    @property
    def path_time(self) -> float:
        """The path clock ``tau``, s."""
        return self._progress * self.spec.dt

    @property
    def progress(self) -> float:
        """The path clock in periods of :attr:`dt` (exact integers while no step is scaled)."""
        return self._progress

    @property
    def nominal_steps(self) -> int:
        """``ceil(duration / dt)``: the steps of a run in which no step is scaled."""
        return math.ceil(self.duration / self.spec.dt - 1e-9)

    @property
    def done(self) -> bool:
        """Whether the path clock has reached :attr:`duration` (False without a path)."""
        return self.path is not None and self._progress >= self.nominal_steps - 1e-9

    def reset(self) -> None:
        """At rest (previous command zero), the clock at 0, the solver cold."""
        self._progress = 0.0
        self.previous = np.zeros(self.spec.robot.dof)
        self.controller.reset()

    def update_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """The obstacles of the next steps (a new world; the row count follows their number)."""
        self.spec = self.spec.with_obstacles(obstacles)

    # -- one step ----------------------------------------------------------------------------

    def target(self, q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Xd_n, x, x_desired)`` at ``q`` from the path at the clock (module docstring)."""
        if self.path is None:
            raise InvalidProblem("ee_velocity: missing (this servo has no path to follow)")
        x = self.spec.robot.ee_pose(q)
        x_desired, xdot_desired, _ = self.path(self._progress * self.spec.dt)
        return xdot_desired + self.tracking_gain * (x_desired - x), x, x_desired

    def step(self, q: ArrayLike, *, dt: float | None = None,
             ee_velocity: ArrayLike | None = None) -> Command:
        """One control period at ``q`` (rad): the command, the clock advanced (module docstring).

        Raises:
            InvalidProblem, InvalidScenario: a malformed ``q``, ``dt`` or ``ee_velocity`` (naming
                the field); the servo's state is unchanged then.
        """
        period = self.spec.dt if dt is None else float(dt)
        x = x_desired = None
        if ee_velocity is None:
            velocity, x, x_desired = self.target(q)
        else:
            velocity = as_vector(ee_velocity, "ee_velocity")
        answer = self._solve(q, velocity, period)
        answered = answer.qdot is not None
        qdot = answer.qdot if answer.qdot is not None else np.zeros(self.spec.robot.dof)
        scale = min(1.0, max(0.0, answer.task_scale)) if answered else 0.0
        self._progress += scale if period == self.spec.dt else scale * period / self.spec.dt
        self.previous = qdot
        return Command(qdot=qdot, status=answer.status,
                       task_scale=answer.task_scale if answered else 0.0,
                       path_time=self.path_time, active_constraints=answer.active_constraints,
                       ee_velocity=velocity, x=x, x_desired=x_desired, answered=answered,
                       solve_time_s=answer.solve_time_s, bound_active=answer.bound_active,
                       acceleration_relaxation=answer.acceleration_relaxation, step=answer.step,
                       result=answer.result, link_radius=self.link_radius,
                       link_radii=self.link_radii)

    def _solve(self, q: ArrayLike, ee_velocity: FloatArray, dt: float) -> Answer:
        """The answer at ``q`` for ``Xd_n = ee_velocity``: the spec's step, solved locally (a
        remote servo sends it to a server instead)."""
        step = self.spec.at(q, ee_velocity, qdot_previous=self.previous, dt=dt)
        result = self.controller.solve(step)
        return Answer(result.qdot, result.status, float(result.task_scale),
                      result.active_constraints, result.solve_time_s, bool(result.active_bounds),
                      result.acceleration_relaxation, step, result)


class Answer(NamedTuple):
    """What :meth:`Servo._solve` returns: a controller's answer and, when local, its step."""

    qdot: FloatArray | None
    status: Status
    task_scale: float
    active_constraints: tuple[str, ...]
    solve_time_s: float
    bound_active: bool
    acceleration_relaxation: float
    step: Step | None = None
    result: Result | None = None
