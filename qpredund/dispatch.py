"""Request -> validation -> problem -> controller -> reply, shared by the CLI and the service.

:class:`ControllerPool` keeps one warm :class:`~qpredund.Controller` per (method, solver);
:func:`solve_request` turns one ``SolveRequest`` into one ``SolveResponse`` and never raises for
anything the request contains: invalid input becomes ``STATUS_INVALID_REQUEST`` naming the field.
"""

from __future__ import annotations

from typing import Callable

from ._generated.qpredund.v1 import controller_pb2 as pb
from .controller import Controller
from .errors import InvalidProblem
from .problem import Problem
from .result import Method, Solver
from .wire import (METHOD_FROM_PROTO, SOLVER_FROM_PROTO, invalid_response, problem_from_request,
                   response_from_result)

ProblemBuilder = Callable[[pb.SolveRequest], Problem]


class ControllerPool:
    """One Controller per (method, solver), created on first use and kept warm."""

    def __init__(self) -> None:
        self._controllers: dict[tuple[Method, Solver | None], Controller] = {}

    def get(self, method: Method, solver: Solver) -> Controller:
        key = (method, solver if method is Method.QP else None)
        controller = self._controllers.get(key)
        if controller is None:
            controller = self._controllers[key] = Controller(method, solver)
        return controller


def solve_request(request: pb.SolveRequest, pool: ControllerPool,
                  build_problem: ProblemBuilder = problem_from_request) -> pb.SolveResponse:
    """Solve one request (raw mode by default; pass a model-mode ``build_problem``)."""
    try:
        problem = build_problem(request)
        method = METHOD_FROM_PROTO[request.method]
        solver = SOLVER_FROM_PROTO[request.solver]
    except InvalidProblem as exc:
        return invalid_response(str(exc), request.seq)
    except KeyError as exc:
        return invalid_response(f"method/solver: unknown value {exc}", request.seq)
    result = pool.get(method, solver).solve(problem, strict=request.strict,
                                            cross_check=request.cross_check)
    return response_from_result(result, request.seq)
