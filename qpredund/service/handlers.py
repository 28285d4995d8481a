"""What the server does with one query's payload, without Zenoh: bytes in, reply bytes out.

:meth:`RequestHandler.handle` turns the payload of a raw-mode (``<prefix>/solve``) or model-mode
(``<prefix>/robots/<name>/solve``) query into ``(ok, SolveResponse bytes)``. ``ok`` is False for an
invalid request (the server sends it with ``reply_err``); every solver outcome (``ok``, ``scaled``,
``infeasible``, ``singular``, ``solver_failed``) is a normal reply. It never raises for anything in
the payload.

State, and who shares it:

* A request with a ``client_id`` is solved by a Controller of its own session (one per
  ``(robot, client_id)``), warm-started from that session's previous solve. Sessions live in a
  bounded :class:`SessionCache` (least recently used evicted) shared by the workers; a session's
  lock serialises its own requests, different sessions run in parallel.
* A request without ``client_id`` shares no state with any other request: it runs on the calling
  worker's own Controllers (:class:`PoolCache`, one pool per robot and problem size) with the warm
  start cleared first (:meth:`Controller.clear_warm_start`), so that its answer depends on its own content
  only. The solver *workspace* (sparsity pattern, allocated matrices) is reused: a fresh OSQP
  set-up per request costs ~0.7 ms, several times the solve itself.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._generated.qpredund.v1 import controller_pb2 as pb
from ..arrays import FloatArray
from ..dispatch import ControllerPool, Source, answer_request
from ..errors import InvalidProblem, InvalidRequest, InvalidScenario, QpredundError, StaleWorld
from ..limits import Limit
from ..limits.given import GivenRows
from ..problem import Problem
from ..result import Method, Result, Solver
from ..robots import load_robot
from ..robots.base import Robot, continuous_joints, is_ee_name, locked_joints, segment_names
from ..robots.names import referencable_points
from ..robots.observability import describe_unseen, unseen_joints, unseen_terms_joints
from ..step import DEFAULT_DT, Step, build_step, velocity_limit
from ..terms import CostTerm, ReferenceTerm
from ..terms.posture import PostureTerm
from ..wire import (
    _check_counts,
    bounds_from_request,
    ee_weight_from_request,
    error_response,
    inequalities_from_request,
    parse_request,
    problem_from_request,
    request_constraint_options,
)
from .config import Defaults, RobotEntry
from .scene import (
    Scene,
    describe_scene,
    reject_in_raw_mode,
    request_scene,
    server_reference_term,
)
from .world import WorldStore, stale_reply

#: Longest accepted ``client_id`` (characters).
MAX_CLIENT_ID = 256
#: Largest accepted ``FkRequest`` (a 512-DoF ``q`` is 4 KiB).
MAX_FK_REQUEST_BYTES = 64 * 1024


@dataclass(frozen=True)
class ServedRobot:
    """A robot as served: its model, its defaults and the bounds model mode applies by default."""

    name: str
    robot: Robot
    defaults: Defaults
    qdot_limit: FloatArray        # robot.qdot_max * velocity_scale, rad/s
    control_points: frozenset[str]
    reference_points: tuple[str, ...] = ()   # may carry a reference: not ee, not an alias of it
    unseen_joints: tuple[str, ...] = ()   # joints no control point sees (observability.py)

    @classmethod
    def load(cls, entry: RobotEntry) -> ServedRobot:
        spec = dict(entry.spec)
        spec.setdefault("name", entry.name)
        robot = load_robot(spec, base_dir=entry.base_dir)
        limit = np.asarray(robot.qdot_max, dtype=np.float64) * entry.defaults.velocity_scale
        limit.setflags(write=False)
        return cls(entry.name, robot, entry.defaults, limit, frozenset(robot.control_points),
                   reference_points=referencable_points(robot),
                   unseen_joints=unseen_joints(robot))

    def info(self) -> pb.RobotInfo:
        """The ``RobotInfo`` message; ``qdot_max`` is the limit model mode applies by default."""
        robot = self.robot
        return pb.RobotInfo(
            name=self.name, dof=robot.dof, joint_names=list(robot.joint_names),
            q_min=np.asarray(robot.q_min, dtype=np.float64).tolist(),
            q_max=np.asarray(robot.q_max, dtype=np.float64).tolist(),
            qdot_max=self.qdot_limit.tolist(), control_points=list(robot.control_points),
            ee_task_size=robot.ee_task_size, ee_point=robot.ee_point,
            unseen_joints=list(self.unseen_joints), ee_frame=getattr(robot, "ee_frame", ""),
            continuous=list(continuous_joints(robot)),
            locked_joints=[pb.LockedJoint(name=name, position=position)
                           for name, position in locked_joints(robot).items()],
            segments=list(segment_names(robot)),
            link_radii=[pb.LinkRadius(link=link, radius=radius)
                        for link, radius in getattr(robot, "link_radii", {}).items()])


def forward_kinematics(payload: bytes, served: ServedRobot) -> tuple[bool, bytes]:
    """``(ok, reply bytes)`` of an ``FkRequest`` payload: an ``FkResponse`` with every control
    point's position, the link segments and the end-effector pose at ``q``; or ``(False,
    SolveResponse bytes)`` with ``STATUS_INVALID_REQUEST`` and a message naming the field."""
    request = pb.FkRequest()
    try:
        if len(payload) > MAX_FK_REQUEST_BYTES:
            raise InvalidRequest(f"payload: {len(payload)} bytes exceed the limit of "
                                 f"{MAX_FK_REQUEST_BYTES} for an FkRequest")
        try:
            request.ParseFromString(payload)
        except Exception as exc:  # noqa: BLE001 - DecodeError and friends
            raise InvalidRequest(f"payload: not a qpredund.v1.FkRequest ({exc})") from None
        robot = served.robot
        if not request.q:
            raise InvalidRequest(f"q: missing (the {robot.dof} joint positions, rad)")
        q = list(request.q)
        positions = robot.point_positions(q)
        response = pb.FkResponse(seq=request.seq, ee_pose=np.asarray(robot.ee_pose(q)).tolist())
        for point in robot.control_points:
            response.points.add(name=point, position=np.asarray(positions[point]).tolist())
        for name, start, end in robot.segments(q):
            response.segments.add(name=name, start=np.asarray(start).tolist(),
                                  end=np.asarray(end).tolist())
    except InvalidProblem as exc:
        return False, error_response(exc, request.seq).SerializeToString()
    return True, response.SerializeToString()


def model_step(request: pb.SolveRequest, served: ServedRobot,
               scene: Scene | None = None) -> Step:
    """The :class:`~qpredund.step.Step` of a model-mode request: the served robot at ``q``.

    Terms name control points (velocity and weight, no Jacobian), or ``references`` asks for the
    reference law at ``q`` on the ``scene``'s obstacles (:mod:`qpredund.service.scene`); bounds
    left empty are the served robot's limits (``velocity_scale`` applied) unless
    ``use_velocity_limits`` is off; the limits: the request's own ``inequality_matrix`` rows, then
    those of its constraint options (:func:`qpredund.wire.request_constraint_options`). Built by
    :func:`qpredund.step.build_step` (the one model-mode builder), evaluated here: every error is
    an :class:`InvalidRequest` naming the field.
    """
    if scene is None:
        scene = request_scene(request, None,
                              server_constraints=served.defaults.uses_obstacles)
    _check_counts(request)
    robot = served.robot
    if request.robot and request.robot != served.name:
        raise InvalidRequest(f"robot: {request.robot!r} sent on the key of robot {served.name!r}")
    if request.HasField("ee_jacobian"):
        raise InvalidRequest("ee_jacobian: model mode computes it from q; leave it empty "
                             "(or send the request to the raw-mode key)")
    if not request.q:
        raise InvalidRequest(f"q: missing (model mode needs the {robot.dof} joint positions, rad)")
    given: dict[str, FloatArray] = {}
    weights: dict[str, float] = {}
    for index, term in enumerate(request.terms):
        label = f"terms[{index}]"
        point = term.point
        if not point:
            raise InvalidRequest(f"{label}.point: empty (model-mode terms name a control point: "
                                 f"{', '.join(robot.control_points)})")
        if is_ee_name(robot, point):
            raise InvalidRequest(f"{label}.point: {point!r} is the end-effector, whose velocity is "
                                 "the constraint (give it as ee_velocity)")
        if point not in served.control_points:
            raise InvalidRequest(f"{label}.point: unknown control point {point!r} of robot "
                                 f"{served.name!r} (known: {', '.join(robot.control_points)})")
        if point in given:
            raise InvalidRequest(f"{label}.point: control point {point!r} appears twice")
        if term.HasField("jacobian"):
            raise InvalidRequest(f"{label}.jacobian: model mode computes it from q; leave it empty")
        if not math.isfinite(term.weight) or term.weight < 0.0:
            raise InvalidRequest(f"{label}.weight: must be finite and >= 0, got {term.weight!r}")
        if len(term.velocity) != robot.workspace_dim:
            raise InvalidRequest(f"{label}.velocity: has {len(term.velocity)} values, expected "
                                 f"{robot.workspace_dim} (a velocity of point {point!r}, m/s)")
        given[point] = np.array(term.velocity, dtype=np.float64)
        weights[point] = term.weight
    terms: list[CostTerm] = []
    if request.HasField("references"):
        if request.terms:
            raise InvalidRequest("terms: given with references (the server computes the terms "
                                 "from references.from_obstacles; send one or the other)")
        terms.append(server_reference_term(request.references, robot, served.reference_points))
    elif given:
        terms.append(ReferenceTerm(given, weights))
    if request.HasField("posture"):
        terms.append(_posture_term(request, robot.dof))
    lower, upper = bounds_from_request(request)
    limits: list[Limit] = []
    # a side the request leaves empty: the robot's limit times velocity_scale (the box of
    # Defaults.limits()), or unbounded without use_velocity_limits
    box = velocity_limit(robot, lower, upper,
                         use_velocity_limits=served.defaults.use_velocity_limits,
                         scale=served.defaults.velocity_scale)
    if box is not None:
        limits.append(box)
    matrix, bound, labels = inequalities_from_request(request, robot.dof)
    if matrix is not None and bound is not None:
        limits.append(GivenRows(matrix, bound, labels))
    options = request_constraint_options(request, robot, served.defaults.constraints)
    try:
        if options is not None:
            limits.extend(options.limits)
        return build_step(robot, list(request.q), list(request.ee_velocity), terms=terms,
                          limits=limits, obstacles=scene.obstacles,
                          dt=DEFAULT_DT if options is None else options.dt,
                          qdot_previous=None if options is None else options.qdot_previous,
                          ee_weight=ee_weight_from_request(request))
    except (InvalidProblem, InvalidScenario) as exc:
        if isinstance(exc, InvalidRequest):
            raise
        raise InvalidRequest(str(exc)) from None


def _posture_term(request: pb.SolveRequest, dof: int) -> PostureTerm:
    """The request's posture term (:mod:`qpredund.posture`)."""
    from ..posture import DEFAULT_GAIN, Posture

    message = request.posture
    if len(message.q_nominal) != dof:
        raise InvalidRequest(f"posture.q_nominal: has {len(message.q_nominal)} values, expected "
                             f"{dof} (one per joint, rad)")
    try:
        return PostureTerm(Posture(list(message.q_nominal), message.weight,
                                   message.gain if message.HasField("gain") else DEFAULT_GAIN))
    except InvalidProblem as exc:
        raise InvalidRequest(str(exc)) from None


class SessionBusy(QpredundError):
    """A non-blocking solve found its client's session in use by another thread."""


class _Session:
    __slots__ = ("lock", "pool")

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.pool = ControllerPool()


class SessionCache:
    """Warm-started Controllers per ``(robot, client_id)``, at most ``capacity``, LRU evicted."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._sessions: OrderedDict[tuple[str, str], _Session] = OrderedDict()
        self._lock = threading.Lock()
        self.evictions = 0

    def get(self, robot: str, client_id: str) -> _Session:
        key = (robot, client_id)
        with self._lock:
            session = self._sessions.get(key)
            if session is not None:
                self._sessions.move_to_end(key)
                return session
            session = self._sessions[key] = _Session()
            while len(self._sessions) > self.capacity:
                self._sessions.popitem(last=False)
                self.evictions += 1
            return session

    def __len__(self) -> int:
        return len(self._sessions)

    def __contains__(self, key: object) -> bool:
        return key in self._sessions


class PoolCache:
    """One worker's stateless Controllers: a :class:`ControllerPool` per ``(robot, problem size)``.

    A solver workspace is set up for one problem size; keying the pools by size keeps the
    workspaces of different robots (and raw-mode sizes) from being set up again and again when
    their requests alternate. At most ``capacity`` pools (least recently used dropped). Not
    thread-safe: each worker has its own.
    """

    def __init__(self, capacity: int = 16) -> None:
        self.capacity = capacity
        self._pools: OrderedDict[tuple, ControllerPool] = OrderedDict()

    def get(self, key: tuple) -> ControllerPool:
        pool = self._pools.get(key)
        if pool is None:
            pool = self._pools[key] = ControllerPool()
            while len(self._pools) > self.capacity:
                self._pools.popitem(last=False)
        else:
            self._pools.move_to_end(key)
        return pool

    def __len__(self) -> int:
        return len(self._pools)


def _size(source: Source) -> tuple[int, int, int]:
    if isinstance(source, Problem):
        return source.dof, source.task_size, source.inequality_count
    return source.size


class RequestHandler:
    """Solves query payloads for the served robots (see the module docstring)."""

    def __init__(self, robots: Mapping[str, ServedRobot], defaults: Defaults,
                 max_sessions: int, worlds: WorldStore | None = None) -> None:
        self.robots = dict(robots)
        self.defaults = defaults
        self.sessions = SessionCache(max_sessions)
        self.worlds = worlds

    def handle(self, payload: bytes, served: ServedRobot | None,
               pools: PoolCache | ControllerPool) -> tuple[bool, bytes]:
        """``(ok, SolveResponse bytes)`` for one query payload; ``served`` None = raw mode.

        ``pools``: the calling worker's :class:`PoolCache` (a single :class:`ControllerPool` is
        accepted too, for tools that solve one problem size).
        """
        response, ok = self.solve(payload, served, pools)
        return ok, response.SerializeToString()

    def warm_up(self, pools: PoolCache) -> None:
        """Set up, in ``pools``, the default solver of every robot for its model-mode size, so
        that a first request does not pay for it (the warm start is cleared before use anyway)."""
        for served in self.robots.values():
            robot = served.robot
            q = np.clip(np.zeros(robot.dof), robot.q_min, robot.q_max)
            box = velocity_limit(robot, -served.qdot_limit, served.qdot_limit)
            step = build_step(robot, q, np.zeros(robot.ee_task_size),
                              limits=() if box is None else (box,))
            pool = pools.get((served.name, *_size(step)))
            pool.get(served.defaults.method, served.defaults.solver).solve(step)

    def solve(self, payload: bytes, served: ServedRobot | None,
              pools: PoolCache | ControllerPool, *, block: bool = True
              ) -> tuple[pb.SolveResponse, bool]:
        """``(SolveResponse, ok)`` for one query payload; ``served`` None = raw mode.

        The request goes down the one request path (:func:`qpredund.dispatch.answer_request`).
        ``block=False`` (the queryable's own thread): raise :class:`SessionBusy` instead of
        waiting for a session another thread is solving in.
        """
        try:
            request = parse_request(payload)
        except InvalidProblem as exc:
            return error_response(exc), False
        seq = request.seq
        if len(request.client_id) > MAX_CLIENT_ID:
            return error_response(InvalidRequest(f"client_id: {len(request.client_id)} characters "
                                                 f"exceed the limit of {MAX_CLIENT_ID}"), seq), False
        robot = served.name if served is not None else ""

        def run(request: pb.SolveRequest, source: Source, method: Method,
                solver: Solver) -> Result:
            if request.client_id:  # the client's own warm Controllers, one solve at a time
                session = self.sessions.get(robot, request.client_id)
                if not session.lock.acquire(blocking=block):
                    raise SessionBusy(request.client_id)
                try:
                    return session.pool.run(request, source, method, solver)
                finally:
                    session.lock.release()
            pool = (pools.get((robot, *_size(source))) if isinstance(pools, PoolCache)
                    else pools)
            controller = pool.get(method, solver)
            controller.clear_warm_start()  # the answer depends on this request only
            return controller.solve(source, strict=request.strict,
                                    cross_check=request.cross_check)

        if served is None:
            return answer_request(request, run, _raw_problem, method=self.defaults.method,
                                 solver=self.defaults.solver)
        # model mode: the scene (the request's obstacles, the world it names) first, then the
        # problem from the served robot at q; the reply says which world was used
        try:
            scene = request_scene(request, self.worlds,
                                  server_constraints=served.defaults.uses_obstacles)
        except InvalidProblem as exc:
            return error_response(exc, seq), False
        except StaleWorld as exc:
            assert self.worlds is not None
            return stale_reply(exc, self.worlds.options.stale, served.robot.dof, seq)
        server_side = request.HasField("references")

        def finish(response: pb.SolveResponse, source: Source) -> None:
            assert isinstance(source, Step)  # model mode
            if response.status == pb.STATUS_SINGULAR:
                response.message = _name_unseen(response.message, source, served)
            describe_scene(response, scene, source.reference_terms, server_side)

        defaults = served.defaults
        return answer_request(
            request, run, lambda r: model_step(r, served, scene), method=defaults.method,
            solver=defaults.solver,
            finish=finish)


def _raw_problem(request: pb.SolveRequest) -> Problem:
    """The problem of a raw-mode request (a world or server-side references are errors there)."""
    reject_in_raw_mode(request)
    return problem_from_request(request)


def _name_unseen(message: str, step: Step, served: ServedRobot) -> str:
    """The ``singular`` message with the names of the joints that no term of this request moves."""
    sentence = describe_unseen(unseen_terms_joints(step.equality[0], step.reference_terms,
                                                   served.robot.joint_names))
    return f"{message}; robot {served.name!r}: {sentence}" if sentence else message
