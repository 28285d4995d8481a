"""Constraint scenes: the constraints hold at every answered step; the harvest design; the figures.

The harvest scene's design facts are kinematic (no controller); the run checks are the issue's:
whenever the QP is feasible, no rigid contact, no impact above the limit, no limit violated.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import least_squares

from qpredund import InvalidScenario, Method, Solver, Status
from qpredund.experiments.scenes import CONSTRAINED_SOLVERS
from qpredund.result import DEFAULT_SOLVER
from qpredund.geometry import clearances, point_proximity
from qpredund.limits import ConstraintOptions
from qpredund.result import DEFAULT_SOLVER
from qpredund.scenario import load_scenario, parse_scenario
from qpredund.experiments.scenes import (constraint_violations, default_constraints,
                             format_scene_rows, run_scene, scene_row, scene_runs)
from qpredund.simulation import TRACKING_TOLERANCE

HARVEST = "harvest_panda"


@pytest.fixture(scope="module")
def harvest():
    return load_scenario(HARVEST)


#: The harvest scene is cut to this (s) for the runs only checked for their rows and figures.
SHORT = 1.6


@pytest.fixture(scope="module")
def harvest_results(harvest):
    """The QP runs over the whole scene (DAQP: limits, constrained; ProxSuite, OSQP: constrained)."""
    runs = [r for r in scene_runs(harvest) if r.method is Method.QP]
    return run_scene(harvest, runs, progress=False)


@pytest.fixture(scope="module")
def short_results(harvest):
    """All four runs over the first SHORT seconds (for the rows and the figures)."""
    return run_scene(replace(harvest, duration=SHORT), progress=False)


@pytest.fixture(scope="module")
def paper_7d_results():
    """The built-in paper scenario at Fig. 7d's magnitude (label d) with the default constraints."""
    base = load_scenario("paper")
    (variant,) = [s for label, _, s in base.sweep() if label == "d"]
    return run_scene(variant.with_constraints(default_constraints(variant)), progress=False)


@pytest.fixture(scope="module")
def bad_reference_results():
    """paper_fig7d: Fig. 7d's magnitude, the reference pointing at the branch."""
    return run_scene(load_scenario("paper_fig7d"), progress=False)


def by_name(results, name, solver=DEFAULT_SOLVER):
    (trace,) = [t for run, t in results if run.name == name
                and (run.solver is solver or run.method is Method.CLOSED_FORM)]
    return trace


# -- the [constraints] table -------------------------------------------------------------------

def test_constraints_table_is_parsed_and_takes_dt_and_link_radius(harvest):
    options = harvest.constraints
    assert isinstance(options, ConstraintOptions)
    assert options.dt == harvest.dt and options.link_radius == harvest.link_radius == 0.05
    assert options.influence_distance == 0.12 and options.damper_gain == 0.3
    np.testing.assert_array_equal(options.qddot_max, [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
    assert load_scenario("paper").constraints is None           # opt-in


@pytest.mark.parametrize("table, message", [
    ({"colision": True}, "constraints.colision: unknown key"),
    ({"damper_gain": -1.0}, "constraints.damper_gain"),
    ({"collision": "yes"}, "constraints.collision"),
    ({"qddot_max": [1.0, 2.0]}, "constraints.qddot_max: has 2 values"),
    ({"safety_distance": 0.3}, "constraints.safety_distance"),
])
def test_constraints_table_is_validated(table, message):
    import tomllib
    from qpredund.scenario import builtin_path

    data = tomllib.loads(builtin_path("paper").read_text())
    data["constraints"] = table
    with pytest.raises(InvalidScenario, match=message):
        parse_scenario(data)


def test_runs_of_a_scene(harvest):
    runs = scene_runs(harvest)
    assert [(r.name, r.method, r.solver) for r in runs] == [
        ("closed-form", Method.CLOSED_FORM, None), ("qp+limits", Method.QP, Solver.DAQP),
        ("qp+collision", Method.QP, Solver.DAQP), ("qp+collision", Method.QP, Solver.PROXSUITE),
        ("qp+collision", Method.QP, Solver.OSQP)]
    assert runs[0].scenario.constraints is None
    assert not runs[1].scenario.constraints.collision and runs[1].scenario.constraints.position_limits
    assert runs[2].scenario.constraints.collision


# -- the harvest scene's design (kinematics only) --------------------------------------------------

def test_harvest_design_start_and_path(harvest):
    robot, obstacles = harvest.robot, harvest.obstacles
    start = clearances(robot, harvest.q0, obstacles, harvest.link_radius)
    assert min(c.distance for c in start) >= 0.09
    np.testing.assert_allclose(robot.ee_pose(harvest.q0), harvest.path(0.0)[0], atol=1e-6)
    samples = np.array([harvest.path(t)[0] for t in np.linspace(0.0, harvest.duration, 400)])
    rigid = [o for o in obstacles if not o.flexible]
    for obstacle in rigid:              # the gripper (a ball of link_radius) never needs to touch
        gap = min(point_proximity(p, obstacle).distance for p in samples) - harvest.link_radius
        assert gap >= 0.10, obstacle.id
    leaf = next(o for o in obstacles if o.id == "leaf_front")
    assert min(point_proximity(p, leaf).distance for p in samples) - harvest.link_radius < -0.05
    assert leaf.max_impact_speed < 1.875 * 0.20 / 4.0              # the path's peak speed there


def _ik(robot, target, seed):
    solution = least_squares(
        lambda q: np.concatenate([robot.ee_pose(q) - target, 1e-3 * (q - seed)]), seed,
        bounds=(robot.q_min, robot.q_max))
    return solution.x


def test_harvest_design_postures_at_the_fruit(harvest):
    robot, fruit = harvest.robot, harvest.path(harvest.duration)[0]
    rigid = [o for o in harvest.obstacles if not o.flexible]
    free = _ik(robot, fruit, np.array([0.857, 1.012, -0.767, -0.978, -0.741, 1.041, 2.203]))
    assert np.linalg.norm(robot.ee_pose(free) - fruit) < 1e-5
    assert min(c.distance for c in clearances(robot, free, rigid, harvest.link_radius)) > 0.03
    natural = _ik(robot, fruit, np.array(harvest.q0))               # the posture nearest the start
    assert np.linalg.norm(robot.ee_pose(natural) - fruit) < 1e-5
    hit = min(clearances(robot, natural, rigid, harvest.link_radius), key=lambda c: c.distance)
    assert hit.distance < 0.0 and hit.obstacle.id == "branch_high"


# -- the constraints hold at every answered step ---------------------------------------------------

def test_harvest_constraints_hold_at_every_step(harvest_results):
    (run, trace), = [(r, t) for r, t in harvest_results
                     if r.name == "qp+collision" and r.solver is DEFAULT_SOLVER]
    assert constraint_violations(trace, run.scenario) == []
    assert any(s in (Status.OK, Status.SCALED) for s in trace.status)
    assert len(trace.active_constraints) == trace.qdot.shape[0]
    assert trace.impact_speed.shape == (trace.qdot.shape[0], len(run.scenario.obstacles))
    kinds = trace.constraint_steps()
    # the impact rows bind; the damper rows no longer do since the path's clock slows with the
    # task scale (issue 11): the hand stays on its path, 93 mm from the branches (42 mm when it
    # lagged behind on wall-clock time). test_bad_reference_* exercises the dampers.
    assert kinds.get("impact", 0) > 0
    assert trace.min_clearance(rigid_only=True) > run.scenario.constraints.safety_distance
    impact = trace.max_impact_speed()
    assert impact is not None and impact <= 0.05 + 1e-6                # leaf_front was touched


@pytest.mark.parametrize("solver", [Solver.PROXSUITE, Solver.OSQP])
def test_harvest_constraints_hold_with_the_other_solvers(harvest_results, solver):
    """The same check with ProxSuite and OSQP over the whole scene."""
    (run, trace), = [(r, t) for r, t in harvest_results
                     if r.name == "qp+collision" and r.solver is solver]
    assert constraint_violations(trace, run.scenario) == []
    assert trace.constraint_steps().get("impact", 0) > 0


def test_harvest_limits_hold_without_collision_rows(harvest_results):
    (run, trace), = [(r, t) for r, t in harvest_results if r.name == "qp+limits"]
    assert not run.scenario.constraints.collision
    assert constraint_violations(trace, run.scenario) == []     # its limits, not the obstacles
    assert trace.max_impact_speed() > 0.05                      # leaf_front is struck faster


def test_harvest_the_constrained_arm_stops_at_the_fruit(harvest_results):
    trace = by_name(harvest_results, "qp+collision")
    assert trace.ee_error[-1] <= TRACKING_TOLERANCE
    assert not [c for c in trace.contacts if c.kind == "rigid"]


def test_harvest_the_slowed_arm_stays_on_its_path_and_arrives_later(harvest_results):
    """Issue 11 item 4: scaled steps slow the path's clock, so the hand stays on the path (<= 5 mm,
    1.1 mm measured) instead of lagging it (58 mm on wall-clock time), and arrives later."""
    trace = by_name(harvest_results, "qp+collision")
    assert any(s is Status.SCALED for s in trace.status)
    assert trace.path_done and trace.duration > trace.nominal_duration + 0.5
    assert trace.max_path_distance <= 5e-3
    assert trace.max_ee_error <= 5e-3                      # against the clock's target
    assert trace.max_time_lag_error > 0.02                 # behind the wall-clock target, by design


def test_paper_7d_does_not_collide_so_no_row_binds(paper_7d_results):
    """NON-REPRODUCTION: in the built-in paper scene Eq. (21) at Fig. 7d's magnitude does not collide
    (as tests/test_paper_claims.py records); the constrained QP holds, tracks, and never needs a row."""
    eq21 = by_name(paper_7d_results, "closed-form")
    assert not eq21.contacts and eq21.min_clearance() > 0.4
    for solver in CONSTRAINED_SOLVERS:
        (run, trace), = [(r, t) for r, t in paper_7d_results
                         if r.name == "qp+collision" and r.solver is solver]
        assert constraint_violations(trace, run.scenario) == []
        assert trace.max_ee_error <= TRACKING_TOLERANCE
        assert trace.constraint_steps() == {}


def test_bad_reference_eq21_collides_the_constrained_qp_does_not(bad_reference_results):
    eq21 = by_name(bad_reference_results, "closed-form")
    assert [c for c in eq21.contacts if c.kind == "rigid"]
    # Eq. (21) follows the path, but misses the 1 mm threshold by a little (1.06 mm measured)
    assert TRACKING_TOLERANCE < eq21.max_ee_error < 2 * TRACKING_TOLERANCE
    limits = by_name(bad_reference_results, "qp+limits")
    assert [c for c in limits.contacts if c.kind == "rigid"]        # velocity limits do not help
    for solver in CONSTRAINED_SOLVERS:
        (run, trace), = [(r, t) for r, t in bad_reference_results
                         if r.name == "qp+collision" and r.solver is solver]
        assert constraint_violations(trace, run.scenario) == []
        assert not trace.contacts
        assert trace.min_clearance() >= run.scenario.constraints.safety_distance - 1e-3
        assert trace.max_ee_error <= TRACKING_TOLERANCE
        assert all(s is Status.OK for s in trace.status)
        assert trace.constraint_steps().get("damper", 0) > 0


def _chattering_joints(trace) -> list[tuple[int, int]]:
    """``(step, joint)`` where a joint went from one velocity limit to the opposite one."""
    limit = trace.qdot_limit
    at_upper = trace.qdot >= limit * (1.0 - 1e-6)
    at_lower = trace.qdot <= -limit * (1.0 - 1e-6)
    flips = (at_upper[:-1] & at_lower[1:]) | (at_lower[:-1] & at_upper[1:])
    return [(int(k), int(j)) for k, j in np.argwhere(flips)]


def _assert_every_step_answered_safely(run, trace) -> None:
    """The issue's "done when" for one QP run of a scene."""
    name = f"{run.scenario.name} {run.name} {run.solver.value}"
    unanswered = [k for k, s in enumerate(trace.status) if s not in (Status.OK, Status.SCALED)]
    assert unanswered == [], f"{name}: steps without a QP answer {unanswered[:5]}"
    assert constraint_violations(trace, run.scenario) == [], name   # incl. accel. within sigma
    if run.scenario.constraints.collision:
        assert not [c for c in trace.contacts if c.kind == "rigid"], name
        impact = trace.max_impact_speed()
        limits = [o.max_impact_speed for o in run.scenario.obstacles if o.flexible]
        assert impact is None or impact <= max(limits) + 1e-6, name
    assert _chattering_joints(trace) == [], name


def test_every_step_of_every_scene_is_answered_by_the_qp(harvest_results, paper_7d_results,
                                                          bad_reference_results):
    """No unanswered steps, no stop outside the QP, no rigid contact, no impact above its limit,
    accelerations within the reported relaxation, no joint jumping between opposite limits."""
    checked = 0
    for results in (harvest_results, paper_7d_results, bad_reference_results):
        for run, trace in results:
            if run.method is Method.QP:
                _assert_every_step_answered_safely(run, trace)
                checked += 1
    assert checked == 3 * (1 + len(CONSTRAINED_SOLVERS))
    (run, trace), = [(r, t) for r, t in harvest_results
                     if r.name == "qp+collision" and r.solver is DEFAULT_SOLVER]
    assert any(s is Status.SCALED for s in trace.status)       # the constraints did bind
    relaxed = trace.acceleration_relaxation
    # Relaxed only where even rest was infeasible within the acceleration limits: a few steps.
    assert (relaxed > 0).sum() <= 10


# -- compare rows, the table, the CLI, the figures -------------------------------------------------

def test_scene_rows_and_table(short_results):
    rows = [scene_row(run, trace) for run, trace in short_results]
    for row in rows:
        for key in ("method", "solver", "collided", "min_clearance_m", "max_ee_error_m",
                    "max_abs_qdot", "mean_step_us", "run", "constraints", "rigid_contacts",
                    "min_rigid_clearance_m", "max_impact_speed_mps", "final_ee_error_m",
                    "max_position_excess_rad", "mean_solve_us", "constraint_violations",
                    "max_time_lag_error_m", "max_path_distance_m", "duration_s",
                    "nominal_duration_s", "path_done", "max_qdot_jump"):
            assert key in row, key
    json.dumps(rows, allow_nan=False)
    table = format_scene_rows(rows)
    assert "qp+collision" in table and "closed-form" in table and "qp+limits" in table
    assert "lag mm" in table and "off path mm" in table and "max jump" in table
    assert rows[2]["constraint_violations"] == 0 and rows[0]["constraint_violations"] is None


@pytest.mark.parametrize("args", [["--scenario", "paper", "--variant", "d", "--constraints"]])
def test_compare_cli_on_a_constraint_scene(args):
    completed = subprocess.run([sys.executable, "-m", "qpredund", "compare", *args, "--json"],
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    rows = json.loads(completed.stdout)
    assert [(r["run"], r["solver"]) for r in rows] == [
        ("closed-form", ""), ("qp+limits", "SOLVER_DAQP"), ("qp+collision", "SOLVER_DAQP"),
        ("qp+collision", "SOLVER_PROXSUITE"), ("qp+collision", "SOLVER_OSQP")]
    assert [r["run_alias"] for r in rows] == ["eq21", "qp-limits"] + ["qp-constrained"] * 3
    table = subprocess.run([sys.executable, "-m", "qpredund", "compare", *args],
                           capture_output=True, text=True, timeout=120)
    assert table.returncode == 0 and "qp+collision" in table.stdout


def test_scene_figures(short_results, harvest, tmp_path):
    from qpredund.experiments.scene_figures import margins_figure, sweep_figure

    for path in (sweep_figure(short_results, harvest, tmp_path / "scene_sweep.png"),
                 margins_figure(short_results, harvest, tmp_path / "scene_margins.png")):
        assert path.stat().st_size > 10_000
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
