"""The wire schema (``proto/qpredund/v1/controller.proto``) to and from the Python values.

The generated module is :data:`pb`; this file is the only place that converts between messages and
:class:`~qpredund.Problem` / :class:`~qpredund.Result`. Every conversion error is an
:class:`~qpredund.errors.InvalidRequest` (or :class:`~qpredund.errors.InvalidProblem` from the
problem's own validation) naming the field.

Constraints (beyond the paper): a request may carry extra rows ``G qd <= h``
(``inequality_matrix``, ``inequality_bound``, ``inequality_labels``; raw or model mode) and, in
model mode, ``obstacles`` and a ``constraints`` message from which the server builds the collision,
impact, position- and acceleration-limit rows (:func:`apply_request_constraints`, using
:mod:`qpredund.limits`). The response lists the binding rows by label in
``active_constraints``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from google.protobuf import json_format
from google.protobuf.message import DecodeError

from ._generated.qpredund.v1 import controller_pb2 as pb
from .arrays import MAX_DOF, MAX_INEQUALITIES, MAX_TASK_ROWS, MAX_TERMS
from .errors import InvalidProblem, InvalidRequest, InvalidScenario, QpredundError, StaleWorld
from .geometry.obstacles import Capsule, Circle, Obstacle, PointCloud, Sphere
from .problem import Problem, Term
from .result import DEFAULT_SOLVER, Method, Result, Solver, Status

if TYPE_CHECKING:  # the constraints import the robots (Pinocchio): loaded only when used
    from .limits import ConstraintOptions
    from .limits.registry import Option
    from .references import ReferenceLaw
    from .robots.base import Robot

#: Largest accepted request, bytes (a 512-DoF problem with a few terms fits well within it).
MAX_REQUEST_BYTES = 4 * 1024 * 1024
#: Largest number of values in one wire matrix.
MAX_MATRIX_VALUES = MAX_INEQUALITIES * MAX_DOF
#: Largest number of obstacles in one request.
MAX_OBSTACLES = 256

METHOD_FROM_PROTO: dict[pb.Method, Method] = {
    pb.METHOD_UNSPECIFIED: Method.QP,
    pb.METHOD_QP: Method.QP,
    pb.METHOD_CLOSED_FORM: Method.CLOSED_FORM,
    pb.METHOD_CLOSED_FORM_PARTICULAR: Method.CLOSED_FORM_PARTICULAR,
    pb.METHOD_MOORE_PENROSE: Method.MOORE_PENROSE,
    pb.METHOD_MOORE_PENROSE_PARTICULAR: Method.MOORE_PENROSE_PARTICULAR,
}
METHOD_TO_PROTO: dict[Method, pb.Method] = {m: v for v, m in METHOD_FROM_PROTO.items() if v}
SOLVER_FROM_PROTO: dict[pb.Solver, Solver] = {
    pb.SOLVER_UNSPECIFIED: DEFAULT_SOLVER,
    pb.SOLVER_OSQP: Solver.OSQP,
    pb.SOLVER_PROXSUITE: Solver.PROXSUITE,
    pb.SOLVER_DAQP: Solver.DAQP,
}
SOLVER_TO_PROTO: dict[Solver, pb.Solver] = {s: v for v, s in SOLVER_FROM_PROTO.items() if v}
#: The solver enum's names, for the error of an unknown value.
SOLVER_NAMES = ", ".join(pb.Solver.Name(v) for v in SOLVER_FROM_PROTO)
STATUS_TO_PROTO: dict[Status, pb.Status] = {
    Status.OK: pb.STATUS_OK,
    Status.SCALED: pb.STATUS_SCALED,
    Status.INFEASIBLE: pb.STATUS_INFEASIBLE,
    Status.SINGULAR: pb.STATUS_SINGULAR,
    Status.SOLVER_FAILED: pb.STATUS_SOLVER_FAILED,
    Status.INVALID_REQUEST: pb.STATUS_INVALID_REQUEST,
}
#: The status of the error reply to a request that raised one of these, looked up along the
#: exception's type's MRO (an :class:`InvalidRequest` is an :class:`InvalidProblem`). Any other
#: exception is the server's own fault: ``STATUS_SOLVER_FAILED`` (:func:`error_response`).
ERROR_TO_PROTO: dict[type[QpredundError], pb.Status] = {
    InvalidProblem: pb.STATUS_INVALID_REQUEST,
    InvalidScenario: pb.STATUS_INVALID_REQUEST,
    StaleWorld: pb.STATUS_INVALID_REQUEST,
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


def floats_from_proto(values: Sequence[float]) -> np.ndarray:
    """A repeated ``double`` field as a 1-D float64 array (one pass over the field)."""
    return np.fromiter(values, np.float64, len(values))


def matrix_from_proto(message: pb.Matrix, field_name: str | Callable[[], str]) -> np.ndarray:
    """A row-major ``Matrix`` as a 2-D array; ``rows * cols`` must equal ``len(data)``.

    ``field_name`` (or a function returning it, called only on an error) names the field.
    """
    rows, cols, data = message.rows, message.cols, message.data
    count = len(data)
    if rows * cols != count or count > MAX_MATRIX_VALUES:
        name = field_name if isinstance(field_name, str) else field_name()
        if rows * cols != count:
            raise InvalidRequest(
                f"{name}: rows * cols = {rows} * {cols} = {rows * cols} != len(data) = {count}")
        raise InvalidRequest(f"{name}: {count} values exceed the limit of {MAX_MATRIX_VALUES}")
    return np.fromiter(data, np.float64, count).reshape(rows, cols)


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
        raise InvalidRequest(f"solver: unknown value {request.solver} (known: {SOLVER_NAMES})")
    if not math.isfinite(request.ee_weight) or request.ee_weight < 0:
        raise InvalidRequest(f"ee_weight: must be finite and >= 0, got {request.ee_weight!r}")
    if len(request.obstacles) > MAX_OBSTACLES:
        raise InvalidRequest(
            f"obstacles: {len(request.obstacles)} obstacles exceed the limit of {MAX_OBSTACLES}")
    if len(request.inequality_bound) > MAX_INEQUALITIES:
        raise InvalidRequest(f"inequality_bound: {len(request.inequality_bound)} values exceed "
                             f"the limit of {MAX_INEQUALITIES} rows")


def bounds_from_request(request: pb.SolveRequest) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(qdot_min, qdot_max)``; both empty = no bounds, one empty = that side unbounded."""
    lower, upper = request.qdot_min, request.qdot_max
    return (floats_from_proto(lower) if len(lower) else None,
            floats_from_proto(upper) if len(upper) else None)


def ee_weight_from_request(request: pb.SolveRequest) -> float:
    return request.ee_weight if request.ee_weight != 0.0 else 1.0


def problem_from_request(request: pb.SolveRequest) -> Problem:
    """The :class:`Problem` of a raw-mode request (Jacobians in the message).

    The common case reads every number (the terms' Jacobians and velocities, ``J_n``, ``Xd_n``)
    into one list in one pass over the message and hands it to :meth:`Problem.from_buffer` as
    one array, checked in one pass (with extra rows: :meth:`Problem.from_stacked`); anything
    else (a shape that does not fit, obstacles) goes field by field, which raises
    :class:`InvalidRequest` / :class:`~qpredund.errors.InvalidProblem` naming the first bad
    field. Both read the parsed message, so the byte layout (field order, packed or not,
    repeated or merged sub-messages) does not matter.
    """
    _check_raw_mode(request)
    ee_matrix = request.ee_jacobian
    dof = ee_matrix.cols
    ee_data = ee_matrix.data
    gathered = (_gather_terms(request.terms, dof) if dof > 0 and not request.obstacles
                and not request.HasField("constraints")
                and ee_matrix.rows * dof == len(ee_data) <= MAX_MATRIX_VALUES else None)
    if gathered is None:
        return _problem_field_by_field(request)  # (the checks above run again: cheap, rare)
    values, velocities, rows, weights, points = gathered
    lower, upper = bounds_from_request(request)
    ee_weight = ee_weight_from_request(request)
    has_rows = request.HasField("inequality_matrix") or bool(request.inequality_bound)
    if not has_rows and not request.inequality_labels:
        # every number in one array, certified in one pass; the problem's arrays are views
        numbers = np.array([*values, *velocities, *ee_data, *request.ee_velocity],
                           dtype=np.float64)
        problem = Problem.from_buffer(numbers, dof, rows, weights, points, ee_matrix.rows, lower,
                                      upper, ee_weight)
        if problem is not None:
            return problem
    try:
        matrix, bound, labels = inequalities_from_request(request, dof)
    except InvalidRequest:
        return _problem_field_by_field(request)  # raised there, in the order of its checks
    return Problem.from_stacked(
        np.array(values, dtype=np.float64).reshape(len(velocities), dof),
        np.array(velocities, dtype=np.float64), rows, weights, points,
        matrix_from_proto(ee_matrix, "ee_jacobian"), floats_from_proto(request.ee_velocity),
        qdot_min=lower, qdot_max=upper, ee_weight=ee_weight,
        inequality_matrix=matrix, inequality_bound=bound, inequality_labels=labels)


def _gather_terms(terms: Sequence[pb.Term], dof: int
                  ) -> tuple[list[float], list[float], list[int], list[float], list[str]] | None:
    """Every term's Jacobian values and velocities, each in one list, with the row counts,
    weights and points; ``None`` when a term's shape does not fit (checked field by field)."""
    values: list[float] = []
    velocities: list[float] = []
    rows: list[int] = []
    weights: list[float] = []
    points: list[str] = []
    for term in terms:
        matrix = term.jacobian
        count, data, velocity = matrix.rows, matrix.data, term.velocity
        if (matrix.cols != dof or not 0 < count <= MAX_TASK_ROWS or count * dof != len(data)
                or len(velocity) != count):
            return None
        values += data
        velocities += velocity
        rows.append(count)
        weights.append(term.weight)
        points.append(term.point)
    return values, velocities, rows, weights, points


def _check_raw_mode(request: pb.SolveRequest) -> None:
    _check_counts(request)
    if request.robot:
        raise InvalidRequest(f"robot: {request.robot!r} given on the raw-mode key (use robots/<name>/solve)")
    if request.q:
        raise InvalidRequest("q: joint positions belong to model mode; raw mode carries Jacobians")
    if not request.HasField("ee_jacobian"):
        raise InvalidRequest("ee_jacobian: missing (raw mode needs the end-effector Jacobian)")


def _problem_field_by_field(request: pb.SolveRequest) -> Problem:
    """:func:`problem_from_request` checking one field after the other (raises naming it)."""
    _check_raw_mode(request)
    terms = []
    for index, term in enumerate(request.terms):
        point = term.point
        # the label is made (if at all) within this iteration
        terms.append(Term(jacobian=matrix_from_proto(term.jacobian, lambda: _term_label(index, point)  # noqa: B023
                                                     + ".jacobian"),
                          velocity=floats_from_proto(term.velocity), weight=term.weight,
                          point=point))
    if request.obstacles:
        raise InvalidRequest("obstacles: model mode only (the server needs the robot's geometry; "
                             "raw mode carries its rows in inequality_matrix)")
    if request.HasField("constraints"):
        raise InvalidRequest("constraints: model mode only (raw mode carries its rows in "
                             "inequality_matrix)")
    lower, upper = bounds_from_request(request)
    ee_jacobian = matrix_from_proto(request.ee_jacobian, "ee_jacobian")
    matrix, bound, labels = inequalities_from_request(request, int(ee_jacobian.shape[1]))
    return Problem(terms=tuple(terms), ee_jacobian=ee_jacobian,
                   ee_velocity=floats_from_proto(request.ee_velocity), qdot_min=lower, qdot_max=upper,
                   ee_weight=ee_weight_from_request(request), inequality_matrix=matrix,
                   inequality_bound=bound, inequality_labels=labels)


def _term_label(index: int, point: str) -> str:
    return f"terms[{index}]" + (f" ({point!r})" if point else "")


def inequalities_from_request(request: pb.SolveRequest, dof: int
                              ) -> tuple[np.ndarray | None, np.ndarray | None, tuple[str, ...]]:
    """``(G, h, labels)`` of the request's extra rows ``G qd <= h``, or ``(None, None, ())``.

    ``G`` must be ``k x dof`` (``rows * cols == len(data)``) and finite, ``h`` has ``k`` values,
    finite or ``+inf`` (an inactive row), and ``inequality_labels`` is empty or has ``k`` names.
    """
    has_matrix = request.HasField("inequality_matrix")
    if not has_matrix and not request.inequality_bound:
        if request.inequality_labels:
            raise InvalidRequest("inequality_labels: given without inequality_matrix")
        return None, None, ()
    if not has_matrix:
        raise InvalidRequest("inequality_matrix: missing (inequality_bound was given)")
    matrix = matrix_from_proto(request.inequality_matrix, "inequality_matrix")
    rows, cols = matrix.shape
    if cols != dof:
        raise InvalidRequest(f"inequality_matrix: has {cols} columns, expected {dof} (the DoF)")
    if rows > MAX_INEQUALITIES:
        raise InvalidRequest(f"inequality_matrix: {rows} rows exceed the limit of {MAX_INEQUALITIES}")
    if not np.isfinite(matrix).all():
        r, c = np.argwhere(~np.isfinite(matrix))[0]
        raise InvalidRequest(
            f"inequality_matrix: non-finite value {float(matrix[r, c])!r} at ({r}, {c})")
    bound = list(request.inequality_bound)
    if len(bound) != rows:
        raise InvalidRequest(
            f"inequality_bound: has {len(bound)} values, expected {rows} (one per row)")
    for index, value in enumerate(bound):
        if math.isnan(value) or value == -math.inf:
            raise InvalidRequest(
                f"inequality_bound[{index}]: invalid value {value!r} (finite or +inf required)")
    labels = tuple(request.inequality_labels)
    if labels and len(labels) != rows:
        raise InvalidRequest(
            f"inequality_labels: has {len(labels)} names, expected {rows} (one per row) or none")
    return matrix, np.array(bound, dtype=np.float64), labels


def _points(values: Sequence[float], field_name: str, sizes: tuple[int, ...]) -> list[float]:
    if len(values) not in sizes:
        raise InvalidRequest(f"{field_name}: has {len(values)} values, expected "
                             f"{' or '.join(map(str, sizes))}")
    return list(values)


def obstacles_from_proto(messages: Sequence[pb.Obstacle]) -> tuple[Obstacle, ...]:
    """The :mod:`~qpredund.geometry` obstacles of ``SolveRequest.obstacles``.

    Raises:
        InvalidRequest: naming ``obstacles[i]`` and the field: no geometry, wrong coordinate
            counts, a negative or non-finite radius or speed, a rigid obstacle with a non-zero
            impact speed, a duplicate id.
    """
    if len(messages) > MAX_OBSTACLES:
        raise InvalidRequest(f"obstacles: {len(messages)} obstacles exceed the limit of {MAX_OBSTACLES}")
    obstacles: list[Obstacle] = []
    seen: set[str] = set()
    for index, message in enumerate(messages):
        key = f"obstacles[{index}]" + (f" ({message.id!r})" if message.id else "")
        if message.id and message.id in seen:
            raise InvalidRequest(f"{key}.id: duplicate obstacle id {message.id!r}")
        seen.add(message.id)
        kind = message.WhichOneof("geometry")
        common: dict[str, Any] = dict(id=message.id, flexible=message.flexible,
                                      max_impact_speed=message.max_impact_speed)
        try:
            if kind == "sphere":
                obstacle: Obstacle = Sphere(
                    _points(message.sphere.center, f"{key}.sphere.center", (3,)),
                    message.sphere.radius, **common)
            elif kind == "circle":
                obstacle = Circle(_points(message.circle.center, f"{key}.circle.center", (2,)),
                                  message.circle.radius, **common)
            elif kind == "capsule":
                obstacle = Capsule(_points(message.capsule.a, f"{key}.capsule.a", (2, 3)),
                                   _points(message.capsule.b, f"{key}.capsule.b", (2, 3)),
                                   message.capsule.radius, **common)
            elif kind == "point_cloud":
                cloud = message.point_cloud
                obstacle = PointCloud.from_flat(cloud.points, cloud.dim or 3, cloud.radius,
                                                label=message.label, **common)
            else:
                raise InvalidRequest(f"{key}: no geometry (set one of sphere, capsule, circle, "
                                     "point_cloud)")
        except InvalidScenario as exc:
            raise InvalidRequest(f"{key}: {exc}") from None
        obstacles.append(obstacle)
    return tuple(obstacles)


def obstacle_to_proto(obstacle: Obstacle) -> pb.Obstacle:
    """The ``Obstacle`` message of ``obstacle`` (the inverse of :func:`obstacles_from_proto`)."""
    message = pb.Obstacle(id=obstacle.id, flexible=obstacle.flexible,
                          max_impact_speed=obstacle.max_impact_speed)
    if isinstance(obstacle, PointCloud):
        message.point_cloud.points[:] = obstacle.points.ravel().tolist()
        message.point_cloud.radius = obstacle.radius
        message.point_cloud.dim = obstacle.dim
        message.label = obstacle.label
    elif isinstance(obstacle, Capsule):
        message.capsule.a[:] = obstacle.a.tolist()
        message.capsule.b[:] = obstacle.b.tolist()
        message.capsule.radius = obstacle.radius
    elif isinstance(obstacle, Sphere):
        message.sphere.center[:] = obstacle.center.tolist()
        message.sphere.radius = obstacle.radius
    else:
        message.circle.center[:] = obstacle.center.tolist()
        message.circle.radius = obstacle.radius
    return message


def _is_default(value: object, default: object) -> bool:
    if default is None or value is None:
        return value is default
    if isinstance(value, np.ndarray):
        return bool(np.array_equal(value, np.asarray(default)))
    return bool(value == default)


def _constraint_fields() -> dict[str, Option]:
    """The registered constraint options (:mod:`qpredund.limits.registry`) that the
    ``Constraints`` message carries: a field of the option's name (its schema entry)."""
    from .limits import options

    carried = pb.Constraints.DESCRIPTOR.fields_by_name
    return {name: option for name, option in options().items() if name in carried}


def constraints_to_proto(options: ConstraintOptions) -> pb.Constraints:
    """The ``Constraints`` message of ``options`` (every optional field set explicitly).

    Raises:
        InvalidRequest: an option set away from its default that has no ``Constraints`` field
            (a limit registered in this process only: the server would not know it).
    """
    from .limits import options as registered

    carried = _constraint_fields()
    message = pb.Constraints()
    for name, option in registered().items():
        value = options.values[name]
        if name not in carried:
            if not _is_default(value, option.default):
                raise InvalidRequest(f"constraints.{name}: not a field of the Constraints "
                                     f"message (a limit of this process only)")
            continue
        if option.kind == "per_joint":
            if value is not None:
                getattr(message, name)[:] = value.tolist()
        elif option.kind == "radii":
            for link, radius in value.items():
                getattr(message, name).add(link=link, radius=radius)
        else:
            setattr(message, name, value)
    return message


def constraint_options_from_proto(message: pb.Constraints) -> ConstraintOptions:
    """The :class:`~qpredund.limits.ConstraintOptions` of a ``Constraints`` message.

    Flags (``collision``, ``position_limits``, ``self_collision``) are as sent (opt-in); an unset
    optional number keeps the option's default; an empty repeated number (``qddot_max``,
    ``qdot_previous``) means unset (no acceleration rows, at rest). Field by field through the
    registry of limits: a ``Constraints`` field added for a registered option is read here as
    its kind says.

    Raises:
        InvalidRequest: naming ``constraints.<field>`` and the value.
    """
    from .limits import ConstraintOptions

    values: dict[str, object] = {}
    for name, option in _constraint_fields().items():
        kind = option.kind
        if kind == "flag":
            values[name] = getattr(message, name)
        elif kind == "number":
            if message.HasField(name):
                values[name] = getattr(message, name)
        elif kind == "per_joint":
            repeated = getattr(message, name)
            if len(repeated) > MAX_DOF:
                raise InvalidRequest(f"constraints.{name}: {len(repeated)} values exceed "
                                     f"{MAX_DOF} DoF")
            if repeated:
                values[name] = list(repeated)
        else:  # radii
            radii: dict[str, float] = {}
            for index, entry in enumerate(getattr(message, name)):
                if entry.link in radii:
                    raise InvalidRequest(f"constraints.{name}[{index}]: link {entry.link!r} twice")
                radii[entry.link] = entry.radius
            if radii:
                values[name] = radii
    try:
        return ConstraintOptions(**values)
    except InvalidScenario as exc:
        raise InvalidRequest(str(exc)) from None


def reference_request(law: ReferenceLaw, points: Sequence[str],
                      weights: Mapping[str, float] | None = None) -> pb.ReferenceRequest:
    """``SolveRequest.references``: the reference law ``law`` for the server to apply at ``q`` to
    ``points`` (empty: every point that may carry a reference), ``k_i`` per point from
    ``weights`` (default 1)."""
    message = pb.ReferenceRequest(points=list(points))
    message.from_obstacles.d_influence = law.d_influence
    message.from_obstacles.d_safe = law.d_safe
    message.from_obstacles.v_max = law.v_max
    message.from_obstacles.profile = law.profile
    for point, limit in dict(law.point_speed_limits).items():
        message.from_obstacles.point_speed_limits[point] = limit
    for point in points:
        message.weights[point] = float((weights or {}).get(point, 1.0))
    return message


def request_constraint_options(request: pb.SolveRequest, robot: Robot,
                               server_options: ConstraintOptions | None = None
                               ) -> ConstraintOptions | None:
    """The constraint options of a model-mode request: its own ``constraints``, else the server
    configuration's (``[defaults.constraints]``, ``server_options``), else ``None`` (no rows but
    the request's own ``inequality_matrix``); link radii checked against ``robot``'s segments.

    Raises:
        InvalidRequest: naming the field (an invalid option, an unknown link).
    """
    if request.HasField("constraints"):
        options = constraint_options_from_proto(request.constraints)
    elif server_options is not None:
        options = server_options
    else:
        return None
    if options.link_radii:
        from .robots.base import segment_names

        known = segment_names(robot)
        for link in options.link_radii:
            if link not in known:
                raise InvalidRequest(f"constraints.link_radii: {link!r} is not a link segment of "
                                     f"robot {robot.name!r} (segments: {', '.join(known)})")
    return options


def request_from_problem(problem: Problem, *, method: Method | str = Method.QP,
                         solver: Solver | str = DEFAULT_SOLVER, strict: bool = False,
                         cross_check: bool = False, client_id: str = "", seq: int = 0
                         ) -> pb.SolveRequest:
    """The raw-mode request that describes ``problem`` (the inverse of :func:`problem_from_request`)."""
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
    if problem.inequality_matrix is not None:
        assert problem.inequality_bound is not None  # a Problem sets both or neither
        matrix_to_proto(problem.inequality_matrix, request.inequality_matrix)
        request.inequality_bound[:] = problem.inequality_bound.tolist()
        request.inequality_labels[:] = list(problem.inequality_labels)
    return request


def response_from_result(result: Result, seq: int = 0) -> pb.SolveResponse:
    """The ``SolveResponse`` of ``result``, built in one constructor call (empty repeated fields
    left unset: the same bytes, and each assignment to a upb field costs a call)."""
    fields: dict[str, Any] = {
        "status": STATUS_TO_PROTO[result.status], "message": result.message,
        "task_scale": result.task_scale, "ee_residual": result.ee_residual, "cost": result.cost,
        "solve_time_us": result.solve_time_s * 1e6,
        "acceleration_relaxation": result.acceleration_relaxation, "seq": seq}
    if result.qdot is not None:
        fields["qdot"] = result.qdot.tolist()
    if result.cross_check_max_diff is not None:
        fields["cross_check_max_diff"] = result.cross_check_max_diff
    if result.active_bounds:
        fields["active_bounds"] = result.active_bounds
    if result.active_constraints:
        fields["active_constraints"] = result.active_constraints
    return pb.SolveResponse(**fields)


def error_status(exc: BaseException) -> pb.Status | None:
    """The :data:`ERROR_TO_PROTO` status of ``exc``'s type (the first of its MRO listed), or
    ``None`` for an exception that is no error of the request."""
    for kind in type(exc).__mro__:
        status = ERROR_TO_PROTO.get(kind)
        if status is not None:
            return status
    return None


def error_response(exc: BaseException, seq: int = 0) -> pb.SolveResponse:
    """The error reply to a request that raised ``exc``: its :func:`error_status` and message, or,
    for any other exception, ``STATUS_SOLVER_FAILED`` with ``internal error: <type>: <message>``."""
    status = error_status(exc)
    if status is None:
        return pb.SolveResponse(status=pb.STATUS_SOLVER_FAILED,
                                message=f"internal error: {type(exc).__name__}: {exc}", seq=seq)
    return pb.SolveResponse(status=status, message=str(exc), seq=seq)


def response_to_json(response: pb.SolveResponse) -> str:
    """One line of proto3 JSON (field names in lowerCamelCase, enums by name)."""
    return json_format.MessageToJson(response, indent=None, preserving_proto_field_name=False)


def status_name(value: int) -> str:
    return pb.Status.Name(value)


def qdot_of(response: pb.SolveResponse) -> np.ndarray:
    return np.asarray(response.qdot, dtype=np.float64)


def method_names() -> Sequence[str]:
    return [m.value for m in Method]
