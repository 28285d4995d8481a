"""The one request path: ``SolveRequest`` -> problem -> controller -> ``SolveResponse``.

Shared by ``qpredund solve`` (one :class:`ControllerPool`), the service
(:class:`~qpredund.service.handlers.RequestHandler`: sessions and per-size pools) and, through
:func:`~qpredund.wire.problem_from_request`, the same :class:`~qpredund.Problem` validation the
Python API runs. :func:`answer_request` never raises for anything the request contains: invalid
input becomes ``STATUS_INVALID_REQUEST`` naming the field.

The steps, each in one place:

1. the problem: :func:`~qpredund.wire.problem_from_request` (raw mode) or a model-mode builder
   (the served robot's kinematics at ``q``; see ``service/handlers.py``);
2. the method and solver: :func:`choose` (an unspecified one gets the caller's default);
3. the solve: a :data:`Run` that picks the warm Controller (a pool, or a client's session);
4. the reply: :func:`~qpredund.wire.response_from_result`.
"""

from __future__ import annotations

from collections.abc import Callable

from ._generated.qpredund.v1 import controller_pb2 as pb
from .controller import Controller
from .errors import InvalidProblem, InvalidRequest
from .problem import Problem
from .result import DEFAULT_SOLVER, Method, Result, Solver
from .step import Step
from .wire import (
    METHOD_FROM_PROTO,
    SOLVER_FROM_PROTO,
    SOLVER_NAMES,
    error_response,
    problem_from_request,
    response_from_result,
)

#: What a request is solved from: a raw-mode :class:`~qpredund.Problem` or a model-mode
#: :class:`~qpredund.step.Step` (the controller formulates either the same way).
Source = Problem | Step
ProblemBuilder = Callable[[pb.SolveRequest], Source]
#: Solves a validated problem with the chosen method and solver: ``(request, source, method,
#: solver) -> Result`` (the request gives ``strict``, ``cross_check`` and ``client_id``).
Run = Callable[[pb.SolveRequest, Source, Method, Solver], Result]


def choose(request: pb.SolveRequest, method: Method = Method.QP,
           solver: Solver = DEFAULT_SOLVER) -> tuple[Method, Solver]:
    """The request's method and solver; ``*_UNSPECIFIED`` gets ``method`` / ``solver``.

    Raises:
        InvalidRequest: an enum value this server does not know.
    """
    chosen_method = (method if request.method == pb.METHOD_UNSPECIFIED
                     else METHOD_FROM_PROTO.get(request.method))
    chosen_solver = (solver if request.solver == pb.SOLVER_UNSPECIFIED
                     else SOLVER_FROM_PROTO.get(request.solver))
    if chosen_method is None:
        raise InvalidRequest(f"method: unknown value {request.method}")
    if chosen_solver is None:
        raise InvalidRequest(f"solver: unknown value {request.solver} (known: {SOLVER_NAMES})")
    return chosen_method, chosen_solver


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

    def run(self, request: pb.SolveRequest, source: Source, method: Method,
            solver: Solver) -> Result:
        """A :data:`Run`: this pool's warm Controller (its warm start kept)."""
        return self.get(method, solver).solve(source, strict=request.strict,
                                              cross_check=request.cross_check)


def answer_request(request: pb.SolveRequest, run: Run | ControllerPool,
                   build_problem: ProblemBuilder = problem_from_request, *,
                   method: Method = Method.QP, solver: Solver = DEFAULT_SOLVER,
                   finish: Callable[[pb.SolveResponse, Source], None] | None = None
                   ) -> tuple[pb.SolveResponse, bool]:
    """``(SolveResponse, ok)`` for one request; ``ok`` is False for an invalid request.

    ``build_problem`` is raw mode by default; ``method`` / ``solver`` are what an unspecified
    choice gets; ``finish`` adds to a solved request's reply (model mode: the world used).
    """
    try:
        problem = build_problem(request)
        chosen = choose(request, method, solver)
    except InvalidProblem as exc:
        return error_response(exc, request.seq), False
    result = (run.run if isinstance(run, ControllerPool) else run)(request, problem, *chosen)
    response = response_from_result(result, request.seq)
    if finish is not None:
        finish(response, problem)
    return response, True


def solve_request(request: pb.SolveRequest, pool: ControllerPool,
                  build_problem: ProblemBuilder = problem_from_request) -> pb.SolveResponse:
    """The reply of :func:`answer_request` with one pool's Controllers (``qpredund solve``)."""
    return answer_request(request, pool, build_problem)[0]
