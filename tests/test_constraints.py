"""Hard constraints in the QP: each constraint alone where it must bind, all rows hold, no crash."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qpredund import Controller, InvalidProblem, InvalidScenario, Problem, Status
from qpredund.examples import PAPER_THETA0
from qpredund.geometry import Capsule, Circle, Sphere, clearances
from qpredund.limits import ConstraintOptions, InequalityRows, VelocityLimit
from qpredund.limits.acceleration import acceleration_velocity_interval
from qpredund.limits.given import GivenRows
from qpredund.limits.position import position_velocity_interval
from qpredund.robots import PlanarArm, panda_arm
from qpredund.step import build_problem, build_step, reference_terms, step_spec
from qpredund.terms import GivenReferences

#: Every solver, each held to the random-problem tests (issue 28).
SOLVERS = ("osqp", "proxsuite", "daqp")
FAST = settings(max_examples=30, deadline=None)
ROW_TOLERANCE = 1e-6
Q0 = np.array(PAPER_THETA0)          # joints at (-1, 0), (-1, 1), ee at (-1, 2)
Q1 = Q0 + [0.0, 0.0, 1.0]            # away from theta0's singularity (links 2-3 aligned)
ONLY_COLLISION = ConstraintOptions(position_limits=False)


@pytest.fixture(scope="module")
def arm() -> PlanarArm:
    return PlanarArm([1.0, 1.0, 1.0])


def elbow_problem(arm: PlanarArm, push: tuple[float, float] = (1.0, 0.0), obstacles=(),
                  options: ConstraintOptions | None = None) -> Problem:
    """The elbow (end of link 2, at (-1, 1)) pulled along ``push`` (m/s), the ee held still;
    with the rows of ``options`` for ``obstacles``."""
    return build_problem(arm, Q0, {"link2": push}, {"link2": 1.0}, [0.0, 0.0],
                         obstacles=obstacles, constraints=options)


def elbow_rows(arm: PlanarArm, q, obstacles, options: ConstraintOptions) -> InequalityRows:
    """The rows of ``options`` (what ``constraint_rows`` gave) for the elbow's step at ``q``."""
    spec = step_spec(arm, terms=reference_terms(references={"link2": (1.0, 0.0)}),
                     constraints=options, obstacles=obstacles)
    return spec.at(q, [0.0, 0.0], qdot_previous=options.qdot_previous).limit_rows[2]


def approach_speed(arm, q, obstacle, segment: str, qdot) -> tuple[float, float]:
    """``(d, -n^T J_p qd)``: the clearance (m) and approach speed (m/s) of one segment."""
    (found,) = [c for c in clearances(arm, q, [obstacle]) if c.segment == segment]
    jacobian = arm.segment_point_jacobian(q, segment, found.proximity.point_on_link)
    return found.distance, float(-(found.proximity.normal @ jacobian) @ qdot)


def assert_rows_hold(problem: Problem, qdot, relaxation: float = 0.0, scale: float = 1.0) -> None:
    """Every row within tolerance; acceleration rows widened by the reported ``relaxation``; a row
    that rest violates (``h < 0``, no relaxation: a damper below ``d_s``) at ``scale * h``, the
    task scale of the answer (formulation.demanding_rows)."""
    finite = np.isfinite(problem.inequality_bound)
    bound = problem.inequality_bound
    widening = (np.zeros_like(bound) if problem.inequality_relaxation is None
                else problem.inequality_relaxation)
    demanding = finite & (bound < 0.0) & (widening <= 0.0)
    bound = bound.copy()
    bound[demanding] *= scale
    if relaxation:
        bound = bound + relaxation * problem.inequality_relaxation
    excess = problem.inequality_matrix[finite] @ qdot - bound[finite]
    assert (excess <= ROW_TOLERANCE * np.maximum(1.0, np.abs(problem.inequality_bound[finite]))).all()
    assert (qdot >= problem.lower_bounds() - 1e-9).all() and (qdot <= problem.upper_bounds() + 1e-9).all()


# -- options ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value", [
    ("influence_distance", 0.0), ("influence_distance", float("nan")), ("safety_distance", -0.1),
    ("safety_distance", 0.2), ("damper_gain", 0.0), ("damper_gain", 20.0), ("dt", -1.0),
    ("position_gain", 1.5), ("position_gain", 0.0), ("recovery_fraction", 2.0),
    ("link_radius", -0.01), ("qddot_max", 0.0), ("qddot_max", [1.0, float("nan")]),
    ("qdot_previous", [float("inf")]), ("collision", 1), ("position_limits", "yes")])
def test_invalid_options_name_the_field(field, value) -> None:
    with pytest.raises(InvalidScenario, match=f"constraints.{field}"):
        ConstraintOptions(**{field: value})


def test_wrong_sizes_and_mismatches_raise(arm) -> None:
    with pytest.raises(InvalidScenario, match="constraints.qddot_max"):
        elbow_problem(arm, options=ConstraintOptions(qddot_max=[1.0, 2.0]))
    with pytest.raises(InvalidScenario, match="obstacles"):
        elbow_problem(arm, obstacles=[Sphere([0, 0, 0], 0.1, id="s")],
                      options=ConstraintOptions())
    with pytest.raises(InvalidProblem, match="qdot_min: has 3 values, expected 2"):
        build_problem(PlanarArm([1.0, 1.0]), Q0[:2], {}, {}, [0.0, 0.0],
                      qdot_min=np.full(3, -1.0), constraints=ConstraintOptions())
    with pytest.raises(InvalidProblem, match="q"):
        build_problem(arm, [0.0, float("nan"), 0.0], {"link2": (1.0, 0.0)}, {}, [0.0, 0.0],
                      constraints=ConstraintOptions())


def test_given_terms_and_rows_of_another_robot_raise(arm) -> None:
    """Rows and terms given as they are (a 3-DoF problem's) on a 2-DoF arm: refused where the
    step is built, as a malformed term is (build_step's contract), not left to the solver."""
    problem = elbow_problem(arm)
    two = PlanarArm([1.0, 1.0])
    with pytest.raises(InvalidProblem):
        build_step(two, Q0[:2], [0.0, 0.0], terms=(GivenReferences(problem.terms),))
    with pytest.raises(InvalidProblem):
        build_step(two, Q0[:2], [0.0, 0.0],
                   limits=(VelocityLimit(), GivenRows(np.ones((1, 3)), np.ones(1))))


def test_row_count_and_labels_do_not_depend_on_q(arm) -> None:
    obstacles = [Circle([-0.85, 1.0], 0.05, id="branch"),
                 Circle([5.0, 5.0], 0.1, id="leaf", flexible=True, max_impact_speed=0.1)]
    options = ConstraintOptions(qddot_max=5.0)
    near = elbow_rows(arm, Q0, obstacles, options)
    far = elbow_rows(arm, Q0 + 0.3, obstacles, options)
    # dampers, blocked-task rows (one per rigid pair each), impact rows, position, acceleration
    assert near.labels == far.labels and near.count == 3 * 3 + 2 * 3 + 2 * 3
    assert near.labels[:7] == ("damper:link1/branch", "damper:link2/branch",
                               "damper:link3/branch", "blocked:link1/branch",
                               "blocked:link2/branch", "blocked:link3/branch", "impact:link1/leaf")
    assert "position:joint2/upper" in near.labels and "acceleration:joint3/lower" in near.labels
    assert np.isinf(far.bound[:6]).all()               # nothing within d_i at Q0 + 0.3


def test_existing_rows_are_kept_first(arm) -> None:
    """Given rows (a request's own ``inequality_matrix``) after the velocity box, before the
    rows of the options; an unlabelled given row is ``row<i>``."""
    step = build_step(arm, Q0, [0.0, 0.0],
                      terms=reference_terms(references={"link2": (1.0, 0.0)}),
                      limits=(VelocityLimit(), GivenRows(np.array([[1.0, 0.0, 0.0]]),
                                                         np.array([0.3])),
                              *ONLY_COLLISION.limits),
                      obstacles=[Circle([-0.85, 1.0], 0.05, id="b")])
    constrained = Problem.from_step(step)
    assert constrained.inequality_labels[0] == "row0"
    assert constrained.inequality_bound[0] == 0.3 and constrained.inequality_count == 1 + 3 + 3
    np.testing.assert_array_equal(constrained.inequality_matrix[0], [1.0, 0.0, 0.0])
    assert constrained.inequality_labels[1:] == elbow_rows(
        arm, Q0, [Circle([-0.85, 1.0], 0.05, id="b")], ONLY_COLLISION).labels


# -- the velocity damper (rigid obstacles) --------------------------------------------------------

@pytest.mark.parametrize("solver", SOLVERS)
def test_damper_binds_on_the_approach(arm, solver) -> None:
    branch = Circle([-0.85, 1.0], 0.05, id="branch")     # 0.10 m right of the elbow
    problem = elbow_problem(arm)
    free = Controller(solver=solver).solve(problem)
    d, free_speed = approach_speed(arm, Q0, branch, "link2", free.qdot)
    options = ONLY_COLLISION
    allowed = options.damper_gain * (d - options.safety_distance) / (
        options.influence_distance - options.safety_distance)
    assert free_speed > allowed + 0.1                    # unconstrained, it would approach faster
    constrained = elbow_problem(arm, obstacles=[branch], options=options)
    result = Controller(solver=solver).solve(constrained)
    assert result.status is Status.OK
    _, speed = approach_speed(arm, Q0, branch, "link2", result.qdot)
    assert speed == pytest.approx(allowed, abs=1e-6)     # the answer sits on the row
    assert "damper:link2/branch" in result.active_constraints
    assert_rows_hold(constrained, result.qdot)


def test_damper_never_slows_moving_away(arm) -> None:
    branch = Circle([-0.85, 1.0], 0.05, id="branch")
    problem = elbow_problem(arm, push=(-1.0, 0.0))       # pulled away from the branch
    free = Controller().solve(problem)
    result = Controller().solve(elbow_problem(arm, push=(-1.0, 0.0), obstacles=[branch],
                                              options=ONLY_COLLISION))
    np.testing.assert_allclose(result.qdot, free.qdot, atol=1e-7)
    assert result.active_constraints == ()


def test_damper_demands_separation_inside_the_safety_distance(arm) -> None:
    branch = Circle([-0.94, 1.0], 0.05, id="branch")     # d = 0.01 m < d_s = 0.02 m
    result = Controller().solve(elbow_problem(arm, push=(0.0, 0.0), obstacles=[branch],
                                              options=ONLY_COLLISION))
    d, speed = approach_speed(arm, Q0, branch, "link2", result.qdot)
    assert d < ONLY_COLLISION.safety_distance and speed < 0.0       # moving away
    assert result.status is Status.OK


def test_damper_on_the_panda() -> None:
    robot = panda_arm()
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    segments = {name: (a, b) for name, a, b in robot.segments(q)}
    a, b = segments["panda_link4"]
    middle = 0.5 * (a + b)
    centre = middle + np.array([0.0, 0.0, 0.09])         # above the forearm, 0.04 m clear
    branch = Capsule(centre - [0, 0.3, 0], centre + [0, 0.3, 0], 0.05, id="branch")
    options = ConstraintOptions(position_limits=False)
    constrained = build_problem(robot, q, {"panda_link5": [0.0, 0.0, 1.0]}, {}, [0.0, 0.0, 0.0],
                                obstacles=[branch], constraints=options)
    result = Controller().solve(constrained)
    assert result.ok
    assert any(label.startswith("damper:") and label.endswith("/branch")
               for label in result.active_constraints)
    assert_rows_hold(constrained, result.qdot)
    for found in clearances(robot, q, [branch]):
        if found.distance < options.influence_distance:
            jacobian = robot.segment_point_jacobian(q, found.segment, found.proximity.point_on_link)
            rate = float(found.proximity.normal @ jacobian @ result.qdot)
            assert rate >= -options.damper_gain * (found.distance - options.safety_distance) / (
                options.influence_distance - options.safety_distance) - 1e-6


# -- the impact-speed limit (flexible obstacles) ---------------------------------------------------

@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("gap", [0.10, 0.01, -0.02])   # m: outside d_s, inside d_s, in contact
def test_impact_speed_binds_and_contact_is_allowed(arm, solver, gap) -> None:
    leaf = Circle([-1.0 + gap + 0.05, 1.0], 0.05, id="leaf", flexible=True, max_impact_speed=0.05)
    problem = elbow_problem(arm, obstacles=[leaf], options=ONLY_COLLISION)
    result = Controller(solver=solver).solve(problem)
    assert result.status is Status.OK
    d, speed = approach_speed(arm, Q0, leaf, "link2", result.qdot)
    assert d == pytest.approx(gap)
    # The row is ramped in with the clearance and is exactly the limit within d_c = 2 v dt.
    options = ONLY_COLLISION
    ramp_end = 2 * 0.05 * options.dt
    ramp = options.damper_gain * max(gap - ramp_end, 0.0) / (options.influence_distance - ramp_end)
    assert speed == pytest.approx(0.05 + ramp, abs=1e-6)  # approaching, at the limit
    assert "impact:link2/leaf" in result.active_constraints
    assert not any(label.startswith("damper:") for label in result.active_constraints)


# -- position limits -------------------------------------------------------------------------------

def joint1_problem(arm: PlanarArm, q, options: ConstraintOptions | None = None) -> Problem:
    """Link 1's end pulled down hard (+qd_1), the ee held still; with the rows of ``options``."""
    return build_problem(arm, q, {"link1": [0.0, -1.0], "link2": [0.0, 0.0]}, {}, [0.0, 0.0],
                         constraints=options)


@pytest.mark.parametrize("solver", SOLVERS)
def test_position_limit_binds(solver) -> None:
    arm = PlanarArm([1.0, 1.0, 1.0], q_max=[np.pi + 0.002, 2 * np.pi, 2 * np.pi])
    problem = joint1_problem(arm, Q1)
    free = Controller(solver=solver).solve(problem)
    options = ConstraintOptions(collision=False, dt=0.01, position_gain=0.5)
    allowed = 0.5 * 0.002 / 0.01                          # g (q_max - q) / dt = 0.1 rad/s
    assert free.qdot[0] > allowed + 0.1
    result = Controller(solver=solver).solve(joint1_problem(arm, Q1, options))
    assert result.status is Status.OK
    assert result.qdot[0] == pytest.approx(allowed, abs=1e-7)
    assert "position:joint1/upper" in result.active_constraints


def test_start_outside_the_limits_is_feasible_and_moves_back() -> None:
    q_max = np.array([np.pi - 0.05, 2 * np.pi, 2 * np.pi])  # joint 1 starts 0.05 rad beyond
    arm = PlanarArm([1.0, 1.0, 1.0], q_max=q_max)
    options = ConstraintOptions(collision=False, dt=0.01)
    controller = Controller()
    q = Q1.copy()
    for step in range(40):
        problem = joint1_problem(arm, q, options)
        result = controller.solve(problem)
        assert result.status is Status.OK, (step, result.message)
        if q[0] > q_max[0]:
            # the recovery speed: min(g excess / dt, rho |qdot_min|), here capped at 0.5 rad/s
            expected = min(0.5 * (q[0] - q_max[0]) / 0.01, 0.5 * 1.0)
            assert result.qdot[0] <= -expected + 1e-7
            assert "position:joint1/upper" in result.active_constraints
        q = q + result.qdot * options.dt
    assert q[0] <= q_max[0] + 1e-9                      # back inside, and stays inside


# -- acceleration limits ---------------------------------------------------------------------------

def test_acceleration_limit_binds(arm) -> None:
    previous = np.array([0.0, 0.01, -0.01])
    options = ConstraintOptions(collision=False, qddot_max=2.0, qdot_previous=previous, dt=0.01)
    problem = elbow_problem(arm, options=options)
    result = Controller().solve(problem)
    assert result.status is Status.OK
    assert (np.abs(result.qdot - previous) <= 2.0 * 0.01 + 1e-7).all()
    assert any(label.startswith("acceleration:") for label in result.active_constraints)
    assert_rows_hold(problem, result.qdot)


def test_acceleration_yields_to_the_position_limit() -> None:
    arm = PlanarArm([1.0, 1.0, 1.0], q_max=[np.pi + 0.002, 2 * np.pi, 2 * np.pi])
    options = ConstraintOptions(collision=False, qddot_max=[5.0, np.inf, np.inf], dt=0.01,
                                qdot_previous=[0.9, 0.0, 0.0])   # joint 1: 0.85 .. 0.95 rad/s
    problem = joint1_problem(arm, Q1, options)
    result = Controller().solve(problem)
    assert result.ok
    assert result.qdot[0] == pytest.approx(0.1, abs=1e-6)       # the position limit wins
    assert {"position:joint1/upper", "acceleration:joint1/lower"} <= set(result.active_constraints)


@FAST
@given(st.data())
def test_joint_intervals_are_never_empty(data) -> None:
    dof = 4
    draw = lambda lo, hi: np.array(data.draw(st.lists(  # noqa: E731
        st.floats(lo, hi), min_size=dof, max_size=dof)))
    q_min = draw(-3.0, 0.0)
    q_max = q_min + draw(0.01, 3.0)
    q = draw(-4.0, 4.0)
    v_lo = draw(-2.0, 0.5)
    v_hi = v_lo + draw(0.0, 3.0)
    rho = data.draw(st.floats(0.0, 1.0))
    lo, hi = position_velocity_interval(q, q_min, q_max, v_lo, v_hi, dt=0.01,
                                        gain=data.draw(st.floats(0.01, 1.0)), recovery_fraction=rho)
    assert (lo <= hi).all() and (lo >= v_lo).all() and (hi <= v_hi).all()
    inside = (q >= q_min) & (q <= q_max) & (v_lo <= 0.0) & (v_hi >= 0.0)
    assert ((lo[inside] <= 0.0) & (hi[inside] >= 0.0)).all()            # rest is allowed
    back = (q > q_max) & (v_lo < -1e-6) & (rho > 1e-6)
    assert (hi[back] < 0.0).all()                                        # must move back
    previous = draw(-3.0, 3.0)
    step = draw(0.0, 2.0)
    acc_lo, acc_hi = acceleration_velocity_interval(previous, step / 0.01, 0.01, lo, hi)
    assert (acc_lo <= acc_hi).all() and (acc_lo >= lo).all() and (acc_hi <= hi).all()
    overlap = (previous - step <= hi) & (previous + step >= lo)
    np.testing.assert_allclose(acc_lo[overlap], np.maximum(previous - step, lo)[overlap],
                               atol=1e-12)
    np.testing.assert_allclose(acc_hi[overlap], np.minimum(previous + step, hi)[overlap],
                               atol=1e-12)


# -- every row holds; infeasible combinations scale or report --------------------------------------

@FAST
@given(st.data())
def test_every_row_holds_whenever_there_is_an_answer(data) -> None:
    arm = PlanarArm([1.0, 1.0, 1.0], q_min=-3.5, q_max=3.5)
    floats = lambda lo, hi: data.draw(st.floats(lo, hi))  # noqa: E731
    q = Q0 + np.array([floats(-0.6, 0.6) for _ in range(3)])
    joints = np.vstack([[0.0, 0.0], *[p for name, _a, p in arm.segments(q)]])
    obstacles = []
    for index in range(data.draw(st.integers(1, 3))):
        anchor = joints[data.draw(st.integers(1, 3))]
        centre = anchor + np.array([floats(-0.3, 0.3), floats(-0.3, 0.3)])
        flexible = data.draw(st.booleans())
        obstacles.append(Circle(centre, floats(0.02, 0.1), id=f"o{index}", flexible=flexible,
                                max_impact_speed=floats(0.0, 0.3) if flexible else 0.0))
    options = ConstraintOptions(qddot_max=floats(0.5, 50.0),
                                qdot_previous=[floats(-1, 1) for _ in range(3)],
                                recovery_fraction=floats(0.0, 1.0))
    problem = build_problem(
        arm, q, {"link1": [floats(-1, 1), floats(-1, 1)], "link2": [floats(-1, 1), floats(-1, 1)]},
        {}, [floats(-1, 1), floats(-1, 1)], obstacles=obstacles, constraints=options)
    exact = None
    for solver in SOLVERS[::-1]:         # DAQP first: the others must give its verdict
        result = Controller(solver=solver).solve(problem)
        exact = exact or result
        assert result.status in {Status.OK, Status.SCALED, Status.INFEASIBLE}, result.message
        # Every solver's answer is exact (the polish of OSQP's and ProxQP's iterates, whose
        # infeasibility verdicts it checks too): DAQP's verdict, scale and relaxation.
        assert result.status is exact.status, (solver, result.message, exact.message)
        assert abs(result.task_scale - exact.task_scale) <= 1e-6, solver
        assert abs(result.acceleration_relaxation - exact.acceleration_relaxation) <= 1e-6, solver
        if result.ok:
            assert_rows_hold(problem, result.qdot, result.acceleration_relaxation,
                             result.task_scale)
            residual = problem.ee_jacobian @ result.qdot - result.task_scale * problem.ee_velocity
            assert np.linalg.norm(residual) <= 1e-5 * max(1.0, np.linalg.norm(problem.ee_velocity))


def test_a_task_into_a_rigid_obstacle_is_scaled_or_reported(arm) -> None:
    branch = Circle([-0.85, 2.0], 0.05, id="branch")      # 0.10 m right of the ee
    constrained = build_problem(arm, Q0, {"link2": [0.0, 0.0]}, {}, [0.5, 0.0],   # ee into it
                                obstacles=[branch], constraints=ONLY_COLLISION)
    result = Controller().solve(constrained)
    assert result.status is Status.SCALED and 0.0 < result.task_scale < 1.0
    assert "damper:link3/branch" in result.active_constraints
    assert_rows_hold(constrained, result.qdot)
    strict = Controller(strict=True).solve(constrained)
    assert strict.status is Status.INFEASIBLE and strict.qdot is None


def test_a_separation_demand_scales_with_the_task_instead_of_widening_acceleration(arm) -> None:
    """1 cm inside d_s the damper demands separation; with no room in the acceleration box the
    demand scales with the task (G qd <= s h): the link holds or moves away, the acceleration
    limits hold, nothing is widened."""
    branch = Circle([-0.94, 1.0], 0.05, id="branch")      # d = 0.01 m: separation demanded
    options = ConstraintOptions(position_limits=False, qddot_max=1.0, dt=0.01)  # but no room
    problem = elbow_problem(arm, push=(0.0, 0.0), obstacles=[branch], options=options)
    for solver in SOLVERS:
        result = Controller(solver=solver).solve(problem)
        assert result.status is Status.SCALED and result.acceleration_relaxation == 0.0
        assert 0.0 <= result.task_scale < 1.0
        assert_rows_hold(problem, result.qdot, 0.0, result.task_scale)
        _, speed = approach_speed(arm, Q0, branch, "link2", result.qdot)
        assert speed <= 1e-9                                  # never towards the branch
    roomy = elbow_problem(arm, push=(0.0, 0.0), obstacles=[branch],
                          options=ConstraintOptions(position_limits=False, qddot_max=50.0, dt=0.01))
    for solver in SOLVERS:
        result = Controller(solver=solver).solve(roomy)
        assert result.acceleration_relaxation == 0.0
        assert result.status is Status.OK                     # the full separation rate fits


def test_acceleration_limits_yield_only_when_rest_is_infeasible(arm) -> None:
    """Moving at 0.5 rad/s with 1 rad/s^2: within one step no command holds the ee still, so the
    acceleration interval is widened by the least sigma that does."""
    from scipy.optimize import linprog

    previous = np.array([0.5, -0.5, 0.5])
    options = ConstraintOptions(position_limits=False, qddot_max=1.0, dt=0.01,
                                qdot_previous=previous)
    problem = elbow_problem(arm, push=(0.0, 0.0), options=options)
    for solver in SOLVERS:
        result = Controller(solver=solver).solve(problem)
        assert result.ok and result.acceleration_relaxation > 0.0, result.message
        assert "acceleration limits widened" in result.message
        assert_rows_hold(problem, result.qdot, result.acceleration_relaxation)
        # The least widening: a narrower interval admits no qd with J_n qd = 0.
        step = 1.0 * 0.01 * (1.0 + result.acceleration_relaxation * (1.0 - 1e-3))
        narrower = linprog(np.zeros(3), A_eq=problem.ee_jacobian, b_eq=np.zeros(2),
                           bounds=list(zip(previous - step, previous + step)))
        assert narrower.status == 2                           # infeasible
    roomy = elbow_problem(arm, push=(0.0, 0.0), options=options.replace(qddot_max=100.0))
    for solver in SOLVERS:
        assert Controller(solver=solver).solve(roomy).acceleration_relaxation == 0.0


def test_infeasible_even_at_rest_is_reported_not_raised(arm) -> None:
    """A damper below d_s no longer excludes rest (its demand scales with the task: the link holds
    and the step is answered); a velocity box that excludes every command holding the ee still
    does, and is reported."""
    branch = Circle([-0.94, 1.0], 0.05, id="branch")      # d = 0.01 m: separation demanded
    problem = elbow_problem(arm, push=(0.0, 0.0), obstacles=[branch], options=ONLY_COLLISION)
    tight = replace(problem, qdot_min=np.full(3, -1e-4), qdot_max=np.full(3, 1e-4))  # no room
    for solver in SOLVERS:      # ProxQP calls this 1e-4 rad/s box infeasible: the polish checks it
        result = Controller(solver=solver).solve(tight)
        assert result.status is Status.SCALED and result.qdot is not None, result.message
        _, speed = approach_speed(arm, Q0, branch, "link2", result.qdot)
        assert speed <= 1e-9
    # J_n qd = 0 needs qd_1 = 0 at Q0: a box with qd_1 >= 0.5 excludes it
    pinned = replace(problem, qdot_min=np.full(3, 0.5), qdot_max=np.full(3, 0.6))
    for solver in SOLVERS:    # ProxQP's missing verdict: the polish's certificate (test_core.py)
        result = Controller(solver=solver).solve(pinned)
        assert result.status is Status.INFEASIBLE and result.qdot is None
        assert result.message
