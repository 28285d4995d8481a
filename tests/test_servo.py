"""The step API (qpredund.servo.Servo) and the one model path under it (issue 24).

* A user's own loop of ``Servo.step`` that integrates ``q`` as ``simulate`` does gives the same
  trace as ``qpredund simulate`` on harvest_panda, bit for bit.
* A loop that owns ``q`` and applies the command with a one-period lag (a robot driver) keeps the
  path clock and the acceleration limits, and reaches the fruit.
* The end-effector Jacobian is evaluated once per step: in ``simulate`` and in the model-mode
  handler (counted on the robot object).
* ``formulate(step)`` and ``formulate(Problem.from_step(step))`` are the same QP, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpredund import Controller
from qpredund.errors import InvalidProblem
from qpredund.formulation import formulate
from qpredund.geometry import Sphere
from qpredund.problem import Problem
from qpredund.scenario import load_scenario
from qpredund.servo import Servo
from qpredund.simulation import simulate
from qpredund.step import build_step, reference_terms, step_spec


@pytest.fixture(scope="module")
def harvest():
    return load_scenario("harvest_panda")


class CountingRobot:
    """A robot wrapper that counts ``ee_jacobian`` calls (everything else passes through)."""

    def __init__(self, robot):
        self._robot = robot
        self.ee_jacobian_calls = 0

    def ee_jacobian(self, q):
        self.ee_jacobian_calls += 1
        return self._robot.ee_jacobian(q)

    def __getattr__(self, name):
        return getattr(self._robot, name)


def test_servo_loop_gives_simulate_trace_bit_for_bit(harvest):
    trace = simulate(harvest, "qp", "daqp", progress=False)
    servo = Servo.from_scenario(harvest, "qp", "daqp")
    q = np.array(harvest.q0, dtype=np.float64)
    qs, qdots, scales, labels = [q], [], [], []
    while not servo.done and len(qdots) < 3 * servo.nominal_steps:
        command = servo.step(q)
        qdots.append(command.qdot)
        scales.append(command.task_scale)
        labels.append(command.active_constraints)
        q = q + command.qdot * servo.dt
        qs.append(q)
    assert len(qdots) == trace.qdot.shape[0]
    assert np.array_equal(np.array(qs), trace.q)
    assert np.array_equal(np.array(qdots), trace.qdot)
    assert np.array_equal(np.array(scales), trace.task_scale)
    assert labels == trace.active_constraints
    assert servo.path_time == pytest.approx(trace.path_time[-1], abs=0.0)


def test_outside_loop_with_a_lag_keeps_clock_and_limits(harvest):
    """A driver that applies each command one period late (the README example)."""
    options = harvest.constraints.replace(qddot_max=8.0)
    scenario = harvest.with_constraints(options)
    servo = Servo.from_scenario(scenario)
    q = np.array(scenario.q0, dtype=np.float64)
    applied = np.zeros_like(q)                 # what the joints do this period
    previous = np.zeros_like(q)
    worst_jump = 0.0
    clearance = math.inf
    steps = 0
    while not servo.done and steps < 3 * servo.nominal_steps:
        command = servo.step(q)
        assert np.isfinite(command.qdot).all()
        worst_jump = max(worst_jump, float(np.max(np.abs(command.qdot - previous))))
        previous = command.qdot
        rigid = {o.id for o in scenario.obstacles if not o.flexible}
        clearance = min([clearance] + [d for oid, (_, d) in command.clearances.items()
                                       if oid in rigid])
        q = q + applied * servo.dt              # the previous command acts now
        applied = command.qdot
        steps += 1
    assert servo.done, f"path clock stopped at {servo.path_time:.3f} s"
    assert worst_jump <= 1.0 + 1e-6
    assert clearance > 0.0
    final = scenario.robot.ee_pose(q)
    assert np.linalg.norm(final - scenario.path.position(scenario.duration)) < 5e-3


def test_servo_given_ee_velocity_without_path(harvest):
    spec = harvest.step_spec()
    servo = Servo(spec)
    with pytest.raises(InvalidProblem, match="ee_velocity"):
        servo.step(harvest.q0)
    command = servo.step(harvest.q0, ee_velocity=np.zeros(harvest.robot.ee_task_size))
    assert command.answered and command.x is None and command.step is not None
    # the tool holds still; the links may move in the task's null space (the references)
    np.testing.assert_allclose(command.step.equality[0] @ command.qdot, 0.0, atol=1e-9)
    assert np.all(np.abs(command.qdot) <= harvest.constraints.qddot_max * servo.dt + 1e-9)
    assert servo.path_time == pytest.approx(servo.dt)
    with pytest.raises(InvalidProblem, match=r"ee_velocity\[0\]"):
        servo.step(harvest.q0, ee_velocity=[math.nan] * harvest.robot.ee_task_size)
    assert servo.path_time == pytest.approx(servo.dt)   # a refused step changes nothing


def test_update_obstacles_changes_the_rows(harvest):
    servo = Servo.from_scenario(harvest)
    before = servo.step(harvest.q0).step
    assert before is not None
    ball = Sphere(center=np.asarray(harvest.robot.ee_pose(harvest.q0))[:3] + [0.0, 0.0, 0.3],
                  radius=0.05, id="new_ball")
    servo.update_obstacles((*harvest.obstacles, ball))
    after = servo.step(harvest.q0).step
    assert after is not None
    assert after.limit_rows[2].count > before.limit_rows[2].count
    assert any("new_ball" in label for label in after.limit_rows[2].labels)
    assert "new_ball" in servo.step(harvest.q0).clearances


def test_one_ee_jacobian_per_step_in_simulate(harvest):
    counting = CountingRobot(harvest.robot)
    from dataclasses import replace
    scenario = replace(harvest, robot=counting, duration=0.2,
                       constraints=harvest.constraints)
    trace = simulate(scenario, "qp", "daqp", progress=False)   # with the Eq. (21) cross-check
    assert counting.ee_jacobian_calls == trace.qdot.shape[0]


def test_one_ee_jacobian_per_model_mode_request():
    from qpredund.client import model_request
    from qpredund.service import ServeConfig
    from qpredund.service.handlers import PoolCache, RequestHandler, ServedRobot

    config = ServeConfig()
    entry = next(e for e in config.robots if e.name == "panda")
    served = ServedRobot.load(entry)
    counting = CountingRobot(served.robot)
    from dataclasses import replace
    served = replace(served, robot=counting)
    handler = RequestHandler({served.name: served}, config.defaults, config.max_sessions)
    q = np.clip(np.zeros(counting.dof), counting.q_min, counting.q_max) + 0.1
    request = model_request(served.name, q.tolist(), [0.05, 0.0, 0.0][:counting.ee_task_size]
                            + [0.0] * (counting.ee_task_size - 3), None, {},
                            obstacles=[Sphere(center=[0.4, 0.0, 0.4], radius=0.05, id="b")],
                            constraints={"collision": True})
    pools = PoolCache()
    for k in range(3):
        ok, _ = handler.handle(request.SerializeToString(), served, pools)
        assert ok
        assert counting.ee_jacobian_calls == k + 1


def test_step_and_its_problem_are_one_qp(harvest):
    spec = harvest.step_spec()
    q = np.array(harvest.q0, dtype=np.float64) + 0.05
    step = spec.at(q, [0.01, -0.02, 0.03], qdot_previous=np.full(harvest.robot.dof, 0.1))
    a, b = formulate(step), formulate(Problem.from_step(step))
    for name in ("P", "q", "A", "b", "lb", "ub", "G", "h", "sigma1", "sigma2",
                 "reference_jacobian", "reference_velocity", "reference_weight"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.labels == b.labels
    assert (a.relaxation is None) == (b.relaxation is None)
    # and an independent sum of cost (3)'s terms, Eqs. (9) and (15)
    J_n, Xd_n = step.equality
    sigma1 = sum(2 * t.weight * t.jacobian.T @ t.jacobian for t in step.reference_terms)
    sigma2 = sum(2 * t.weight * t.jacobian.T @ t.velocity for t in step.reference_terms)
    np.testing.assert_allclose(a.P, sigma1 + 2 * step.ee_weight * J_n.T @ J_n, rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(-a.q, sigma2 + 2 * step.ee_weight * J_n.T @ Xd_n, rtol=1e-12,
                               atol=1e-12)
    r1, r2 = Controller().solve(step), Controller().solve(Problem.from_step(step))
    assert np.array_equal(r1.qdot, r2.qdot)


def test_build_step_names_the_bad_field(harvest):
    robot = harvest.robot
    terms = reference_terms(references={"no_such_point": [0.0, 0.0, 0.1]})
    with pytest.raises(InvalidProblem, match="no_such_point"):
        build_step(robot, harvest.q0, np.zeros(robot.ee_task_size), terms=terms)
    with pytest.raises(InvalidProblem, match="ee_velocity"):
        build_step(robot, harvest.q0, np.zeros(robot.ee_task_size + 1))
    spec = step_spec(robot, qdot_min=np.ones(robot.dof), qdot_max=-np.ones(robot.dof))
    with pytest.raises(InvalidProblem, match=r"qdot_min\[0\]"):
        spec.at(harvest.q0, np.zeros(robot.ee_task_size))
