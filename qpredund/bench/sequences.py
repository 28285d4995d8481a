"""Control-loop sequences to time: slowly changing Jacobians, bounds that sometimes bind.

Every sequence is a list of :class:`~qpredund.Problem` (built outside the timed region) plus the
same data as plain arrays (:class:`Raw`) for the hand-written baselines, so every method sees the
same matrices in the same order.

* :func:`panda_sequence`: the bundled 7-DoF Panda (``load_robot({"kind": "panda", "ee_task": "pose"})``,
  its five control frames), joints swaying slowly around the ready pose at 1 kHz, the end-effector on
  a 0.15 m/s circle while turning at up to 0.2 rad/s, the elbow and forearm pushed away by reference
  velocities. The pose task (6 rows) because with the position task (3 rows) the Panda's last joint
  moves no control point, so ``Sigma1^`` is singular and Eq. (21) does not exist.
* :func:`planar_sequence`: a planar arm of ``dof`` equal links (1.5 m in all), a reference on every
  link end but the last, the tip on a 0.1 m/s circle.

Bounds: symmetric ``|qd_j| <= b_j`` with ``b_j`` the :data:`BOUND_QUANTILE` quantile of ``|qd_j|`` of
the unbounded optimum (Eq. (21)) over the sequence, so that some steps have a joint at a bound.
The bounds of the joints at a bound in a step that is infeasible (it would need task scaling, an LP,
which is not what is timed here) are widened by :data:`WIDEN` until no step is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ..arrays import FloatArray
from ..controller import Controller
from ..problem import Problem
from ..result import Status

#: Control period of the sequences, s.
DT = 1e-3
#: Quantile of the unbounded |qd_j| over the sequence used as the bound b_j.
BOUND_QUANTILE = 0.97
#: Factor a bound is widened by while a step that needs it at its bound is infeasible.
WIDEN = 1.05
#: Rounds of widening before giving up (the sequence is then used as it is, statuses reported).
MAX_WIDENINGS = 60
#: Panda's ready pose, rad.
PANDA_READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@dataclass(frozen=True)
class Raw:
    """One step's data as a user holds it: lists of arrays."""

    jacobians: tuple[FloatArray, ...]
    velocities: tuple[FloatArray, ...]
    weights: tuple[float, ...]
    ee_jacobian: FloatArray
    ee_velocity: FloatArray
    ee_weight: float
    lb: FloatArray
    ub: FloatArray


@dataclass(frozen=True)
class ControlSequence:
    """A control-loop sequence: problems, raw data, and what the bounds do on it."""

    name: str
    dof: int
    problems: tuple[Problem, ...]
    raw: tuple[Raw, ...]
    bound: FloatArray
    bound_active_fraction: float   # steps where the bounded QP has a joint at a bound
    statuses: Mapping[str, int]
    #: Per step, what a robot-level user holds: ``(q, ee_velocity, references)`` (Panda only).
    inputs: tuple[tuple[FloatArray, FloatArray, dict[str, FloatArray]], ...] = ()
    #: ``k_i`` per control point of ``inputs``.
    weights: Mapping[str, float] | None = None

    def __len__(self) -> int:
        return len(self.problems)

    def describe(self) -> dict:
        first = self.problems[0]
        return {"name": self.name, "dof": self.dof, "steps": len(self), "terms": len(first.terms),
                "term_rows": [int(t.jacobian.shape[0]) for t in first.terms],
                "ee_rows": first.task_size, "bound_rad_s": [float(b) for b in self.bound],
                "bound_active_fraction": self.bound_active_fraction,
                "statuses": dict(self.statuses), "dt_s": DT}


def raw_of(problem: Problem) -> Raw:
    return Raw(jacobians=tuple(np.array(t.jacobian) for t in problem.terms),
               velocities=tuple(np.array(t.velocity) for t in problem.terms),
               weights=tuple(float(t.weight) for t in problem.terms),
               ee_jacobian=np.array(problem.ee_jacobian), ee_velocity=np.array(problem.ee_velocity),
               ee_weight=float(problem.ee_weight), lb=np.array(problem.lower_bounds()),
               ub=np.array(problem.upper_bounds()))


def _bounded(make: Callable[[int, FloatArray | None], Problem], steps: int, name: str,
             dof: int, **extra) -> ControlSequence:
    """Choose the bounds (module docstring) and build the sequence with them."""
    free = Controller("closed-form")
    unbounded = np.array([free.solve(make(k, None)).qdot for k in range(steps)])
    bound = np.maximum(np.quantile(np.abs(unbounded), BOUND_QUANTILE, axis=0), 1e-3)
    controller = Controller("qp", "osqp")
    for _ in range(MAX_WIDENINGS):
        problems = [make(k, bound) for k in range(steps)]
        results = [controller.solve(p) for p in problems]
        statuses: dict[str, int] = {}
        for r in results:
            statuses[r.status.value] = statuses.get(r.status.value, 0) + 1
        stuck = [r for r in results if r.status is not Status.OK]
        if not stuck:
            break
        widen = np.ones(dof)
        for r in stuck:
            joints = list(r.active_bounds) or list(range(dof))
            widen[joints] = WIDEN
        bound = bound * widen
        controller.reset()
    active = float(np.mean([bool(r.active_bounds) for r in results]))
    return ControlSequence(name=name, dof=dof, problems=tuple(problems),
                     raw=tuple(raw_of(p) for p in problems), bound=bound,
                     bound_active_fraction=active, statuses=statuses, **extra)


def panda_sequence(steps: int) -> ControlSequence:
    """The 7-DoF Panda control loop (module docstring)."""
    from ..robots import load_robot
    from ..step import build_problem

    robot = load_robot({"kind": "panda", "ee_task": "pose"})
    phases = np.linspace(0.0, 2.0 * np.pi, robot.dof, endpoint=False)
    weights = {"panda_link3": 0.2, "panda_link4": 1.0, "panda_link5": 0.5,
               "panda_link7": 0.2, "panda_link8": 0.1}
    omega = 2.0 * np.pi * 0.5          # rad/s: one circle every 2 s

    def inputs(k: int) -> tuple[FloatArray, FloatArray, dict[str, FloatArray]]:
        t = k * DT
        q = PANDA_READY + 0.25 * np.sin(0.4 * np.pi * t + phases)
        ee_velocity = np.array([-0.15 * np.sin(omega * t), 0.15 * np.cos(omega * t),
                                0.05 * np.sin(2.0 * omega * t), 0.0, 0.0, 0.2 * np.cos(omega * t)])
        references = {
            "panda_link3": np.zeros(3),
            "panda_link4": np.array([0.0, 0.02, 0.05 * (1.0 + np.sin(0.5 * omega * t))]),
            "panda_link5": np.array([0.0, -0.03 * (1.0 + np.cos(0.7 * omega * t)), 0.0]),
            "panda_link7": np.zeros(3),
            "panda_link8": np.zeros(3),
        }
        return q, ee_velocity, references

    def make(k: int, bound: FloatArray | None) -> Problem:
        q, ee_velocity, references = inputs(k)
        if bound is None:
            return build_problem(robot, q, references, weights, ee_velocity,
                                 use_velocity_limits=False)
        return build_problem(robot, q, references, weights, ee_velocity,
                             qdot_min=-bound, qdot_max=bound)

    return _bounded(make, steps, "panda-7dof", robot.dof,
                    inputs=tuple(inputs(k) for k in range(steps)), weights=weights)


def planar_sequence(dof: int, steps: int) -> ControlSequence:
    """A planar arm of ``dof`` links (module docstring)."""
    from ..robots import PlanarArm
    from ..step import build_problem

    robot = PlanarArm([1.5 / dof] * dof, name=f"planar{dof}")
    # A curl of 3/4 of a turn spread over the links keeps the arm far from the straight (singular)
    # pose; each joint sways a little around it.
    base = np.full(dof, 1.5 * np.pi / dof)
    base[0] = 0.3
    phases = np.linspace(0.0, 2.0 * np.pi, dof, endpoint=False)
    omega = 2.0 * np.pi * 0.5
    pushed = range(max(1, dof // 3), max(2, (2 * dof) // 3) + 1)

    def make(k: int, bound: FloatArray | None) -> Problem:
        t = k * DT
        q = base + 0.05 * np.sin(0.4 * np.pi * t + phases)
        ee_velocity = 0.1 * np.array([-np.sin(omega * t), np.cos(omega * t)])
        references = {}
        for link in range(1, dof):
            if link in pushed:
                references[f"link{link}"] = np.array([-0.02 * (1.0 + np.sin(0.5 * omega * t)), 0.01])
            else:
                references[f"link{link}"] = np.zeros(2)
        weights = {name: 1.0 for name in references}
        if bound is None:
            return build_problem(robot, q, references, weights, ee_velocity,
                                 use_velocity_limits=False)
        return build_problem(robot, q, references, weights, ee_velocity,
                             qdot_min=-bound, qdot_max=bound)

    return _bounded(make, steps, f"planar-{dof}dof", dof)

