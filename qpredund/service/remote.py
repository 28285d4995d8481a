"""A scenario's closed loop driven through the server in model mode (the demo and the example).

:func:`simulate_remote` is :func:`qpredund.simulation.simulate` with the solve step replaced by a
round trip: at each step the client computes the desired end-effector velocity
``Xd_n = xdot_d + K (x_d - x)`` and the references ``Xd_i`` from its own state (the obstacles are
the client's knowledge), sends ``q`` and the per-point references to
``<prefix>/robots/<name>/solve``, and integrates the ``qd`` it gets back. The server builds the
Jacobians from its model of the robot. The returned :class:`~qpredund.simulation.Trace` is the one
the local simulation records, so the same summaries and tables apply; its ``step_time_s`` is the
whole step *including the round trip* and ``solve_time_s`` the server's own solve time.

For QP runs, Eq. (21) is also evaluated locally on the scenario's own problem at the same state,
as the local simulation does: the ``max_qdot_diff_vs_closed_form`` column then checks the server's
model and the client's against each other as well as the QP against Eq. (21).

The joint-velocity bounds always travel in the request (the scenario's limits, or +-inf when it
uses none), so the run does not depend on the server's default limits.
"""

from __future__ import annotations

import numpy as np

from .._generated.qpredund.v1 import controller_pb2 as pb
from ..client import Client, model_request
from ..errors import InvalidScenario, QpredundError
from ..problem import Problem
from ..result import Method, Solver, Status
from ..scenario import Scenario
from ..simulation import StepOutcome, Trace, run_closed_loop

STATUS_FROM_PROTO = {
    pb.STATUS_OK: Status.OK, pb.STATUS_SCALED: Status.SCALED,
    pb.STATUS_INFEASIBLE: Status.INFEASIBLE, pb.STATUS_SINGULAR: Status.SINGULAR,
    pb.STATUS_SOLVER_FAILED: Status.SOLVER_FAILED,
    pb.STATUS_INVALID_REQUEST: Status.INVALID_REQUEST,
}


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


def simulate_remote(client: Client, robot: str, scenario: Scenario,
                    method: Method | str = Method.QP, solver: Solver | str | None = None, *,
                    client_id: str = "", cross_check: bool | None = None) -> Trace:
    """Run ``scenario`` through the server's ``robot`` (model mode); see the module docstring.

    Raises:
        InvalidScenario: the scenario asks for references along the links, whose terms carry
            their own Jacobians and cannot travel in a model-mode request yet.
    """
    if scenario.along_links:
        raise InvalidScenario(
            f"{scenario.name}: references.along_links: the link terms carry their own Jacobians, "
            "which a model-mode request cannot send yet; run this scenario locally")
    method = Method(method)
    solver_enum = (Solver(solver) if solver is not None else Solver.OSQP) \
        if method is Method.QP else None
    check = method is Method.QP if cross_check is None else cross_check
    dof = scenario.robot.dof
    if scenario.use_velocity_limits:
        lower, upper = scenario.velocity_floor.tolist(), scenario.velocity_limit.tolist()
    else:
        lower, upper = [-np.inf] * dof, [np.inf] * dof
    weights = {p: scenario.weights.get(p, 1.0) for p in scenario.referenced_points}

    def remote_step(k: int, q: np.ndarray, ee_velocity: np.ndarray
                    ) -> tuple[StepOutcome, Problem | None]:
        references = scenario.references(q)
        request = model_request(robot, q.tolist(), ee_velocity.tolist(), references, weights,
                                qdot_min=lower, qdot_max=upper, method=method,
                                solver=solver_enum or Solver.OSQP, ee_weight=scenario.ee_weight,
                                posture=scenario.posture, client_id=client_id, seq=k + 1)
        response = client.solve(request)
        outcome = StepOutcome(
            qdot=np.asarray(response.qdot, dtype=np.float64) if len(response.qdot) else None,
            status=STATUS_FROM_PROTO.get(response.status, Status.SOLVER_FAILED),
            solve_time_s=response.solve_time_us * 1e-6, task_scale=response.task_scale,
            bound_active=len(response.active_bounds) > 0)
        problem = scenario.build_problem(q, ee_velocity, references) if check else None
        return outcome, problem

    return run_closed_loop(scenario, method, solver_enum, remote_step, cross_check=check)


def compare_table(traces: list[Trace]) -> str:
    """The table of ``qpredund compare`` for these runs (:func:`qpredund.compare.format_rows`)."""
    from ..compare import format_rows, row

    return format_rows([row(trace) for trace in traces])
