"""A Python client of ``qpredund serve``.

::

    from qpredund.client import Client, model_request

    with Client(connect=["tcp/127.0.0.1:7447"]) as client:
        info = client.info("planar3")                       # RobotInfo
        where = client.fk("planar3", [3.14, -1.57, 0.0])    # FkResponse: points, segments
        reply = client.solve(problem)                       # raw mode: a Problem travels as Jacobians
        reply = client.solve(model_request("planar3", q=[3.14, -1.57, 0.0],
                                           ee_velocity=[0.1, 0.0],
                                           references={"link1": [-0.02, 0.0]}))

``solve`` returns the ``SolveResponse``: solver outcomes (``ok``, ``scaled``, ``infeasible``,
``singular``, ``solver_failed``) are values of its ``status``, not exceptions. Exceptions, one type
per kind, all :class:`ClientError`:

* :class:`ServiceError`: the server answered with an error reply (an invalid request, an unknown
  robot, a busy server); ``.response`` is its ``SolveResponse``, ``.message`` says what to fix.
* :class:`ServiceTimeout`: no reply within ``timeout`` (twice: the query is retried once).
* :class:`ServiceUnavailable`: no server serves the key (the query ended without any reply, twice).
* :class:`ProtocolError`: a reply that is not what the schema says (undecodable, wrong ``seq``).

Solve requests are idempotent, so a query without any reply is sent once more before raising.
A robot name that cannot be one key chunk (``a/b``, ``*``) raises
:class:`~qpredund.errors.InvalidRequest` before anything is sent.
A Client is safe to share between threads; it opens one Zenoh session (client mode, scouting off by
default) and closes it on :meth:`close` / leaving the ``with`` block.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from numpy.typing import ArrayLike

from . import messages as pb
from .errors import InvalidRequest, QpredundError
from .problem import Problem
from .result import DEFAULT_SOLVER, Method, Solver
from .service.config import zenoh_config
from .service.keys import (
    DEFAULT_ENDPOINT,
    DEFAULT_PREFIX,
    RESPONSE_ENCODING,
    robot_fk_key,
    robot_info_key,
    robot_solve_key,
    server_token_key,
    solve_key,
    valid_chunk,
)
from .wire import METHOD_TO_PROTO, SOLVER_TO_PROTO, request_from_problem

if TYPE_CHECKING:
    import zenoh

    from .geometry.obstacles import Obstacle
    from .limits import ConstraintOptions
    from .posture import Posture
    from .references import ReferenceLaw

__all__ = ["Client", "ClientError", "ProtocolError", "ServiceError", "ServiceTimeout",
           "ServiceUnavailable", "model_request"]

#: Default time a query may take, s (a Zenoh ``get`` without one waits 10 s).
DEFAULT_TIMEOUT_S = 2.0


class ClientError(QpredundError):
    """Base class of the client's exceptions."""


class ServiceError(ClientError):
    """The server answered with an error reply; ``response`` is the ``SolveResponse`` it sent."""

    def __init__(self, key: str, response: pb.SolveResponse) -> None:
        self.key = key
        self.response = response
        self.status = response.status
        self.message = response.message
        super().__init__(f"{key}: {pb.Status.Name(response.status)}: {response.message}")


class ServiceTimeout(ClientError):
    """No reply within the timeout (after one retry)."""


class ServiceUnavailable(ClientError):
    """No server answered the key at all (after one retry): none is up, or none serves the key."""


class ProtocolError(ClientError):
    """A reply that does not follow the schema (undecodable bytes, a ``seq`` that is not ours)."""


def _robot_name(name: str) -> str:
    """``name`` if it is one key chunk (no ``/``, no wildcard), else :class:`InvalidRequest`."""
    if not valid_chunk(name):
        raise InvalidRequest(f"robot: {name!r} is not a robot name (letters, digits, '_', '-', '.')")
    return name


def _world_name(name: str) -> str:
    """``name`` if it is one key chunk (a world's name on ``<prefix>/worlds/<name>/obstacles``)."""
    if not valid_chunk(name):
        raise InvalidRequest(f"world: {name!r} is not a world name (letters, digits, '_', '-', '.')")
    return name


def model_request(robot: str, q: ArrayLike, ee_velocity: ArrayLike,
                  references: Mapping[str, ArrayLike] | None = None,
                  weights: Mapping[str, float] | None = None, *,
                  qdot_min: ArrayLike | None = None, qdot_max: ArrayLike | None = None,
                  obstacles: Sequence[Obstacle | pb.Obstacle] = (),
                  constraints: ConstraintOptions | pb.Constraints | Mapping[str, Any] | None = None,
                  qdot_previous: ArrayLike | None = None,
                  posture: Posture | Mapping[str, Any] | None = None,
                  law: ReferenceLaw | None = None, law_points: Sequence[str] = (),
                  world: str = "",
                  method: Method | str = Method.QP, solver: Solver | str = DEFAULT_SOLVER,
                  strict: bool = False, cross_check: bool = False, ee_weight: float = 0.0,
                  client_id: str = "", seq: int = 0) -> pb.SolveRequest:
    """A model-mode ``SolveRequest``, validated here so that a mistake is named before it is sent.

    Args:
        robot: the served robot's name.
        q: joint positions, rad (one per joint).
        ee_velocity: ``Xd_n``, m/s (rad/s for the angular rows of a pose task).
        references: control point -> reference velocity ``Xd_i`` (m/s); weights ``k_i`` from
            ``weights`` (default 1; a weight of a point without a reference is unused).
        qdot_min, qdot_max: joint-velocity bounds, rad/s (``-inf``/``+inf`` leave a side open);
            ``None`` = the served robot's limits.
        obstacles: :mod:`qpredund.geometry` obstacles (``Sphere``, ``Capsule``, ``Circle``) or
            ``Obstacle`` messages, for the collision rows; they need ``constraints``.
        constraints: which hard rows the server adds at ``q`` (:class:`ConstraintOptions`, a
            mapping of its fields, e.g. ``{"collision": True, "link_radius": 0.04}``, or a
            ``Constraints`` message). A :class:`ConstraintOptions` or mapping takes its documented
            defaults (collision and position limits on); a message is opt-in field by field.
        qdot_previous: the command sent on the previous cycle, rad/s (for the acceleration rows
            of ``constraints.qddot_max``); ``None`` = at rest, or the one in ``constraints``.
        posture: a posture term (:class:`~qpredund.posture.Posture`, or a mapping
            ``{"q_nominal": [...], "weight": 0.01, "gain": 1.0}``): keeps the joints the task leaves
            free near ``q_nominal`` (rad).
        law, law_points: the server computes the references (``SolveRequest.references``): the
            :class:`~qpredund.references.ReferenceLaw` applied at ``q`` to the obstacles (the
            request's and its world's) for ``law_points`` (empty: every point that may carry a
            reference), with ``weights``; not with ``references``.
        world: the name of a world the server holds (published by a perception node), whose
            obstacles the references and the collision rows use.
        method, solver, strict, cross_check, ee_weight, client_id, seq: as in ``SolveRequest``.

    Raises:
        InvalidRequest: naming the argument (and index) and the value: a malformed robot name, a
            non-finite or empty ``q`` or velocity, a negative weight, crossed bounds, obstacles or
            ``qdot_previous`` without ``constraints``, invalid constraint options or obstacles.
    """
    from .arrays import as_vector, as_weight
    from .errors import InvalidProblem

    for name, value, kind in (("method", method, Method), ("solver", solver, Solver)):
        try:
            kind(value)
        except ValueError:
            raise InvalidRequest(f"{name}: unknown {name} {value!r} (known: "
                                 f"{', '.join(v.value for v in kind)})") from None
    try:
        q_values = as_vector(q, "q")
        if q_values.size == 0:
            raise InvalidRequest("q: empty (one joint position per joint, rad)")
        dof = int(q_values.size)
        request = pb.SolveRequest(robot=_robot_name(robot), q=q_values.tolist(),
                                  ee_velocity=as_vector(ee_velocity, "ee_velocity").tolist(),
                                  method=METHOD_TO_PROTO[Method(method)],
                                  solver=SOLVER_TO_PROTO[Solver(solver)], strict=strict,
                                  cross_check=cross_check, ee_weight=as_weight(ee_weight, "ee_weight"),
                                  client_id=client_id, seq=seq)
        references = dict(references or {})
        weights = dict(weights or {})
        if law is not None:
            if references:
                raise InvalidRequest("references: given with law (the server computes the "
                                     "references from the law; send one or the other)")
            from .wire import reference_request
            request.references.CopyFrom(reference_request(law, tuple(law_points), weights))
        elif law_points:
            raise InvalidRequest("law_points: given without law")
        if world:
            request.world = _world_name(world)
        for point, weight in weights.items():  # a weight of a point without a reference is unused
            as_weight(weight, f"weights[{point!r}]")
        for point, velocity in references.items():
            if not isinstance(point, str) or not point:
                raise InvalidRequest(f"references: {point!r} is not a control point name")
            request.terms.add(point=point,
                              velocity=as_vector(velocity, f"references[{point!r}]").tolist(),
                              weight=as_weight(weights.get(point, 1.0), f"weights[{point!r}]"))
        lower = None if qdot_min is None else as_vector(qdot_min, "qdot_min", size=dof,
                                                        allow="finite or -inf")
        upper = None if qdot_max is None else as_vector(qdot_max, "qdot_max", size=dof,
                                                        allow="finite or +inf")
        if lower is not None and upper is not None and (lower > upper).any():
            j = int((lower > upper).argmax())
            raise InvalidRequest(f"qdot_min[{j}]: {float(lower[j])!r} rad/s is above "
                                 f"qdot_max[{j}] = {float(upper[j])!r}")
        if lower is not None:
            request.qdot_min[:] = lower.tolist()
        if upper is not None:
            request.qdot_max[:] = upper.tolist()
        _add_constraints(request, dof, obstacles, constraints, qdot_previous,
                         server_references=law is not None)
        if posture is not None:
            from .posture import Posture
            try:
                chosen = posture if isinstance(posture, Posture) else Posture(**dict(posture))
            except TypeError as exc:  # an unknown or missing field
                raise InvalidRequest(f"posture: {exc} (fields: q_nominal, weight, gain)") from None
            if chosen.q_nominal.size != dof:
                raise InvalidRequest(f"posture.q_nominal: has {chosen.q_nominal.size} values, "
                                     f"expected {dof} (one per joint, rad)")
            request.posture.q_nominal[:] = chosen.q_nominal.tolist()
            request.posture.weight = chosen.weight
            request.posture.gain = chosen.gain
    except InvalidRequest:
        raise
    except InvalidProblem as exc:
        raise InvalidRequest(str(exc)) from None
    return request


def _add_constraints(request: pb.SolveRequest, dof: int, obstacles: Sequence[Any],
                     constraints: Any, qdot_previous: ArrayLike | None, *,
                     server_references: bool = False) -> None:
    """Fill ``obstacles`` and ``constraints`` of ``request`` (see :func:`model_request`)."""
    from .arrays import as_vector
    from .errors import InvalidScenario
    from .geometry.obstacles import Obstacle
    from .wire import (
        constraint_options_from_proto,
        constraints_to_proto,
        obstacle_to_proto,
        obstacles_from_proto,
    )

    for index, obstacle in enumerate(obstacles):
        if isinstance(obstacle, pb.Obstacle):
            request.obstacles.add().CopyFrom(obstacle)
        elif isinstance(obstacle, Obstacle):
            request.obstacles.add().CopyFrom(obstacle_to_proto(obstacle))
        else:
            raise InvalidRequest(f"obstacles[{index}]: expected a qpredund.geometry obstacle or an "
                                 f"Obstacle message, got {type(obstacle).__name__}")
    obstacles_from_proto(request.obstacles)  # ids unique, geometry valid (raises InvalidRequest)
    if constraints is None:
        if (request.obstacles or request.world) and not server_references:
            field = "world" if request.world else "obstacles"
            raise InvalidRequest(f"{field}: given without constraints or law (pass constraints="
                                 "{'collision': True} to keep the links from them, or law= for "
                                 "the server's references)")
        if qdot_previous is not None:
            raise InvalidRequest("qdot_previous: only the acceleration rows of constraints use it "
                                 "(pass constraints={'qddot_max': ...})")
        return
    if isinstance(constraints, pb.Constraints):
        message = pb.Constraints()
        message.CopyFrom(constraints)
        constraint_options_from_proto(message)  # validates
    else:
        from .limits import ConstraintOptions, options as registered_options
        if not isinstance(constraints, ConstraintOptions):
            known = sorted(registered_options())
            for name in constraints:
                if name not in known:
                    raise InvalidRequest(f"constraints.{name}: unknown option (known: "
                                         f"{', '.join(known)})")
        try:
            options = (constraints if isinstance(constraints, ConstraintOptions)
                       else ConstraintOptions(**dict(constraints)))
        except InvalidScenario as exc:
            raise InvalidRequest(str(exc)) from None
        message = constraints_to_proto(options)
    if qdot_previous is not None:
        message.qdot_previous[:] = as_vector(qdot_previous, "qdot_previous", size=dof).tolist()
    for name in ("qddot_max", "qdot_previous"):
        values = getattr(message, name)
        if len(values) not in (0, dof) and not (name == "qddot_max" and len(values) == 1):
            raise InvalidRequest(f"constraints.{name}: has {len(values)} values, expected {dof} "
                                 f"(one per joint)")
    request.constraints.CopyFrom(message)


class Client:
    """A session with the qpredund service (see the module docstring).

    Args:
        connect: endpoints of a server or router (default ``tcp/127.0.0.1:7447``).
        prefix: the servers' key-expression prefix.
        timeout: longest wait for one query, s.
        mode: Zenoh mode of the client's session: ``client`` (default) fails at once when no
            endpoint can be reached and reaches everything its peer or router reaches; ``peer``
            talks only to the endpoints it connects to (and opens no listening port).
        zenoh_config_file: a Zenoh JSON5 file (TLS, authentication...); ``connect``/``mode``
            override it.
        scout: turn multicast scouting and gossip on.
        retries: extra attempts for a query that gets no reply at all.
        client_id: sent with every Problem solved here (a warm-started session on the server).
    """

    def __init__(self, connect: Sequence[str] | None = None, *, prefix: str = DEFAULT_PREFIX,
                 timeout: float = DEFAULT_TIMEOUT_S, mode: str = "client",
                 zenoh_config_file: str | Path | None = None, scout: bool = False,
                 retries: int = 1, client_id: str = "") -> None:
        import zenoh

        self.prefix = prefix
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.client_id = client_id
        endpoints = list(connect) if connect else [DEFAULT_ENDPOINT]
        config = zenoh_config(mode=mode, connect=endpoints, scout=scout,
                              config_file=zenoh_config_file)
        if zenoh_config_file is None:
            config.insert_json5("listen/endpoints", "[]")  # a peer-mode client opens no port
        try:
            self._session = zenoh.open(config)
        except Exception as exc:  # noqa: BLE001 - zenoh.ZError: nothing reachable at the endpoints
            raise ServiceUnavailable(f"cannot open a Zenoh session to {', '.join(endpoints)}: "
                                     f"{exc}") from None
        self._response_encoding = str(zenoh.Encoding(RESPONSE_ENCODING))
        self._queriers: dict[str, zenoh.Querier] = {}
        self._lock = threading.Lock()
        self._seq = itertools.count(1)
        self._closed = False

    # -- public API ----------------------------------------------------------------------------

    def solve(self, problem_or_request: Problem | pb.SolveRequest, *,
              method: Method | str = Method.QP, solver: Solver | str = DEFAULT_SOLVER,
              strict: bool = False, cross_check: bool = False,
              client_id: str | None = None) -> pb.SolveResponse:
        """Solve a :class:`Problem` (raw mode, with the given options and a fresh ``seq``) or send a
        ``SolveRequest`` as it is (to the model-mode key when its ``robot`` is set). The reply's
        ``seq`` is checked against the request's."""
        if isinstance(problem_or_request, Problem):
            request = request_from_problem(
                problem_or_request, method=method, solver=solver, strict=strict,
                cross_check=cross_check,
                client_id=self.client_id if client_id is None else client_id, seq=next(self._seq))
        elif isinstance(problem_or_request, pb.SolveRequest):
            request = problem_or_request
        else:
            raise TypeError(f"solve: expected a Problem or a SolveRequest, "
                            f"got {type(problem_or_request).__name__}")
        key = (robot_solve_key(_robot_name(request.robot), self.prefix) if request.robot
               else solve_key(self.prefix))
        return self.solve_bytes(key, request.SerializeToString(), seq=request.seq)

    def solve_bytes(self, key: str, payload: bytes, seq: int | None = None) -> pb.SolveResponse:
        """Send ``payload`` to ``key`` as it is (for tests and tools); parse the reply."""
        body = self._query(key, payload)
        response = pb.SolveResponse()
        try:
            response.ParseFromString(body)
        except Exception as exc:  # noqa: BLE001 - DecodeError and friends
            raise ProtocolError(f"{key}: the reply is not a SolveResponse ({exc})") from None
        if seq is not None and response.seq != seq:
            raise ProtocolError(f"{key}: reply seq {response.seq} != request seq {seq}")
        return response

    def info(self, robot: str) -> pb.RobotInfo:
        """The ``RobotInfo`` of a served robot (ServiceError for an unknown one)."""
        key = robot_info_key(_robot_name(robot), self.prefix)
        info = pb.RobotInfo()
        try:
            info.ParseFromString(self._query(key, None))
        except ClientError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise ProtocolError(f"{key}: the reply is not a RobotInfo ({exc})") from None
        return info

    def fk(self, robot: str, q: Sequence[float], *, seq: int = 0) -> pb.FkResponse:
        """Forward kinematics of a served robot at ``q`` (rad): an ``FkResponse`` with every control
        point's world position, the link segments and the end-effector pose (m, rad), computed by
        the server's model (ServiceError for an invalid ``q`` or an unknown robot)."""
        from .arrays import as_vector
        from .errors import InvalidProblem

        try:
            values = as_vector(q, "q").tolist()
        except InvalidProblem as exc:
            raise InvalidRequest(str(exc)) from None
        key = robot_fk_key(_robot_name(robot), self.prefix)
        body = self._query(key, pb.FkRequest(q=values, seq=seq).SerializeToString())
        response = pb.FkResponse()
        try:
            response.ParseFromString(body)
        except Exception as exc:  # noqa: BLE001
            raise ProtocolError(f"{key}: the reply is not an FkResponse ({exc})") from None
        if response.seq != seq:
            raise ProtocolError(f"{key}: reply seq {response.seq} != request seq {seq}")
        return response

    def servers(self, timeout: float | None = None) -> list[str]:
        """Ids of the servers whose liveliness tokens are visible now."""
        prefix = server_token_key("", self.prefix)
        replies = self._session.liveliness().get(
            server_token_key("*", self.prefix), timeout=self.timeout if timeout is None else timeout)
        return sorted(str(reply.ok.key_expr)[len(prefix):] for reply in replies
                      if reply.ok is not None)

    def world_publisher(self, name: str, *, frame: str = "base"):
        """A :class:`~qpredund.service.world.WorldPublisher` of the world ``name`` on this
        session: ``publisher.publish(obstacles)`` puts a ``World`` (stamped now) on
        ``<prefix>/worlds/<name>/obstacles`` for every server to keep."""
        from .service.world import WorldPublisher

        return WorldPublisher(self._session, name, frame=frame, prefix=self.prefix)

    def world_servers(self, name: str, timeout: float | None = None) -> list[str]:
        """Ids of the servers that hold the world ``name`` now (their liveliness tokens)."""
        from .service.world import world_servers

        return world_servers(self._session, name, self.prefix,
                             self.timeout if timeout is None else timeout)

    def worlds(self, server: str = "*", timeout: float | None = None) -> list[pb.WorldsInfo]:
        """What each server holds of the worlds (``WorldsInfo``, one per server that answered
        within ``timeout`` s, by server id): every world name with its stamp, seq, age since the
        server received it (its clock), obstacle count and the counts of messages accepted,
        dropped (not newer) and refused; ``server`` an id (default: every server)."""
        import zenoh

        from .service.world import worlds_info_key

        if server != "*" and not valid_chunk(server):
            raise InvalidRequest(f"server: {server!r} is not a server id (letters, digits, '_', "
                                 "'-', '.')")
        key = worlds_info_key(server, self.prefix)
        found: list[pb.WorldsInfo] = []
        for reply in self._session.get(key, timeout=self.timeout if timeout is None else timeout,
                                       target=zenoh.QueryTarget.ALL,
                                       consolidation=zenoh.ConsolidationMode.NONE):
            if reply.ok is None:
                continue
            try:
                found.append(pb.WorldsInfo.FromString(reply.ok.payload.to_bytes()))
            except Exception as exc:  # noqa: BLE001
                raise ProtocolError(f"{key}: a reply is not a WorldsInfo ({exc})") from None
        return sorted(found, key=lambda info: info.server_id)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        with self._lock:
            for querier in self._queriers.values():
                try:
                    querier.undeclare()
                except Exception:  # noqa: BLE001
                    pass
            self._queriers.clear()
        self._session.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- the query -----------------------------------------------------------------------------

    def _querier(self, key: str):
        querier = self._queriers.get(key)
        if querier is None:
            with self._lock:
                if self._closed:
                    raise ClientError("the client is closed")
                querier = self._queriers.get(key)
                if querier is None:
                    querier = self._queriers[key] = self._session.declare_querier(
                        key, timeout=self.timeout)
        return querier

    def _query(self, key: str, payload: bytes | None) -> bytes:
        """The payload of the first normal reply; raise for error replies or no reply."""
        querier = self._querier(key)
        timed_out = False
        for _attempt in range(1 + max(0, self.retries)):
            error = None
            timed_out = False
            for reply in querier.get(payload=payload):
                sample = reply.ok
                if sample is not None:
                    return sample.payload.to_bytes()
                err = reply.err
                if str(err.encoding) == self._response_encoding:
                    error = error or err
                elif err.payload.to_bytes() == b"Timeout":
                    timed_out = True
                else:
                    error = error or err
            if error is not None:
                raise self._service_error(key, error)
        if timed_out:
            raise ServiceTimeout(f"{key}: no reply within {self.timeout:g} s "
                                 f"({1 + max(0, self.retries)} attempts)")
        raise ServiceUnavailable(f"{key}: no server answered ({1 + max(0, self.retries)} attempts)"
                                 " - is a server up, and does it serve this key?")

    def _service_error(self, key: str, err) -> ServiceError:
        response = pb.SolveResponse()
        data = err.payload.to_bytes()
        if str(err.encoding) == self._response_encoding:
            try:
                response.ParseFromString(data)
            except Exception:  # noqa: BLE001
                response = pb.SolveResponse(message=f"undecodable error reply: {data[:200]!r}")
        else:
            response.message = data[:1000].decode("utf-8", errors="replace")
        return ServiceError(key, response)
