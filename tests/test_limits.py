"""The composable structure: a step state, terms and limits give the QP a Problem gives.

* ``formulate(step)`` of a scene's step (its terms, velocity box and constraint options) equals
  ``formulate(Problem.from_step(step))`` bit for bit and Eqs. (9), (15) computed term by term
  from the robot, the references and the task, to 1e-12, on the bundled scenes and robots, and
  the Controller answers the step and its problem alike;
* every limit's row count is fixed per robot and obstacle list;
* a limit defined here, registered with its one option, works end to end (options, the scenario
  TOML, the simulation, formulate and the Controller) without a change to any other module.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pytest

from qpredund import Controller, InvalidRequest, InvalidScenario, Problem
from qpredund.formulation import formulate
from qpredund.geometry import Circle, Sphere
from qpredund.limits import (AccelerationLimit, ClearanceParameters, ConstraintOptions,
                             DamperLimit, ImpactLimit, InequalityRows, Limit, LimitEntry, Option,
                             PositionLimit, SelfCollisionLimit, BlockedTaskLimit, VelocityLimit,
                             assemble_limits, register, unregister)
from qpredund.limits.registry import parse_number
from qpredund.references import link_references
from qpredund.robots import PlanarArm, panda_arm
from qpredund.scenario import builtin_names, builtin_path, load_scenario, parse_scenario
from qpredund.simulation import simulate
from qpredund.state import StepState
from qpredund.step import Step, build_problem
from qpredund.terms import EigenvalueFloor, EndEffectorTask, ReferenceTerm

from step_helpers import constrained_step

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SCENES = [*builtin_names(), str(CONFIGS / "ur5_branch.toml"), str(CONFIGS / "ur5_forearm_branch.toml")]
QP_FIELDS = ("P", "q", "A", "b", "lb", "ub", "G", "h", "sigma1", "sigma2", "reference_jacobian",
             "reference_velocity", "reference_weight")


def scenario_rows(scenario, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """``(J_i, Xd_i, k_i)`` of every term of cost (3) of ``scenario`` at ``q``, computed here from
    the robot and the scenario's own parts (not from the step's terms): the references at the
    control points, the link references (along the links), the posture term."""
    robot = scenario.robot
    references = scenario.references(q)
    jacobians = robot.point_jacobians(q, references.keys()) if references else {}
    rows = [(jacobians[p], v, scenario.weights.get(p, 1.0)) for p, v in references.items()]
    if scenario.along_links and scenario.reference_source == "obstacles":
        rows += [(r.jacobian, r.velocity, scenario.link_weight)
                 for r in link_references(scenario.law, robot, q, scenario.obstacles,
                                          scenario.link_radius)]
    if scenario.posture is not None:
        term = scenario.posture.term(q)
        rows.append((term.jacobian, term.velocity, term.weight))
    return rows


def assert_close(got: np.ndarray, want: np.ndarray, name: str, tolerance: float = 1e-12) -> None:
    assert got.shape == want.shape, name
    scale = max(1.0, float(np.max(np.abs(want), initial=0.0)))
    assert np.max(np.abs(got - want), initial=0.0) <= tolerance * scale, name


def assert_same_program(a, b) -> None:
    """Two QPs equal bit for bit (every array, labels, weights, floor, relaxation)."""
    for name in QP_FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert (a.relaxation is None) == (b.relaxation is None)
    if a.relaxation is not None:
        np.testing.assert_array_equal(a.relaxation, b.relaxation)
    assert a.labels == b.labels
    assert a.ee_weight == b.ee_weight and a.eigenvalue_floor == b.eigenvalue_floor


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: Path(s).stem)
def test_formulate_step_equals_formulate_problem_and_eqs_9_15(scene: str) -> None:
    scenario = load_scenario(scene)
    robot = scenario.robot
    options = scenario.constraints or ConstraintOptions(dt=scenario.dt,
                                                        link_radius=scenario.link_radius)
    rng = np.random.default_rng(11)
    controller, stepper = Controller("qp"), Controller("qp")
    for k in range(4):
        q = np.asarray(scenario.q0, dtype=np.float64)
        if k:
            q = np.clip(q + rng.normal(0.0, 0.3, robot.dof), robot.q_min, robot.q_max)
        ee_velocity = rng.normal(0.0, 0.05, robot.ee_task_size)
        previous = options.with_previous(rng.normal(0.0, 0.3, robot.dof))
        step = constrained_step(scenario, q, ee_velocity, previous)
        problem = Problem.from_step(step)
        from_step, from_problem = formulate(step), formulate(problem)
        # one assembly: the step and its raw-mode problem are the same QP, bit for bit
        assert_same_program(from_step, from_problem)
        assert from_step.labels == problem.inequality_labels
        # ... and it is Eqs. (9), (15) of the scenario's terms and the task, term by term
        rows = scenario_rows(scenario, q)
        assert len(step.reference_terms) == len(rows)
        sigma1 = sum((2.0 * k_i * J.T @ J for J, _, k_i in rows), np.zeros((robot.dof,) * 2))
        sigma2 = sum((2.0 * k_i * J.T @ v for J, v, k_i in rows), np.zeros(robot.dof))
        J_n, k_n = robot.ee_jacobian(q), scenario.ee_weight
        assert_close(from_step.sigma1, sigma1, "sigma1")
        assert_close(from_step.sigma2, sigma2, "sigma2")
        assert_close(from_step.P, sigma1 + 2.0 * k_n * J_n.T @ J_n, "P")
        assert_close(from_step.q, -(sigma2 + 2.0 * k_n * J_n.T @ ee_velocity), "q")
        np.testing.assert_array_equal(from_step.A, J_n)
        np.testing.assert_array_equal(from_step.b, ee_velocity)
        assert from_step.ee_weight == k_n
        # the box is the scenario's; the rows those of the options' limits after it
        if scenario.use_velocity_limits:
            np.testing.assert_array_equal(from_step.lb, scenario.velocity_floor)
            np.testing.assert_array_equal(from_step.ub, scenario.velocity_limit)
        else:
            assert np.isinf(from_step.lb).all() and np.isinf(from_step.ub).all()
        state = StepState(robot, q, previous.dt, previous.qdot_previous, scenario.obstacles)
        box = VelocityLimit(scenario.velocity_floor, scenario.velocity_limit) \
            if scenario.use_velocity_limits else None
        lower, upper, rows_given = assemble_limits(
            state, ((box,) if box is not None else ()) + tuple(previous.limits))
        np.testing.assert_array_equal(from_step.G, rows_given.matrix)
        np.testing.assert_array_equal(from_step.h, rows_given.bound)
        assert from_step.labels == rows_given.labels
        one, other = controller.solve(problem), stepper.solve(step)
        assert one.status is other.status
        assert one.active_constraints == other.active_constraints
        if one.qdot is not None:
            np.testing.assert_allclose(other.qdot, one.qdot, atol=1e-9, rtol=0)


def test_formulate_problem_takes_no_terms() -> None:
    scenario = load_scenario("paper")
    problem = scenario.build_problem(scenario.q0, [0.1, 0.0])
    with pytest.raises(TypeError):
        formulate(problem, [EigenvalueFloor()])


@pytest.mark.parametrize("robot", [PlanarArm([1.0, 1.0, 1.0]), panda_arm()], ids=lambda r: r.name)
def test_every_limit_has_a_fixed_row_count_and_labels(robot) -> None:
    dim = robot.workspace_dim
    centre = [0.3] * dim
    obstacles = ((Circle(centre, 0.05, id="branch"),
                  Circle([5.0, 5.0], 0.1, id="leaf", flexible=True, max_impact_speed=0.1))
                 if dim == 2 else
                 (Sphere(centre, 0.05, id="branch"),
                  Sphere([5.0, 5.0, 5.0], 0.1, id="leaf", flexible=True, max_impact_speed=0.1)))
    clearance = ClearanceParameters(influence_distance=2.0, link_radius=0.01)
    limits = (VelocityLimit(), DamperLimit(clearance), ImpactLimit(clearance),
              SelfCollisionLimit(clearance), PositionLimit(), AccelerationLimit(np.array([5.0])))
    rng = np.random.default_rng(3)
    seen: dict[str, tuple[int, tuple[str, ...]]] = {}
    for _ in range(5):
        q = rng.uniform(np.maximum(robot.q_min, -3.0), np.minimum(robot.q_max, 3.0))
        state = StepState(robot, q, 0.01, rng.normal(0.0, 0.2, robot.dof), obstacles)
        for limit in limits:
            rows = limit.compute_rows(state)
            assert len(rows.labels) == rows.count and all(rows.labels)
            name = type(limit).__name__
            assert seen.setdefault(name, (rows.count, rows.labels)) == (rows.count, rows.labels)
    segments = len(robot.segments(np.clip(np.zeros(robot.dof), robot.q_min, robot.q_max)))
    assert seen["DamperLimit"][0] == seen["ImpactLimit"][0] == segments
    assert seen["PositionLimit"][0] == seen["AccelerationLimit"][0] == 2 * robot.dof
    assert seen["VelocityLimit"][0] == 0


def test_limits_validate_their_own_parameters() -> None:
    with pytest.raises(InvalidScenario, match="constraints.position_gain"):
        PositionLimit(gain=1.5)
    with pytest.raises(InvalidScenario, match="constraints.qddot_max"):
        AccelerationLimit(np.array([0.0]))
    with pytest.raises(InvalidScenario, match="constraints.safety_distance"):
        ClearanceParameters(influence_distance=0.1, safety_distance=0.2)
    with pytest.raises(InvalidScenario, match="constraints.damper_gain: xi dt"):
        DamperLimit(ClearanceParameters(damper_gain=20.0)).check_period(0.01)
    with pytest.raises(InvalidScenario, match="constraints.unknown_limit: unknown option"):
        ConstraintOptions(unknown_limit=1.0)


# -- a limit of the user's own, in this file only ---------------------------------------------

@dataclass(frozen=True)
class SpeedSumLimit(Limit):
    """``|sum_j qd_j| <= limit`` (rad/s): two rows, ``speed_sum:upper`` and ``speed_sum:lower``."""

    limit: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "limit", parse_number(self.limit, "speed_sum", positive=True))

    def compute_rows(self, state: StepState) -> InequalityRows:
        ones = np.ones(state.dof)
        return InequalityRows(np.vstack([ones, -ones]), np.full(2, self.limit),
                              ("speed_sum:upper", "speed_sum:lower"))


def _speed_sum(values: Mapping[str, Any]) -> tuple[Limit, ...]:
    return () if values["speed_sum"] is None else (SpeedSumLimit(values["speed_sum"]),)


SPEED_SUM = LimitEntry("speed_sum", (
    Option("speed_sum", "number", None,
           lambda value: parse_number(value, "speed_sum", positive=True)),
), _speed_sum, order=60)


@pytest.fixture
def speed_sum():
    register(SPEED_SUM)
    try:
        yield SPEED_SUM
    finally:
        unregister(SPEED_SUM.name)


def test_a_registered_limit_works_through_formulate_and_the_controller(speed_sum) -> None:
    arm = PlanarArm([1.0, 1.0, 1.0])
    q = np.array([0.3, 0.6, 0.4])
    with pytest.raises(InvalidScenario, match="constraints.speed_sum: must be finite and > 0"):
        ConstraintOptions(speed_sum=-1.0)
    options = ConstraintOptions(speed_sum=0.05, position_limits=False)
    assert [type(limit) for limit in options.limits] == [DamperLimit, BlockedTaskLimit,
                                                         ImpactLimit, SpeedSumLimit]
    state = options.state(arm, q)
    terms = [ReferenceTerm({"link2": np.array([1.0, 0.0])}), EndEffectorTask(np.zeros(2)),
             EigenvalueFloor()]
    limits = (VelocityLimit(), *options.limits)
    qp = formulate(Step(state, terms, limits))
    assert qp.labels == ("speed_sum:upper", "speed_sum:lower")
    result = Controller("qp").solve(Step(state, terms, limits))
    free = Controller("qp").solve(Step(state, terms, (VelocityLimit(),)))
    assert result.ok and abs(free.qdot.sum()) > 0.05          # it binds
    assert abs(result.qdot.sum()) <= 0.05 + 1e-7
    assert set(result.active_constraints) & {"speed_sum:upper", "speed_sum:lower"}
    plain = build_problem(arm, q, {"link2": [1.0, 0.0]}, {}, [0.0, 0.0])
    problem = build_problem(arm, q, {"link2": [1.0, 0.0]}, {}, [0.0, 0.0], constraints=options)
    assert plain.inequality_count == 0
    assert problem.inequality_labels == ("speed_sum:upper", "speed_sum:lower")
    np.testing.assert_allclose(Controller("qp").solve(problem).qdot, result.qdot, atol=1e-9)


def test_a_registered_limit_is_a_scenario_key_and_reaches_the_simulation(speed_sum) -> None:
    data = tomllib.loads(builtin_path("paper").read_text())
    data.update(duration=0.5, constraints={"speed_sum": 0.2, "position_limits": False})
    data["path"].update(waypoints=[[-1.0, 2.0], [-0.8, 2.0]], times=[0.0, 0.5])
    scenario = parse_scenario(data)
    assert any(isinstance(limit, SpeedSumLimit) for limit in scenario.constraints.limits)
    trace = simulate(scenario, "qp")
    sums = np.abs(np.asarray(trace.qdot).sum(axis=1))
    assert sums.max() <= 0.2 + 1e-7
    assert any("speed_sum:upper" in labels or "speed_sum:lower" in labels
               for labels in trace.active_constraints)
    data["constraints"]["speed_sums"] = 1.0
    with pytest.raises(InvalidScenario, match="speed_sums"):
        parse_scenario(data)


def test_a_limit_without_a_wire_field_is_refused_by_the_client_side_conversion(speed_sum) -> None:
    from qpredund.wire import constraint_options_from_proto, constraints_to_proto

    message = constraints_to_proto(ConstraintOptions())
    assert constraint_options_from_proto(message).values["speed_sum"] is None
    with pytest.raises(InvalidRequest, match="constraints.speed_sum: not a field"):
        constraints_to_proto(ConstraintOptions(speed_sum=0.1))


def test_registering_an_option_twice_is_refused(speed_sum) -> None:
    with pytest.raises(ValueError, match="already registered"):
        register(SPEED_SUM)
    with pytest.raises(ValueError, match="option 'qddot_max' is already registered"):
        register(LimitEntry("other", (Option("qddot_max", "number", None, float),),
                            lambda values: ()))


def test_options_round_trip_through_the_wire_and_keep_their_limits() -> None:
    from qpredund.wire import constraint_options_from_proto, constraints_to_proto

    options = ConstraintOptions(qddot_max=[1.0, 2.0, 3.0], self_collision=True, dt=0.02,
                                link_radii={"link2": 0.05}, qdot_previous=[0.1, 0.0, -0.1])
    back = constraint_options_from_proto(constraints_to_proto(options))
    for name, value in options.values.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(back.values[name], value)
        else:
            assert back.values[name] == value, name
    assert [type(limit) for limit in back.limits] == [type(limit) for limit in options.limits]


# -- the server configuration builds its list of limits through the same registry ---------------

def test_the_server_configuration_builds_limits_for_requests_without_constraints() -> None:
    from qpredund.service.config import ConfigError, parse_config
    from qpredund.service.handlers import ServedRobot, model_step
    from qpredund.wire import pb

    robots = [{"name": "planar3", "kind": "planar", "link_lengths": [1.0, 1.0, 1.0]},
              {"name": "bare", "kind": "planar", "link_lengths": [1.0, 1.0, 1.0],
               "constraints": {"position_limits": False, "collision": False}}]
    config = parse_config({"defaults": {"velocity_scale": 0.5, "constraints": {
        "self_collision": True, "dt": 0.02, "link_radius": 0.05}}, "robots": robots})
    served, bare = (ServedRobot.load(entry) for entry in config.robots)
    limits = served.defaults.limits()
    assert [type(limit) for limit in limits] == [VelocityLimit, DamperLimit,
                                                 BlockedTaskLimit, ImpactLimit,
                                                 SelfCollisionLimit, PositionLimit]
    assert limits[0].scale == 0.5 and served.defaults.constraints.dt == 0.02
    assert bare.defaults.limits() == (VelocityLimit(scale=0.5),)   # inherited from [defaults]

    request = pb.SolveRequest(q=[0.3, 0.6, 0.4], ee_velocity=[0.0, 0.0])
    request.obstacles.add(id="branch", circle=pb.Circle(center=[1.2, 0.6], radius=0.05))
    problem = Problem.from_step(model_step(request, served))
    labels = problem.inequality_labels
    assert "damper:link2/branch" in labels and "position:joint1/upper" in labels
    assert any(label.startswith("self:") for label in labels)
    with pytest.raises(InvalidRequest, match="obstacles: given without constraints"):
        model_step(request, bare)
    request.constraints.position_limits = True              # the request's own replace them
    own = Problem.from_step(model_step(request, served))
    assert not any(label.startswith(("damper:", "self:")) for label in own.inequality_labels)

    with pytest.raises(ConfigError, match="defaults.constraints.qddot_max: the acceleration"):
        parse_config({"defaults": {"constraints": {"qddot_max": 5.0}}})
    with pytest.raises(ConfigError, match=r"robots\[0\].constraints.spead: unknown key"):
        parse_config({"robots": [{**robots[0], "constraints": {"spead": 1.0}}]})
    with pytest.raises(ConfigError, match="constraints.position_gain"):
        parse_config({"defaults": {"constraints": {"position_gain": 2.0}}})


def test_the_step_state_validates_once_and_shares_its_kinematics() -> None:
    arm = PlanarArm([1.0, 1.0, 1.0])
    obstacles = (Circle([1.2, 0.6], 0.05, id="branch"),
                 Circle([1.0, 1.5], 0.05, id="leaf", flexible=True, max_impact_speed=0.1))
    state = StepState(arm, np.array([0.3, 0.6, 0.4]), 0.01, None, obstacles)
    np.testing.assert_array_equal(state.qdot_previous, np.zeros(3))   # at rest
    with pytest.raises(InvalidScenario, match="constraints.qdot_previous: has 2 values"):
        StepState(arm, np.zeros(3), 0.01, np.zeros(2))
    with pytest.raises(InvalidScenario, match="constraints.dt"):
        StepState(arm, np.zeros(3), 0.0)
    with pytest.raises(Exception, match="q"):
        StepState(arm, np.array([0.0, np.nan, 0.0]))
    clearance = ClearanceParameters()
    found = state.clearances(clearance.link_radius, clearance.link_radii)
    narrowed = state.within(-np.ones(3), np.ones(3))
    assert narrowed.clearances(clearance.link_radius, clearance.link_radii) is found
    assert state.interval is None and narrowed.interval is not None
    damper = DamperLimit(clearance).compute_rows(narrowed)
    impact = ImpactLimit(clearance).compute_rows(narrowed)
    assert damper.labels == ("damper:link1/branch", "damper:link2/branch", "damper:link3/branch")
    assert impact.labels == ("impact:link1/leaf", "impact:link2/leaf", "impact:link3/leaf")


def test_options_pickle_and_copy_with_their_values() -> None:
    import copy
    import pickle

    options = ConstraintOptions(qddot_max=2.0, link_radii={"link2": 0.1}, self_collision=True)
    for again in (pickle.loads(pickle.dumps(options)), copy.deepcopy(options)):
        assert dict(again.link_radii) == {"link2": 0.1} and again.self_collision
        np.testing.assert_array_equal(again.qddot_max, [2.0])
        assert [type(limit) for limit in again.limits] == [type(limit) for limit in options.limits]
