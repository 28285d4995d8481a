"""The blocked-task limit (qpredund.limits.blocked_task) and blocked targets.

* the math of ``blocked_direction`` against an explicit null-space basis and an SVD;
* the rows: a fixed count per robot and obstacle list, absent far from obstacles, ``beta``
  continuous and shrinking as the link nears the obstacle;
* the UR5 scenes whose target no posture near the start reaches with ``d_s``: without the limit
  the wrists swing between their velocity limits and the forearm sinks inside ``d_s``; with it
  (the default) the arm stops at ``d_s``, smoothly, and reports ``s = 0``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from qpredund import InvalidScenario
from qpredund.geometry import Capsule
from qpredund.limits import BlockedTaskLimit, ClearanceParameters, ConstraintOptions
from qpredund.limits.blocked_task import blocked_direction
from qpredund.reachability import best_clearance_at
from qpredund.result import DEFAULT_SOLVER, Solver
from qpredund.scenario import load_scenario
from qpredund.experiments.scenes import done_when_misses, run_scene, scene_row, scene_runs
from qpredund.state import StepState

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_the_blocked_direction_is_the_smallest_singular_pair_of_the_task_without_the_row() -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        jacobian = rng.normal(size=(3, 6))
        # a row close to the row space of J_n: the task nearly blocked
        row = rng.normal(size=3) @ jacobian + rng.uniform(1e-4, 1.0) * rng.normal(size=6)
        found = blocked_direction(jacobian, row)
        basis = scipy.linalg.null_space(row[None, :])            # 6 x 5, orthonormal
        _, s, vt = np.linalg.svd(jacobian @ basis)
        sigma_n = np.linalg.svd(jacobian, compute_uv=False)[-1]
        assert found.relative == pytest.approx(s[-1] / sigma_n, rel=1e-7)
        assert found.sigma == pytest.approx(s[-1], rel=1e-7)
        v, u = found.joint_direction, found.task_direction
        assert abs(v @ row) <= 1e-9 * np.linalg.norm(row) and np.linalg.norm(v) == pytest.approx(1)
        expected = basis @ vt[2]                                # its right singular vector
        assert min(np.linalg.norm(v - expected), np.linalg.norm(v + expected)) < 1e-6
        np.testing.assert_allclose(jacobian @ v, found.sigma * u, atol=1e-9)
        # oriented to the side that approaching serves
        assert found.approach >= 0 and found.approach == pytest.approx(
            u @ jacobian @ row / np.linalg.norm(row))


def test_no_blocked_direction_where_the_task_is_singular_itself() -> None:
    jacobian = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    assert blocked_direction(jacobian, np.array([0.0, 1.0, 0.0])) is None


def test_a_row_in_the_task_row_space_blocks_its_direction_wholly() -> None:
    jacobian = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    found = blocked_direction(jacobian, np.array([-1.0, 0.0, 0.0]))     # g = -J_n[0]
    assert found is not None and found.sigma == 0.0 and found.relative == 0.0
    assert not found.joint_direction.any()
    np.testing.assert_allclose(found.task_direction, [-1.0, 0.0], atol=1e-12)
    assert found.approach == pytest.approx(1.0)


def test_rows_fixed_count_absent_far_away_and_continuous_in_the_clearance() -> None:
    scenario = load_scenario(CONFIGS / "ur5_branch.toml")
    robot = scenario.robot
    q = scenario.q0
    parameters = ClearanceParameters(link_radius=scenario.link_radius)
    limit = BlockedTaskLimit(parameters)
    segments = len(robot.segments(q))
    # a branch under the forearm at heights from far (no row) to d_s and inside it
    forearm = dict((name, (a, b)) for name, a, b in robot.segments(q))["forearm_link"]
    below = 0.5 * (forearm[0] + forearm[1])
    betas, counts = [], set()
    gaps = np.linspace(0.2, 0.015, 60)
    for gap in gaps:
        branch = Capsule(below - [0, 0.5, gap + scenario.link_radius + 0.015],
                         below + [0, 0.5, -(gap + scenario.link_radius + 0.015)], 0.015, id="b")
        state = StepState(robot, q, 0.01, None, (branch,))
        rows = limit.compute_rows(state)
        counts.add((rows.count, rows.labels))
        finite = np.isfinite(rows.bound)
        betas.append(float(rows.bound[finite].min()) if finite.any() else np.inf)
        if gap > parameters.safety_distance + 0.3 * (parameters.influence_distance
                                                     - parameters.safety_distance) + 0.01:
            assert not finite.any()                           # outside the zone: no rows
    assert len(counts) == 1 and next(iter(counts))[0] == segments
    assert any(np.isfinite(betas))
    finite = np.array([b for b in betas if np.isfinite(b)])
    # beta shrinks as the link approaches the branch, without a jump: Lipschitz in rho with the
    # constant (largest |v^T qd| in the box) / z <= |qdot_max| / z
    step_rho = (gaps[0] - gaps[1]) / (parameters.influence_distance - parameters.safety_distance)
    lipschitz = np.linalg.norm(robot.qdot_max) / limit.zone
    assert np.all(np.diff(finite) <= 1e-12)
    assert np.max(np.abs(np.diff(finite))) <= lipschitz * step_rho * (1 + 1e-9)
    assert finite[-1] < 0.5 * finite[0]


def test_options_validate_and_reach_the_limit_list() -> None:
    assert any(isinstance(limit, BlockedTaskLimit)
               for limit in ConstraintOptions(collision=True).limits)
    assert not any(isinstance(limit, BlockedTaskLimit)
                   for limit in ConstraintOptions(collision=True, blocked_ratio=0.0).limits)
    assert not any(isinstance(limit, BlockedTaskLimit)
                   for limit in ConstraintOptions(collision=False).limits)
    with pytest.raises(InvalidScenario, match="constraints.blocked_zone"):
        ConstraintOptions(collision=True, blocked_zone=1.5)
    with pytest.raises(InvalidScenario, match="constraints.blocked_ratio"):
        ConstraintOptions(collision=True, blocked_ratio=-1.0)


def test_options_travel_on_the_wire() -> None:
    from qpredund.wire import constraint_options_from_proto, constraints_to_proto

    options = ConstraintOptions(collision=True, blocked_ratio=0.5, blocked_zone=0.2)
    message = constraints_to_proto(options)
    assert message.blocked_ratio == 0.5 and message.blocked_zone == 0.2
    back = constraint_options_from_proto(message)
    assert back.blocked_ratio == 0.5 and back.blocked_zone == 0.2
    (limit,) = [lim for lim in back.limits if isinstance(lim, BlockedTaskLimit)]
    assert (limit.ratio, limit.zone) == (0.5, 0.2)


def test_the_targets_of_the_stuck_scenes_are_blocked_and_the_issue_case_is_not() -> None:
    for name, blocked in (("ur5_branch", True), ("ur5_forearm_branch", True),
                          ("ur5_branch_down", False)):
        scenario = load_scenario(CONFIGS / f"{name}.toml")
        found = best_clearance_at(scenario.robot, scenario.path.position(scenario.duration),
                                  scenario.obstacles, scenario.q0,
                                  link_radius=scenario.link_radius)
        assert found.q is not None
        assert np.linalg.norm(scenario.robot.ee_pose(found.q)[:3]
                              - scenario.path.position(scenario.duration)) < 1e-5
        assert (found.clearance < 0.02) is blocked, (name, found.clearance)


def _collision_run(name: str, solver=DEFAULT_SOLVER, **options):
    scenario = load_scenario(CONFIGS / f"{name}.toml")
    run, = [r for r in scene_runs(scenario) if r.constraints == "collision+limits"
            and r.solver is solver]
    if options:
        from dataclasses import replace
        run = replace(run, scenario=run.scenario.with_constraints(
            run.scenario.constraints.replace(**options)))
    (run, trace), = run_scene(run.scenario, [run])
    return scene_row(run, trace), trace


@pytest.mark.parametrize("solver", [DEFAULT_SOLVER, Solver.OSQP])
@pytest.mark.parametrize("name", ["ur5_branch", "ur5_forearm_branch"])
def test_a_blocked_target_stops_the_arm_at_the_safety_distance_without_chattering(name,
                                                                                  solver) -> None:
    """Also with OSQP (issue 28): its ADMM stalls at its iteration limit on most steps once
    stuck (a thin feasible set), and every one is finished on its active set."""
    row, trace = _collision_run(name, solver)
    assert done_when_misses(row) == []
    assert row["velocity_limit_reversals"] == 0 and row["max_qdot_jump"] < 1.0
    assert row["min_rigid_clearance_m"] >= 0.02 - 1e-4
    assert row["target_best_clearance_m"] < 0.02 and row["final_task_scale"] <= 0.01
    assert row["max_path_distance_m"] < 1e-3         # it stops on the path, not beside it


def test_without_the_limit_the_blocked_arm_chatters_and_sinks_inside_the_safety_distance() -> None:
    row, _ = _collision_run("ur5_branch", blocked_ratio=0.0)
    assert row["velocity_limit_reversals"] > 1000
    assert row["min_rigid_clearance_m"] < 0.015
    assert any("jumps between opposite velocity limits" in m for m in done_when_misses(row))


def test_holding_still_at_the_branch_is_answered_by_every_solver() -> None:
    """At the stuck posture of ur5_forearm_branch the damper demands 3e-8 m/s of separation and
    the blocked-task row binds: with ``Xd_n = 0`` (hold still) DAQP declared the step infeasible
    while that row was posed on ``qd`` (linearly dependent on the task and damper rows); posed
    as the bound on ``s`` it is (formulation.task_space_rows)."""
    from qpredund import Controller
    from qpredund.result import Solver, Status

    from step_helpers import constrained_problem

    row, trace = _collision_run("ur5_forearm_branch")
    scenario = load_scenario(CONFIGS / "ur5_forearm_branch.toml")
    options = scene_runs(scenario)[2].scenario.constraints
    q = trace.q[-1]
    problem = constrained_problem(scenario, q, np.zeros(3), options)
    labels = problem.inequality_labels
    bound = dict(zip(labels, problem.inequality_bound))
    assert np.isfinite(bound["blocked:forearm_link/branch"])
    for solver in Solver:
        result = Controller("qp", solver).solve(problem)
        assert result.status is Status.OK, (solver, result.message)
        assert np.all(np.isfinite(result.qdot))
        assert np.linalg.norm(scenario.robot.ee_jacobian(q) @ result.qdot) < 1e-6


def test_a_row_in_the_task_row_space_bounds_the_task_scale() -> None:
    """A row ``alpha^T J_n qd <= B`` is the bound ``s alpha^T Xd_n <= B`` (exactly, under the
    task equality): the controller's answer has ``s = B / alpha^T Xd_n`` and is the optimum of
    cost (3) at that scale (Eq. (21) for ``s Xd_n``, no bound binding), for every solver; the
    same row nudged by 1e-9 off the row space stays a row on ``qd``."""
    from dataclasses import replace

    from qpredund import Controller
    from qpredund.formulation import formulate, task_space_rows
    from qpredund.result import Solver, Status
    from qpredund.robots import panda_arm
    from qpredund.step import build_problem

    robot = panda_arm()
    q = np.array([0.1, -0.4, 0.2, -2.0, 0.1, 1.8, 0.6])
    ee_velocity = np.array([0.1, -0.05, 0.08])
    still = {point: [0.0, 0.0, 0.0] for point in ("panda_link3", "panda_link4", "panda_link5",
                                                   "panda_link7", "panda_leftfinger_tip",
                                                   "panda_rightfinger_tip")}
    plain = build_problem(robot, q, still, {}, ee_velocity)
    alpha = np.array([1.0, 0.5, -0.2])
    limit = 0.5 * float(alpha @ ee_velocity)                  # half the task along alpha
    row = alpha @ plain.ee_jacobian
    problem = replace(plain, inequality_matrix=row[None, :], inequality_bound=np.array([limit]),
                      inequality_labels=("task-row",))
    assert list(task_space_rows(formulate(problem))) == [0]
    nudged = replace(problem, inequality_matrix=(row + 1e-9 * np.eye(7)[0])[None, :])
    assert task_space_rows(formulate(nudged)) == {}
    at_half = Controller("closed-form").solve(replace(plain, ee_velocity=0.5 * ee_velocity))
    assert np.all(np.abs(at_half.qdot) < 0.9 * robot.qdot_max)   # no bound binds at s = 0.5
    for solver in Solver:
        result = Controller("qp", solver).solve(problem)
        assert result.status is Status.SCALED and result.task_scale == pytest.approx(0.5, abs=1e-7)
        np.testing.assert_allclose(result.qdot, at_half.qdot, atol=1e-6)
    # posed on qd (nudged off the row space) the scale is the same, but qd moved by 6e-3 rad/s
    # (measured): the task-scale penalty buys the 1e-9 * qd_0 the nudge offers with cost (3)
    near = Controller("qp", Solver.DAQP).solve(nudged)
    assert near.task_scale == pytest.approx(0.5, abs=1e-6)


def test_task_space_rows_need_a_task_of_full_row_rank() -> None:
    """More task rows than joints (a fuzzed 1-DoF request with a 2-D task) or a rank-deficient
    ``J_n``: no row is taken for a task row (Q of the QR spans more than the row space)."""
    from qpredund import Controller, Problem, Term
    from qpredund.formulation import formulate, task_space_rows

    wide = Problem([Term([[1.0]], [0.0])], [[1.0], [0.0]], [0.5, 0.0],
                   inequality_matrix=[[1.0]], inequality_bound=[0.2])
    assert task_space_rows(formulate(wide)) == {}
    answer = Controller("qp").solve(wide)                  # qd <= 0.2 of the task's 0.5
    assert answer.task_scale == pytest.approx(0.4, abs=1e-7)
    np.testing.assert_allclose(answer.qdot, [0.2], atol=1e-7)
    deficient = Problem([Term(np.eye(3), np.zeros(3))], [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
                        [0.1, 0.2], inequality_matrix=[[0.0, 1.0, 0.0]], inequality_bound=[0.1])
    assert task_space_rows(formulate(deficient)) == {}
