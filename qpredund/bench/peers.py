"""Benchmark 2: the peer a user would pick instead, Pink (``pin-pink``), doing the same job.

The job, one control step of the 7-DoF sequence of benchmark 1 (same ``q``, same velocities, same
bounds, in the same order), *including the Jacobians*:

* qpredund: ``build_problem(robot, q, references, weights, ee_velocity, qdot_min, qdot_max)``
  (Pinocchio ``computeJointJacobians`` + ``updateFramePlacements`` and the frame Jacobians of the
  bundled Panda) and ``Controller.solve`` (warm workspace).
* Pink: ``Configuration.update(q)`` (the same two Pinocchio calls), one target per task, and
  ``solve_ik``. The end-effector pose task is a hard constraint (``constraints=[FrameTask]``), as
  ``J_n qd = Xd_n`` is for qpredund; each control point's reference velocity is a position-only
  ``FrameTask`` (``orientation_cost = 0``) whose cost weight squared is ``k_i``, so the cost is
  ``sum_i k_i |J_i qd - Xd_i|^2`` up to a factor; the joint-velocity bounds are a ``VelocityLimit``
  with the same limits (no configuration limit, qpredund has none here either).

How it is made fair:

* the same Panda URDF, the same frames, the same per-step data, both warm (after the same warm-up);
* the same solver through the same library for each row (OSQP, then ProxQP) with equivalent
  tolerances: Pink solves for the displacement ``dq = qd dt``, so its absolute tolerances are the
  controller's times ``dt`` (every residual scales with ``dt``), relative tolerances and iteration
  limits are the same, OSQP polishes with 20 refinement steps on both sides;
* targets are set so that Pink's task errors are exactly the commanded twists times ``dt``
  (``T_target = T exp6(local twist dt)``), and the answers are compared: the largest relative
  difference is reported (Pink's Jlog6 linearisation makes them differ by about ``|twist| dt``);
* Pink sets its QP up each call (``qpsolvers.solve_problem``), as it does for every user.

Target: qpredund <= 0.3x Pink (median).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..controller import Controller, relative_difference
from .common import ratio, target
from .sequences import DT, ControlSequence
from .stepping import time_methods

LIMIT = 0.3
#: (qpredund solver, qpsolvers/Pink solver name)
SOLVERS = (("osqp", "osqp"), ("proxsuite", "proxqp"))


def pink_available() -> tuple[bool, str]:
    try:
        import pink  # noqa: F401
    except ImportError as exc:
        return False, (f"pin-pink is not installed ({exc}); install the bench extra: "
                       "pip install -e '.[bench]'")
    return True, ""


def pink_options(solver: str, dt: float) -> dict[str, Any]:
    """qpsolvers keyword arguments for Pink, as accurate as the controller's answers (docstring;
    OSQP: :data:`~qpredund.bench.baselines.BASELINE_OSQP_EPS`)."""
    from ..solvers.base import SolverSettings
    from .baselines import BASELINE_OSQP_EPS, BASELINE_OSQP_MAX_ITER

    s = SolverSettings()
    if solver == "osqp":
        return {"eps_abs": BASELINE_OSQP_EPS * dt, "eps_rel": BASELINE_OSQP_EPS,
                "polishing": s.osqp_polish, "polish_refine_iter": s.osqp_polish_refine_iter,
                "max_iter": BASELINE_OSQP_MAX_ITER,
                "eps_prim_inf": 1e-7 * dt, "eps_dual_inf": 1e-7 * dt, "raise_error": False}
    return {"eps_abs": s.proxsuite_eps * dt, "eps_rel": 0.0, "max_iter": s.proxsuite_max_iter}


class PinkStep:
    """Pink set up once for the Panda; :meth:`__call__` is one control step."""

    def __init__(self, sequence: ControlSequence, solver: str) -> None:
        import pink
        import pinocchio as pin
        from pink.limits import VelocityLimit
        from pink.tasks import FrameTask

        from ..robots.pinocchio_arm import PANDA_EE_FRAME, PANDA_URDF

        self.pin = pin
        self.pink = pink
        self.solver = solver
        self.options = pink_options("osqp" if solver == "osqp" else "proxsuite", DT)
        model = pin.buildModelFromUrdf(str(PANDA_URDF))
        q0 = sequence.inputs[0][0]
        self.configuration = pink.Configuration(model, model.createData(), q0)
        self.ee_task = FrameTask(PANDA_EE_FRAME, position_cost=1.0, orientation_cost=1.0)
        weights = sequence.weights or {}
        self.point_tasks = {point: FrameTask(point, position_cost=float(np.sqrt(k)),
                                             orientation_cost=0.0)
                            for point, k in weights.items()}
        self.limits = [VelocityLimit(model, velocity_limit=np.asarray(sequence.bound))]
        self.ee_frame = PANDA_EE_FRAME
        self.inputs = sequence.inputs

    def __call__(self, k: int) -> np.ndarray | None:
        pin = self.pin
        q, ee_velocity, references = self.inputs[k]
        configuration = self.configuration
        configuration.update(q)
        pose = configuration.get_transform_frame_to_world(self.ee_frame)
        local = np.concatenate([pose.rotation.T @ ee_velocity[:3], pose.rotation.T @ ee_velocity[3:]])
        self.ee_task.set_target(pose * pin.exp6(pin.Motion(local * DT)))
        for point, task in self.point_tasks.items():
            frame = configuration.get_transform_frame_to_world(point)
            task.set_target(pin.SE3(frame.rotation, frame.translation + references[point] * DT))
        try:
            return self.pink.solve_ik(configuration, list(self.point_tasks.values()), DT,
                                      solver=self.solver, constraints=[self.ee_task],
                                      limits=self.limits, safety_break=False, **self.options)
        except self.pink.exceptions.NoSolutionFound:
            return None


class QpredundStep:
    """qpredund on the same job: the robot's Jacobians, ``build_problem``, ``Controller.solve``."""

    def __init__(self, sequence: ControlSequence, solver: str) -> None:
        from ..robots import load_robot
        from ..step import build_problem

        self.robot = load_robot({"kind": "panda", "ee_task": "pose"})
        self.build_problem = build_problem
        self.controller = Controller("qp", solver)
        self.inputs = sequence.inputs
        self.weights = dict(sequence.weights or {})
        self.lower = -np.asarray(sequence.bound)
        self.upper = np.asarray(sequence.bound)

    def __call__(self, k: int) -> np.ndarray | None:
        q, ee_velocity, references = self.inputs[k]
        problem = self.build_problem(self.robot, q, references, self.weights, ee_velocity,
                                     qdot_min=self.lower, qdot_max=self.upper)
        return self.controller.solve(problem).qdot


def run(sequence: ControlSequence, *, warmup: int, rounds: int) -> dict[str, Any]:
    """Benchmark 2 on the Panda ``sequence`` of benchmark 1; returns the JSON section."""
    available, reason = pink_available()
    if not available:
        return {"skipped": reason}
    functions: dict[str, Callable[[int], Any]] = {}
    for ours, theirs in SOLVERS:
        functions[f"qpredund/{ours}"] = QpredundStep(sequence, ours)
        functions[f"pink/{theirs}"] = PinkStep(sequence, theirs)
    names = list(functions)
    stats, answers = time_methods(functions, len(sequence), warmup, rounds, "pink")
    ratios, targets, agreement, failures = {}, [], {}, {}
    for ours, theirs in SOLVERS:
        a, b = f"qpredund/{ours}", f"pink/{theirs}"
        ratios[f"{a}/{b}"] = ratio(stats[a].median_us, stats[b].median_us)
        ratios[f"p99 {a}/{b}"] = ratio(stats[a].p99_us, stats[b].p99_us)
        targets.append(target(ratios[f"{a}/{b}"], LIMIT, f"{a} <= {LIMIT}x {b} (median)"))
        diffs = [relative_difference(np.asarray(x), np.asarray(y))
                 for x, y in zip(answers[a][warmup:], answers[b][warmup:])
                 if x is not None and y is not None]
        agreement[f"{a} vs {b}"] = max(diffs) if diffs else None
    for name in names:
        failures[name] = sum(1 for x in answers[name][warmup:] if x is None)
    return {
        "robot": "bundled Panda URDF (qpredund/robots/data/panda.urdf), pose task",
        "warmup_steps": warmup,
        "timed_steps": len(sequence) - warmup,
        "stats": {name: s.as_dict() for name, s in stats.items()},
        "ratios": ratios,
        "targets": targets,
        "failed_steps": failures,
        "max_relative_difference": agreement,
        "pink_options": {name: pink_options(solver, DT) for name, solver in
                         (("osqp", "osqp"), ("proxqp", "proxsuite"))},
        "fairness": (
            "same Panda URDF, frames, per-step q/velocities/bounds and order; both warm after the "
            "same warm-up; the step includes the Jacobians on both sides (Pinocchio "
            "computeJointJacobians + updateFramePlacements); end-effector pose as a hard equality "
            "on both (Pink constraints=[FrameTask]); references as position-only FrameTasks with "
            "cost^2 = k_i; the same velocity limits (Pink VelocityLimit); the same solver through "
            "qpsolvers with equivalent tolerances (Pink's absolute ones times dt, since it solves "
            "for dq = qd dt); answers compared (max relative difference reported)."),
    }
