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
from qpredund.constraints import ConstraintOptions
from qpredund.geometry import Capsule
from qpredund.limits import BlockedTaskLimit, ClearanceParameters
from qpredund.limits.blocked_task import blocked_direction
from qpredund.reachability import best_clearance_at
from qpredund.result import DEFAULT_SOLVER
from qpredund.scenario import load_scenario
from qpredund.scenes import done_when_misses, run_scene, scene_row, scene_runs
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


def _collision_run(name: str, **options):
    scenario = load_scenario(CONFIGS / f"{name}.toml")
    run, = [r for r in scene_runs(scenario) if r.constraints == "collision+limits"
            and r.solver is DEFAULT_SOLVER]
    if options:
        from dataclasses import replace
        run = replace(run, scenario=run.scenario.with_constraints(
            run.scenario.constraints.replace(**options)))
    (run, trace), = run_scene(run.scenario, [run])
    return scene_row(run, trace), trace


@pytest.mark.parametrize("name", ["ur5_branch", "ur5_forearm_branch"])
def test_a_blocked_target_stops_the_arm_at_the_safety_distance_without_chattering(name) -> None:
    row, trace = _collision_run(name)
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
