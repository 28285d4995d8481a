"""A scenario's closed loop driven through the server in model mode (the demo and the example).

:func:`simulate_remote` is :func:`qpredund.simulation.simulate` with the solve step replaced by a
round trip. At each step the client computes the desired end-effector velocity
``Xd_n = xdot_d + K (x_d - x)`` (the path is the client's task) and sends ``q``, ``Xd_n`` and the
scene to ``<prefix>/robots/<name>/solve``; the server builds everything else from its model of the
robot and sends ``qd`` back, which the client integrates. What travels, so that the remote run is the
local run:

* the joint-velocity bounds (the scenario's limits, or +-inf when it uses none), so the run does not
  depend on the server's default limits;
* the obstacles, when anything uses them: in the request, or not at all when the run names a
  ``world`` (published beforehand with :class:`~qpredund.service.world.WorldPublisher`);
* references: for a scenario whose references come from the obstacles, ``references.
  from_obstacles`` with the scenario's law, points and weights (``references="server"``, the
  default: the server applies the one reference law at ``q``), or the references computed by the
  client (``references="client"``); explicit references always travel as terms;
* for QP runs of a scenario with ``[constraints]``, its ``Constraints`` with the previous command as
  ``qdot_previous`` (as the local loop does), so the server builds the same collision, impact,
  position and acceleration rows.

The returned :class:`~qpredund.simulation.Trace` is the one the local simulation records, so the
same summaries and tables apply; its ``step_time_s`` is the whole step *including the round trip*
and ``solve_time_s`` the server's own solve time. With a ``client_id`` the server keeps the run's
Controller warm, as the local run keeps its own: the traces then agree to rounding (tested: 1e-9
rad on ``harvest_panda``).

For QP runs, Eq. (21) is also evaluated locally on the scenario's own problem at the same state,
as the local simulation does: the ``max_qdot_diff_vs_closed_form`` column then checks the server's
model and the client's against each other as well as the QP against Eq. (21).

:func:`serve_config_text` writes a ``qpredund serve`` configuration that serves a scenario's robot
(its URDF, frames and task) under a given name, so that any scenario can run remotely.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._generated.qpredund.v1 import controller_pb2 as pb
from .arrays import FloatArray
from .client import Client, model_request
from .errors import InvalidScenario, QpredundError
from .limits import ConstraintOptions
from .result import DEFAULT_SOLVER, Method, Solver, Status
from .scenario import Scenario
from .service.world import WorldOptions
from .servo import Answer, Servo
from .simulation import Trace, run_closed_loop
from .wire import (
    constraints_to_proto,
    obstacle_to_proto,
    reference_request as wire_reference_request,
)

STATUS_FROM_PROTO = {
    pb.STATUS_OK: Status.OK, pb.STATUS_SCALED: Status.SCALED,
    pb.STATUS_INFEASIBLE: Status.INFEASIBLE, pb.STATUS_SINGULAR: Status.SINGULAR,
    pb.STATUS_SOLVER_FAILED: Status.SOLVER_FAILED,
    pb.STATUS_INVALID_REQUEST: Status.INVALID_REQUEST,
}
#: Where a remote run's references are computed.
REFERENCE_SIDES = ("server", "client")


class RobotMismatch(QpredundError, ValueError):
    """The served robot is not the scenario's robot (DoF or control points differ)."""


def check_robot(client: Client, robot: str, scenario: Scenario) -> pb.RobotInfo:
    """The served robot's ``RobotInfo``, checked against the scenario's robot model."""
    info = client.info(robot)
    model = scenario.robot
    if info.dof != model.dof or tuple(info.control_points) != tuple(model.control_points) \
            or info.ee_task_size != model.ee_task_size:
        raise RobotMismatch(
            f"served robot {robot!r} (dof {info.dof}, points {list(info.control_points)}) is not "
            f"the scenario's (dof {model.dof}, points {list(model.control_points)})")
    return info


def reference_request(scenario: Scenario) -> pb.ReferenceRequest:
    """``references.from_obstacles`` of a scenario whose references come from its obstacles."""
    law = scenario.law
    if scenario.reference_source != "obstacles" or law is None:
        raise ValueError(f"{scenario.name}: references.source is {scenario.reference_source!r}, "
                         "not 'obstacles' (nothing for the server to compute)")
    return wire_reference_request(law, scenario.law_points, scenario.weights)


def simulate_remote(client: Client, robot: str, scenario: Scenario,
                    method: Method | str = Method.QP, solver: Solver | str | None = None, *,
                    client_id: str = "", cross_check: bool | None = None,
                    references: str = "server", world: str = "") -> Trace:
    """Run ``scenario`` through the server's ``robot`` (model mode); see the module docstring.

    Args:
        references: ``"server"`` (obstacle references computed by the server) or ``"client"``.
        world: the name of a world the server holds with the scenario's obstacles (then none are
            sent); empty: the obstacles travel in every request that uses them.

    Raises:
        InvalidScenario: the scenario asks for references along the links, whose terms carry
            their own Jacobians and cannot travel in a model-mode request yet.
    """
    if scenario.along_links:
        raise InvalidScenario(
            f"{scenario.name}: references.along_links: the link terms carry their own Jacobians, "
            "which a model-mode request cannot send yet; run this scenario locally")
    if references not in REFERENCE_SIDES:
        raise ValueError(f"references: {references!r} is not one of {', '.join(REFERENCE_SIDES)}")
    method = Method(method)
    solver_enum = (Solver(solver) if solver is not None else DEFAULT_SOLVER) \
        if method is Method.QP else None
    check = method is Method.QP if cross_check is None else cross_check
    dof = scenario.robot.dof
    if scenario.use_velocity_limits:
        lower, upper = scenario.velocity_floor.tolist(), scenario.velocity_limit.tolist()
    else:
        lower, upper = [-np.inf] * dof, [np.inf] * dof
    weights = {p: scenario.weights.get(p, 1.0) for p in scenario.referenced_points}
    server_side = references == "server" and scenario.reference_source == "obstacles"
    options = scenario.constraints if method is Method.QP else None
    uses_obstacles = server_side or (options is not None and options.collision)
    obstacles = ([obstacle_to_proto(o) for o in scenario.obstacles]
                 if uses_obstacles and scenario.obstacles and not world else [])
    references_message = reference_request(scenario) if server_side else None
    servo = RemoteServo(client, robot, scenario, method, solver_enum, lower=lower, upper=upper,
                        weights=weights, server_side=server_side, options=options,
                        obstacles=obstacles, world=world if uses_obstacles else "",
                        references_message=references_message, client_id=client_id)
    return run_closed_loop(scenario, servo, cross_check=check)


class RemoteServo(Servo):
    """A :class:`~qpredund.servo.Servo` whose steps are solved by the server's model mode: the
    same path clock, tracking and previous command, with the step built and solved remotely
    (:func:`simulate_remote`'s module docstring says what travels)."""

    def __init__(self, client: Client, robot: str, scenario: Scenario, method: Method,
                 solver: Solver | None, *, lower: list[float], upper: list[float],
                 weights: dict[str, float], server_side: bool,
                 options: ConstraintOptions | None, obstacles: list[pb.Obstacle], world: str,
                 references_message: pb.ReferenceRequest | None, client_id: str) -> None:
        super().__init__(scenario.step_spec(constraints=False), path=scenario.path,
                         duration=scenario.duration, tracking_gain=scenario.tracking_gain,
                         method=method, solver=solver, link_radius=scenario.link_radius,
                         link_radii=scenario.link_radii)
        self.client, self.robot_name, self.scenario = client, robot, scenario
        self.lower, self.upper, self.weights = lower, upper, weights
        self.server_side, self.options, self.obstacles = server_side, options, obstacles
        self.world, self.references_message, self.client_id = world, references_message, client_id
        self.requests = 0

    def _solve(self, q: ArrayLike, ee_velocity: FloatArray, dt: float) -> Answer:
        scenario = self.scenario
        q = np.asarray(q, dtype=np.float64)
        terms = None if self.server_side else scenario.references(q)
        self.requests += 1
        request = model_request(self.robot_name, q.tolist(), ee_velocity.tolist(), terms,
                                self.weights, qdot_min=self.lower, qdot_max=self.upper,
                                method=self.method, solver=self.solver or DEFAULT_SOLVER,
                                ee_weight=scenario.ee_weight, posture=scenario.posture,
                                client_id=self.client_id, seq=self.requests)
        request.obstacles.extend(self.obstacles)
        if self.world:
            request.world = self.world
        if self.references_message is not None:
            request.references.CopyFrom(self.references_message)
        if self.options is not None:
            request.constraints.CopyFrom(constraints_to_proto(
                self.options.with_previous(self.previous)))
        response = self.client.solve(request)
        qdot = np.asarray(response.qdot, dtype=np.float64) if len(response.qdot) else None
        return Answer(qdot, STATUS_FROM_PROTO.get(response.status, Status.SOLVER_FAILED),
                      float(response.task_scale), tuple(response.active_constraints),
                      response.solve_time_us * 1e-6, len(response.active_bounds) > 0,
                      response.acceleration_relaxation)


def served_robot_table(scenario: Scenario, name: str) -> dict[str, Any]:
    """The ``[[robots]]`` table that serves ``scenario``'s robot as ``name`` (URDF path absolute)."""
    table: dict[str, Any] = {key: value for key, value in scenario.robot_spec.items()
                             if key != "name"}
    if "path" in table and scenario.source_path is not None:
        path = Path(str(table["path"])).expanduser()
        if not path.is_absolute():
            table["path"] = str((scenario.source_path.parent / path).resolve())
    table["name"] = name
    return table


def serve_config_text(robots: Mapping[str, Scenario] | Sequence[tuple[str, Scenario]],
                      extra_robots: Sequence[Mapping[str, Any]] = (),
                      worlds: WorldOptions | None = None) -> str:
    """A ``qpredund serve`` TOML that serves each scenario's robot under its name (and the
    ``extra_robots`` tables as they are), with ``worlds`` as its ``[worlds]`` table."""
    pairs = list(robots.items()) if isinstance(robots, Mapping) else list(robots)
    tables = [served_robot_table(scenario, name) for name, scenario in pairs] + \
        [dict(table) for table in extra_robots]
    lines = ["# written by qpredund.remote.serve_config_text"]
    if worlds is not None:
        lines += ["[worlds]", f"max_age = {worlds.max_age!r}", f"stale = {json.dumps(worlds.stale)}"]
        if worlds.frame is not None:
            lines.append(f"frame = {json.dumps(worlds.frame)}")
        if worlds.skew is not None:
            lines.append(f"skew = {worlds.skew!r}")
    for table in tables:
        lines.append("\n[[robots]]")
        lines.extend(f"{key} = {toml_value(value)}" for key, value in table.items())
    return "\n".join(lines) + "\n"


def toml_value(value: Any) -> str:
    """``value`` as a TOML value: tables inline (``[[robot.frames]]`` become a list of them),
    strings as JSON-quoted basic strings, booleans lower case."""
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return json.dumps(value)
