"""Configuration of ``qpredund serve``: the TOML file, the command-line overrides, the Zenoh config.

Precedence, highest first: command-line options, the ``--config`` TOML file, the ``--zenoh-config``
JSON5 file (its endpoints and mode only; everything else in it, such as TLS, authentication, access
control and timeouts, is used as written), the built-in defaults (a peer listening on
``tcp/127.0.0.1:7447``). Multicast scouting and gossip are off unless ``--scout`` (or
``scout = true``) turns them on; that setting overrides the JSON5 file's.

The TOML file (every key optional; unknown keys are errors, so typos are caught)::

    prefix = "qpredund"        # key-expression prefix
    workers = 2                # solver threads (default: the number of cores)
    max_sessions = 256         # client_id sessions kept warm (least recently used evicted)
    max_pending = 4096         # queued requests beyond which new ones are refused
    inline_budget_ms = 2.0     # solve on the queryable's thread when expected to take <= this
                               # (0: every request goes to the workers)
    id = "arm-controller-1"    # server id, in every reply and the token (default <hostname>-<pid>)

    [zenoh]
    mode = "peer"              # peer | client | router
    listen = ["tcp/127.0.0.1:7447"]
    connect = []
    scout = false
    config = "zenoh.json5"     # standard Zenoh configuration (relative to this file)

    [defaults]                 # for requests that leave method/solver unspecified
    method = "qp"              # qp | closed-form | closed-form-particular | moore-penrose | ...
    solver = "daqp"            # daqp | proxsuite | osqp
    use_velocity_limits = true # model mode: bound qd by the robot's limits when the request gives none
    velocity_scale = 1.0       # ... scaled by this factor (0 < s <= 1 keeps a safety margin)

    [defaults.constraints]     # model mode: the limits of a request that sends no constraints
    position_limits = true     # the keys of a scenario's [constraints] (qpredund.limits), and
    self_collision = true      # dt, link_radius, link_radii; not qddot_max (it needs the
    dt = 0.01                  # previous command, which only a request carries)

    [worlds]                   # obstacles published on <prefix>/worlds/<name>/obstacles
    max_age = 0.5              # s: a world received longer ago (server clock) is stale
    stale = "invalid"          # invalid (error reply) | rest (qd = 0, status scaled, task_scale 0)
    frame = "base"             # required frame of every world (default: any non-empty frame)
    skew = 0.25                # s: publisher clock error tolerated (default max_age / 2): a stamp
                               # beyond now + skew, or before now - max_age - skew, is refused

    [[robots]]                 # one table per served robot; default: planar3 and panda
    name = "planar3"
    kind = "planar"            # planar | panda | urdf | example-robot-data; the other keys go to
                               # qpredund.robots.load_robot (frames, locked_joints: see its docs)
    link_lengths = [1.0, 1.0, 1.0]
    method = "qp"              # optional per-robot defaults, as in [defaults]
    constraints = { position_limits = true }   # replaces [defaults.constraints] for this robot
"""

from __future__ import annotations

import json
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import QpredundError
from ..result import DEFAULT_SOLVER, Method, Solver
from .keys import DEFAULT_ENDPOINT, DEFAULT_PREFIX, valid_chunk, valid_prefix
from .world import WorldOptions

if TYPE_CHECKING:  # the constraints import the robots (Pinocchio): loaded when a table uses them
    from ..limits import ConstraintOptions, Limit

MODES = ("peer", "client", "router")
DEFAULT_MAX_SESSIONS = 256
DEFAULT_MAX_PENDING = 4096
#: Default ``inline_budget_ms`` (see :mod:`qpredund.service.routing`).
DEFAULT_INLINE_BUDGET_MS = 2.0
#: Keys of a [[robots]] table that the service reads; the others describe the robot itself.
_SERVICE_ROBOT_KEYS = frozenset({"method", "solver", "use_velocity_limits", "velocity_scale",
                                 "constraints"})
#: Constraint options a server's [constraints] may not set, and why.
_SERVER_REFUSED = {
    "qddot_max": "the acceleration limit needs the previous command, which only a request "
                 "carries (send it in the request's constraints, with qdot_previous)",
    "qdot_previous": "the previous command is the request's (constraints.qdot_previous)",
}


class ConfigError(QpredundError, ValueError):
    """The service configuration is malformed; the message names the file and the key."""


@dataclass(frozen=True)
class Defaults:
    """What a request gets when it leaves a choice to the server."""

    method: Method = Method.QP
    solver: Solver = DEFAULT_SOLVER
    use_velocity_limits: bool = True
    velocity_scale: float = 1.0
    #: The constraint options (and so the limits) of a model-mode request without its own
    #: ``constraints``; ``None``: such a request gets no rows.
    constraints: ConstraintOptions | None = None

    @property
    def uses_obstacles(self) -> bool:
        """Whether a request's obstacles reach a limit without the request's own constraints."""
        return self.constraints is not None and bool(self.constraints.collision)

    def limits(self) -> tuple[Limit, ...]:
        """The limits a model-mode request without ``constraints`` (and without its own bounds)
        gets: the velocity box of the robot's limits times ``velocity_scale`` (when
        ``use_velocity_limits``), then those of :attr:`constraints`."""
        from ..limits import VelocityLimit

        box = (VelocityLimit(scale=self.velocity_scale),) if self.use_velocity_limits else ()
        return box + (self.constraints.limits if self.constraints is not None else ())


@dataclass(frozen=True)
class RobotEntry:
    """One served robot: its ``load_robot`` description and its defaults."""

    name: str
    spec: Mapping[str, Any]
    defaults: Defaults
    base_dir: Path | None = None


@dataclass(frozen=True)
class ServeConfig:
    """Everything ``qpredund serve`` needs; see the module docstring for the file format."""

    prefix: str = DEFAULT_PREFIX
    mode: str | None = None                   # None: the Zenoh file's, else peer
    listen: tuple[str, ...] = ()              # empty: the Zenoh file's, else DEFAULT_ENDPOINT
    connect: tuple[str, ...] = ()
    scout: bool = False
    zenoh_config: Path | None = None
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    max_sessions: int = DEFAULT_MAX_SESSIONS
    max_pending: int = DEFAULT_MAX_PENDING
    inline_budget_ms: float = DEFAULT_INLINE_BUDGET_MS
    server_id: str | None = None
    defaults: Defaults = Defaults()
    robots: tuple[RobotEntry, ...] = field(default_factory=lambda: default_robots())
    worlds: WorldOptions = field(default_factory=WorldOptions)

    def __post_init__(self) -> None:
        if not valid_prefix(self.prefix):
            raise ConfigError(f"prefix: {self.prefix!r} is not a key-expression prefix "
                              "(chunks of letters, digits, '_', '-', '.' separated by '/')")
        if self.mode is not None and self.mode not in MODES:
            raise ConfigError(f"mode: unknown mode {self.mode!r} (known: {', '.join(MODES)})")
        for name in ("workers", "max_sessions", "max_pending"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f"{name}: must be an integer >= 1, got {value!r}")
        budget = self.inline_budget_ms
        if (not isinstance(budget, (int, float)) or isinstance(budget, bool)
                or not 0.0 <= budget <= 1000.0):
            raise ConfigError(f"inline_budget_ms: must be a number in [0, 1000], got {budget!r}")
        if self.server_id is not None and not valid_chunk(self.server_id):
            raise ConfigError(f"id: {self.server_id!r} is not one key chunk "
                              "(letters, digits, '_', '-', '.')")
        if not self.robots:
            raise ConfigError("robots: at least one robot must be served")
        names = [robot.name for robot in self.robots]
        for name in names:
            if names.count(name) > 1:
                raise ConfigError(f"robots: the name {name!r} is used twice")

    def with_overrides(self, **changes: Any) -> ServeConfig:
        """A copy with the non-None (and, for sequences, non-empty) ``changes`` applied."""
        kept = {key: value for key, value in changes.items()
                if value is not None and not (isinstance(value, (list, tuple)) and not value)}
        for key in ("listen", "connect"):
            if key in kept:
                kept[key] = tuple(kept[key])
        if "zenoh_config" in kept:
            kept["zenoh_config"] = Path(kept["zenoh_config"])
        return replace(self, **kept)


def default_server_id() -> str:
    """``<hostname>-<pid>``, made one key chunk (other characters become ``-``): unique per
    process on a host, and it tells an operator which machine and process answered."""
    import re
    import socket

    host = re.sub(r"[^A-Za-z0-9_.\-]", "-", socket.gethostname()) or "host"
    return f"{host}-{os.getpid()}"


def default_robots() -> tuple[RobotEntry, ...]:
    """The robots served without a config: the paper's planar 3-link arm and the bundled Panda."""
    defaults = Defaults()
    return (RobotEntry("planar3", {"kind": "planar", "link_lengths": [1.0, 1.0, 1.0],
                                   "name": "planar3"}, defaults),
            RobotEntry("panda", {"kind": "panda", "name": "panda"}, defaults))


def _defaults(table: Mapping[str, Any], where: str, base: Defaults) -> Defaults:
    values: dict[str, Any] = {}
    if "method" in table:
        try:
            values["method"] = Method(table["method"])
        except ValueError:
            raise ConfigError(f"{where}.method: unknown method {table['method']!r} "
                              f"(known: {', '.join(m.value for m in Method)})") from None
    if "solver" in table:
        try:
            values["solver"] = Solver(table["solver"])
        except ValueError:
            raise ConfigError(f"{where}.solver: unknown solver {table['solver']!r} "
                              f"(known: {', '.join(s.value for s in Solver)})") from None
    if "use_velocity_limits" in table:
        if not isinstance(table["use_velocity_limits"], bool):
            raise ConfigError(f"{where}.use_velocity_limits: expected true or false")
        values["use_velocity_limits"] = table["use_velocity_limits"]
    if "velocity_scale" in table:
        scale = table["velocity_scale"]
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0.0 < scale <= 1.0:
            raise ConfigError(f"{where}.velocity_scale: must be a number in (0, 1], got {scale!r}")
        values["velocity_scale"] = float(scale)
    if "constraints" in table:
        from ..errors import InvalidScenario
        from ..limits.constraint_options import options_from_table

        try:
            values["constraints"] = options_from_table(
                table["constraints"], f"{where}.constraints",
                also=("dt", "link_radius", "link_radii"), refused=_SERVER_REFUSED)
        except InvalidScenario as exc:
            raise ConfigError(str(exc)) from None
    return replace(base, **values)


def _check_keys(table: Mapping[str, Any], where: str, known: set[str] | frozenset[str]) -> None:
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: expected a table, got {type(table).__name__}")
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown key (known: {', '.join(sorted(known))})")


def _strings(value: Any, where: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence) or not all(
            isinstance(v, str) and v for v in value):
        raise ConfigError(f"{where}: expected a list of endpoint strings, got {value!r}")
    return tuple(value)


def parse_config(data: Mapping[str, Any], base_dir: Path | None = None,
                 source: str = "config") -> ServeConfig:
    """A :class:`ServeConfig` from the parsed TOML ``data`` (see the module docstring)."""
    try:
        return _parse(data, base_dir)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _parse(data: Mapping[str, Any], base_dir: Path | None) -> ServeConfig:
    _check_keys(data, "config", {"prefix", "workers", "max_sessions", "max_pending", "id",
                                 "inline_budget_ms", "zenoh", "defaults", "robots", "worlds"})
    values: dict[str, Any] = {}
    if "prefix" in data:
        values["prefix"] = str(data["prefix"])
    for key in ("workers", "max_sessions", "max_pending", "inline_budget_ms"):
        if key in data:
            values[key] = data[key]
    if "id" in data:
        values["server_id"] = str(data["id"])
    zenoh_table = data.get("zenoh", {})
    _check_keys(zenoh_table, "zenoh", {"mode", "listen", "connect", "scout", "config"})
    if "mode" in zenoh_table:
        values["mode"] = str(zenoh_table["mode"])
    for key in ("listen", "connect"):
        if key in zenoh_table:
            values[key] = _strings(zenoh_table[key], f"zenoh.{key}")
    if "scout" in zenoh_table:
        if not isinstance(zenoh_table["scout"], bool):
            raise ConfigError("zenoh.scout: expected true or false")
        values["scout"] = zenoh_table["scout"]
    if "config" in zenoh_table:
        path = Path(str(zenoh_table["config"])).expanduser()
        values["zenoh_config"] = path if path.is_absolute() or base_dir is None else base_dir / path
    if "worlds" in data:
        try:
            values["worlds"] = WorldOptions.from_table(data["worlds"])
        except (TypeError, ValueError) as exc:
            raise ConfigError(str(exc)) from None
    defaults_table = data.get("defaults", {})
    _check_keys(defaults_table, "defaults", _SERVICE_ROBOT_KEYS)
    defaults = _defaults(defaults_table, "defaults", Defaults())
    values["defaults"] = defaults
    robots = data.get("robots")
    if robots is None:
        values["robots"] = tuple(replace(entry, defaults=defaults) for entry in default_robots())
    else:
        if not isinstance(robots, list) or not robots:
            raise ConfigError("robots: expected a non-empty array of tables ([[robots]])")
        values["robots"] = tuple(_robot(table, f"robots[{i}]", defaults, base_dir)
                                 for i, table in enumerate(robots))
    return ServeConfig(**values)


def _robot(table: Any, where: str, defaults: Defaults, base_dir: Path | None) -> RobotEntry:
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: expected a table")
    name = table.get("name")
    if not isinstance(name, str) or not valid_chunk(name):
        raise ConfigError(f"{where}.name: required, one key chunk (letters, digits, '_', '-', '.'),"
                          f" got {name!r}")
    if "kind" not in table:
        raise ConfigError(f"{where}.kind: required (planar, panda, urdf or example-robot-data)")
    spec = {key: value for key, value in table.items() if key not in _SERVICE_ROBOT_KEYS}
    return RobotEntry(name, spec, _defaults(table, where, defaults), base_dir)


def load_config(path: str | Path) -> ServeConfig:
    """Read a TOML service configuration (raises :class:`ConfigError`)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    return parse_config(data, base_dir=path.resolve().parent, source=str(path))


def zenoh_config(*, mode: str | None = None, listen: Sequence[str] = (),
                 connect: Sequence[str] = (), scout: bool = False,
                 config_file: str | Path | None = None,
                 default_listen: Sequence[str] = ()):
    """A ``zenoh.Config``: ``config_file`` (JSON5) if given, with the endpoints and mode overridden.

    ``default_listen`` applies only when neither ``listen`` nor a file is given.
    """
    import zenoh

    if config_file is not None:
        try:
            config = zenoh.Config.from_file(str(config_file))
        except Exception as exc:  # noqa: BLE001 - zenoh raises its own ZError for unreadable/invalid files
            raise ConfigError(f"zenoh config {str(config_file)!r}: {exc}") from None
    else:
        config = zenoh.Config()
    try:
        if mode is not None:
            config.insert_json5("mode", json.dumps(mode))
        endpoints = list(listen) or ([] if config_file is not None else list(default_listen))
        if endpoints:
            config.insert_json5("listen/endpoints", json.dumps(endpoints))
        if connect:
            config.insert_json5("connect/endpoints", json.dumps(list(connect)))
        config.insert_json5("scouting/multicast/enabled", json.dumps(bool(scout)))
        config.insert_json5("scouting/gossip/enabled", json.dumps(bool(scout)))
    except Exception as exc:  # noqa: BLE001 - zenoh.ZError: a key or value zenoh refuses
        raise ConfigError(f"zenoh config: {exc}") from None
    return config


def server_zenoh_config(config: ServeConfig):
    """The Zenoh configuration of a server (peer on ``DEFAULT_ENDPOINT`` unless told otherwise)."""
    mode = config.mode if config.mode is not None else (None if config.zenoh_config else "peer")
    return zenoh_config(mode=mode, listen=config.listen, connect=config.connect,
                        scout=config.scout, config_file=config.zenoh_config,
                        default_listen=() if mode == "client" else (DEFAULT_ENDPOINT,))
