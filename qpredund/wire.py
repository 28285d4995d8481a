"""The wire schema (``proto/qpredund/v1/controller.proto``) to and from the Python values.

The generated module is :data:`pb`; this file is the only place that converts between messages and
:class:`~qpredund.Problem` / :class:`~qpredund.Result`. Every conversion error is an
:class:`~qpredund.errors.InvalidRequest` (or :class:`~qpredund.errors.InvalidProblem` from the
problem's own validation) naming the field.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from google.protobuf import json_format
from google.protobuf.message import DecodeError

from ._generated.qpredund.v1 import controller_pb2 as pb
from .errors import InvalidRequest
from .problem import MAX_DOF, MAX_INEQUALITIES, MAX_TASK_ROWS, MAX_TERMS, Problem, Term
from .result import Method, Result, Solver, Status

#: Largest accepted request, bytes (a 512-DoF problem with a few terms fits well within it).
MAX_REQUEST_BYTES = 4 * 1024 * 1024
#: Largest number of values in one wire matrix.
MAX_MATRIX_VALUES = MAX_INEQUALITIES * MAX_DOF

METHOD_FROM_PROTO: dict[int, Method] = {
    pb.METHOD_UNSPECIFIED: Method.QP,
    pb.METHOD_QP: Method.QP,
    pb.METHOD_CLOSED_FORM: Method.CLOSED_FORM,
    pb.METHOD_CLOSED_FORM_PARTICULAR: Method.CLOSED_FORM_PARTICULAR,
    pb.METHOD_MOORE_PENROSE: Method.MOORE_PENROSE,
    pb.METHOD_MOORE_PENROSE_PARTICULAR: Method.MOORE_PENROSE_PARTICULAR,
}
METHOD_TO_PROTO: dict[Method, int] = {m: v for v, m in METHOD_FROM_PROTO.items() if v}
SOLVER_FROM_PROTO: dict[int, Solver] = {
    pb.SOLVER_UNSPECIFIED: Solver.OSQP,
    pb.SOLVER_OSQP: Solver.OSQP,
    pb.SOLVER_PROXSUITE: Solver.PROXSUITE,
}
SOLVER_TO_PROTO: dict[Solver, int] = {s: v for v, s in SOLVER_FROM_PROTO.items() if v}
STATUS_TO_PROTO: dict[Status, int] = {
    Status.OK: pb.STATUS_OK,
    Status.SCALED: pb.STATUS_SCALED,
    Status.INFEASIBLE: pb.STATUS_INFEASIBLE,
    Status.SINGULAR: pb.STATUS_SINGULAR,
    Status.SOLVER_FAILED: pb.STATUS_SOLVER_FAILED,
    Status.INVALID_REQUEST: pb.STATUS_INVALID_REQUEST,
}


def parse_request(payload: bytes) -> pb.SolveRequest:
    """Decode a binary ``SolveRequest``; raise :class:`InvalidRequest` on empty or bad bytes."""
    if not payload:
        raise InvalidRequest("payload: empty (expected a serialised qpredund.v1.SolveRequest)")
    if len(payload) > MAX_REQUEST_BYTES:
        raise InvalidRequest(f"payload: {len(payload)} bytes exceed the limit of {MAX_REQUEST_BYTES}")
    request = pb.SolveRequest()
    try:
        request.ParseFromString(payload)
    except (DecodeError, RuntimeWarning, ValueError) as exc:
        raise InvalidRequest(f"payload: not a qpredund.v1.SolveRequest ({exc})") from None
    return request


def parse_json_request(line: str) -> pb.SolveRequest:
    """Decode a ``SolveRequest`` in the proto3 JSON mapping; raise :class:`InvalidRequest`."""
    request = pb.SolveRequest()
    try:
        json_format.Parse(line, request)
    except json_format.ParseError as exc:
        raise InvalidRequest(f"json: {exc}") from None
    return request


def matrix_from_proto(message: pb.Matrix, field_name: str) -> np.ndarray:
    """A row-major ``Matrix`` as a 2-D array; ``rows * cols`` must equal ``len(data)``."""
    rows, cols, count = int(message.rows), int(message.cols), len(message.data)
    if rows * cols != count:
        raise InvalidRequest(
            f"{field_name}: rows * cols = {rows} * {cols} = {rows * cols} != len(data) = {count}")
    if count > MAX_MATRIX_VALUES:
        raise InvalidRequest(f"{field_name}: {count} values exceed the limit of {MAX_MATRIX_VALUES}")
    return np.asarray(message.data, dtype=np.float64).reshape(rows, cols)


def matrix_to_proto(matrix: np.ndarray, out: pb.Matrix | None = None) -> pb.Matrix:
    out = out if out is not None else pb.Matrix()
    matrix = np.asarray(matrix, dtype=np.float64)
    out.rows, out.cols = matrix.shape
    out.data[:] = matrix.ravel().tolist()
    return out


def _check_counts(request: pb.SolveRequest) -> None:
    if len(request.terms) > MAX_TERMS:
        raise InvalidRequest(f"terms: {len(request.terms)} terms exceed the limit of {MAX_TERMS}")
    for name in ("q", "qdot_min", "qdot_max"):
        if len(getattr(request, name)) > MAX_DOF:
            raise InvalidRequest(f"{name}: {len(getattr(request, name))} values exceed {MAX_DOF} DoF")
    if len(request.ee_velocity) > MAX_TASK_ROWS:
        raise InvalidRequest(f"ee_velocity: {len(request.ee_velocity)} values exceed {MAX_TASK_ROWS}")
    if request.method not in METHOD_FROM_PROTO:
        raise InvalidRequest(f"method: unknown value {request.method}")
    if request.solver not in SOLVER_FROM_PROTO:
        raise InvalidRequest(f"solver: unknown value {request.solver}")
    if not math.isfinite(request.ee_weight) or request.ee_weight < 0:
        raise InvalidRequest(f"ee_weight: must be finite and >= 0, got {request.ee_weight!r}")


def bounds_from_request(request: pb.SolveRequest) -> tuple[list[float] | None, list[float] | None]:
    """``(qdot_min, qdot_max)``; both empty = no bounds, one empty = that side unbounded."""
    lower = list(request.qdot_min) or None
    upper = list(request.qdot_max) or None
    return lower, upper


def ee_weight_from_request(request: pb.SolveRequest) -> float:
    return request.ee_weight if request.ee_weight != 0.0 else 1.0


def problem_from_request(request: pb.SolveRequest) -> Problem:
    """The :class:`Problem` of a raw-mode request (Jacobians in the message)."""
    _check_counts(request)
    if request.robot:
        raise InvalidRequest(f"robot: {request.robot!r} given on the raw-mode key (use robots/<name>/solve)")
    if request.q:
        raise InvalidRequest("q: joint positions belong to model mode; raw mode carries Jacobians")
    if not request.HasField("ee_jacobian"):
        raise InvalidRequest("ee_jacobian: missing (raw mode needs the end-effector Jacobian)")
    terms = []
    for index, term in enumerate(request.terms):
        label = f"terms[{index}]" + (f" ({term.point!r})" if term.point else "")
        terms.append(Term(jacobian=matrix_from_proto(term.jacobian, f"{label}.jacobian"),
                          velocity=list(term.velocity), weight=term.weight, point=term.point))
    lower, upper = bounds_from_request(request)
    return Problem(terms=tuple(terms),
                   ee_jacobian=matrix_from_proto(request.ee_jacobian, "ee_jacobian"),
                   ee_velocity=list(request.ee_velocity), qdot_min=lower, qdot_max=upper,
                   ee_weight=ee_weight_from_request(request))


def request_from_problem(problem: Problem, *, method: Method | str = Method.QP,
                         solver: Solver | str = Solver.OSQP, strict: bool = False,
                         cross_check: bool = False, client_id: str = "", seq: int = 0
                         ) -> pb.SolveRequest:
    """The raw-mode request that describes ``problem`` (the inverse of :func:`problem_from_request`)."""
    if problem.inequality_matrix is not None:
        raise InvalidRequest("inequality_matrix: raw-mode inequality rows are not on the wire yet")
    request = pb.SolveRequest(method=METHOD_TO_PROTO[Method(method)],
                              solver=SOLVER_TO_PROTO[Solver(solver)], strict=strict,
                              cross_check=cross_check, client_id=client_id, seq=seq,
                              ee_weight=problem.ee_weight)
    for term in problem.terms:
        message = request.terms.add(point=term.point, weight=term.weight)
        matrix_to_proto(term.jacobian, message.jacobian)
        message.velocity[:] = term.velocity.tolist()
    matrix_to_proto(problem.ee_jacobian, request.ee_jacobian)
    request.ee_velocity[:] = problem.ee_velocity.tolist()
    if problem.qdot_min is not None:
        request.qdot_min[:] = problem.qdot_min.tolist()
    if problem.qdot_max is not None:
        request.qdot_max[:] = problem.qdot_max.tolist()
    return request


def response_from_result(result: Result, seq: int = 0) -> pb.SolveResponse:
    response = pb.SolveResponse(status=STATUS_TO_PROTO[result.status], message=result.message,
                                task_scale=result.task_scale, ee_residual=result.ee_residual,
                                cost=result.cost, solve_time_us=result.solve_time_s * 1e6,
                                seq=seq)
    if result.qdot is not None:
        response.qdot[:] = result.qdot.tolist()
    if result.cross_check_max_diff is not None:
        response.cross_check_max_diff = result.cross_check_max_diff
    response.active_bounds[:] = list(result.active_bounds)
    return response


def invalid_response(message: str, seq: int = 0) -> pb.SolveResponse:
    """The reply to a request that could not be solved as sent."""
    return pb.SolveResponse(status=pb.STATUS_INVALID_REQUEST, message=message, seq=seq)


def response_to_json(response: pb.SolveResponse) -> str:
    """One line of proto3 JSON (field names in lowerCamelCase, enums by name)."""
    return json_format.MessageToJson(response, indent=None, preserving_proto_field_name=False)


def status_name(value: int) -> str:
    return pb.Status.Name(value)


def qdot_of(response: pb.SolveResponse) -> np.ndarray:
    return np.asarray(response.qdot, dtype=np.float64)


def method_names() -> Sequence[str]:
    return [m.value for m in Method]
