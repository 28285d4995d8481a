"""Scenarios: a robot, a start, an end-effector path, obstacles and reference velocities, from TOML.

Every key, its units and an example per robot kind: ``docs/scenarios.md``.

A control point that coincides with the end-effector (same position and Jacobian at two generic
configurations, e.g. :class:`~qpredund.robots.PlanarArm`'s ``linkN``,
:func:`~qpredund.robots.names.ee_aliases`) is treated as the end-effector: it cannot carry a
reference, and the obstacle law's output for it is dropped (under ``J_n qd = Xd_n`` its term would
be constant, but it would enter the Moore-Penrose variant's ``Sigma2``).

A scenario file (built-in ones live in ``qpredund/scenarios/``; ``paper`` is the seed paper's case)::

    name = "paper"                  # optional, default the file's stem
    description = "..."             # optional
    duration = 5.0                  # s, simulated time
    dt = 0.01                       # s, control period (also the integration step)
    tracking_gain = 20.0            # K, 1/s: Xd_n = xdot_d + K (x_d - x)
    link_radius = 0.0               # m, links as capsules of this radius (0: thin rods)
    link_radii = {panda_link7 = 0.1} # m, per link segment (names: Robot.segments), instead of
                                    #  link_radius for those links (optional)

    [robot]                         # passed to qpredund.robots.load_robot (relative URDF paths
    kind = "planar"                 #  are resolved against the scenario file's directory)
    link_lengths = [1.0, 1.0, 1.0]

    [initial]
    q0_deg = [180.0, -90.0, 0.0]    # or q0 = [...] in rad (exactly one of the two)

    [path]                          # the end-effector (task-space) path
    waypoints = [[-1.0, 2.0], [1.0, 2.0]]  # the first may be "start" (= the end-effector at q0);
                                    #  a numeric first one must lie within 1 mm of it
    times = [0.0, 5.0]              # optional, s; default: spread over `duration` by length
    time_law = "quintic"            # optional; the only law (rest to rest on every segment)

    [[obstacles]]                   # any number
    id = "branch"
    kind = "circle"                 # circle (center), sphere (center), capsule (a, b),
                                    #  point_cloud (points = [[x, y, z], ...]; label optional)
    center = [0.35, 1.1]
    radius = 0.1
    flexible = false                # true: may be brushed at <= max_impact_speed (m/s)
    max_impact_speed = 0.0

    [references]
    source = "explicit"             # "explicit", "obstacles" or "none"
    [references.points.link1]       # explicit: per control point, a direction and a speed (m/s)
    direction = [-1.0, 1.0]
    magnitude = 0.2
    # source = "obstacles": d_influence, d_safe, v_max, profile, point_speed_limits (the
    # parameters of qpredund.references.ReferenceLaw) and optionally points = ["link1", ...],
    # along_links = true (also at each link's point closest to its nearest obstacle) and
    # link_weight (k of those terms, default 1)

    [weights]                       # k_i per control point (default 1), and "ee" = k_n
    link1 = 1.0

    [limits]                        # optional
    use_velocity_limits = true      # bound the QP by the robot's qdot_max
    qdot_max = 1.0                  # optional override, rad/s (scalar or per joint)
    qdot_min = -1.0                 # optional override, rad/s (default -qdot_max)

    [constraints]                   # optional, opt-in: hard QP rows (qpredund.limits);
    collision = true                #  damper rows (rigid), impact rows (flexible obstacles)
    self_collision = false          #  damper rows between the arm's own segments
    influence_distance = 0.15       # m, d_i        (defaults as qpredund.limits.ConstraintOptions)
    safety_distance = 0.02          # m, d_s
    damper_gain = 0.5               # m/s, xi; xi dt < d_i - d_s
    position_limits = true          # the robot's q_min/q_max as velocity bounds over dt
    position_gain = 0.5             # g in (0, 1]
    recovery_fraction = 0.5         # rho in [0, 1]
    qddot_max = 10.0                # optional, rad/s^2 (scalar or per joint): acceleration rows
    # dt and link_radius are the scenario's; the QP runs get the rows at every step (the closed
    # forms ignore them), with the previous step's command as qdot_previous.

    [posture]                       # optional: keep the joints near a posture (qpredund.posture)
    q_nominal = "start"             # rad, or "start" (= q0); or q_nominal_deg = [...]
    weight = 0.01                   # k_p, small against the control points' k_i
    gain = 1.0                      # 1/s: Xd_p = gain (q_nominal - q)

    [sweep]                         # optional: the Figs. 6-7 family (explicit references only)
    reference_magnitudes = [0.05, 0.2, 0.5, 1.5]
    labels = ["a", "b", "c", "d"]

Every key is checked. A missing required key, an unknown key (typos are errors), or a bad value
raises :class:`~qpredund.errors.InvalidScenario` naming the key, e.g.
``paper.toml: path.times[1]: ...``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .arrays import FloatArray
from .errors import InvalidScenario
from .geometry import Capsule, Circle, Obstacle, PointCloud, Sphere
from .limits import ConstraintOptions
from .limits.constraint_options import link_radii as constraint_link_radii, options_from_table
from .posture import DEFAULT_GAIN, DEFAULT_WEIGHT, Posture
from .problem import Problem
from .references import ReferenceLaw, explicit_references
from .robots import Robot, load_robot
from .robots.base import is_ee_name, segment_names
from .robots.names import referencable_points
from .step import StepSpec, reference_terms, step_spec
from .terms import CostTerm
from .trajectory import TIME_LAWS, Trajectory

#: Reference sources of ``[references].source``.
REFERENCE_SOURCES = ("explicit", "obstacles", "none")
#: Largest number of simulation steps a scenario may ask for (duration / dt).
MAX_STEPS = 1_000_000
#: The first waypoint written as this string is the end-effector at ``q0`` (forward kinematics).
START_WAYPOINT = "start"
#: Largest distance (m) of a numeric first waypoint from the end-effector at ``q0``.
START_TOLERANCE_M = 1e-3
#: Largest rotation-vector difference (rad) of a pose task's first waypoint from the one at ``q0``.
START_TOLERANCE_RAD = 1e-3

_TOP_KEYS = {"name", "description", "duration", "dt", "tracking_gain", "link_radius", "link_radii",
             "robot",
             "initial", "path", "obstacles", "references", "weights", "limits", "sweep",
              "constraints", "posture"}
_REQUIRED_TOP = ("duration", "dt", "tracking_gain", "robot", "initial", "path")
_OBSTACLE_KEYS = {
    "circle": ({"center", "radius"}, {"id", "kind", "flexible", "max_impact_speed"}),
    "sphere": ({"center", "radius"}, {"id", "kind", "flexible", "max_impact_speed"}),
    "capsule": ({"a", "b", "radius"}, {"id", "kind", "flexible", "max_impact_speed"}),
    "point_cloud": ({"points", "radius"}, {"id", "kind", "flexible", "max_impact_speed", "label"}),
}
_LAW_KEYS = {"d_influence", "d_safe", "v_max", "profile", "point_speed_limits", "along_links",
             "link_weight"}


# -- small validators -------------------------------------------------------------------------------


def _table(value: Any, key: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise InvalidScenario(f"{key}: expected a table, got {type(value).__name__} {value!r}")
    return value


def _check_keys(table: Mapping[str, Any], key: str, allowed: set[str],
                required: Sequence[str] = ()) -> None:
    prefix = f"{key}." if key else ""
    for name in required:
        if name not in table:
            raise InvalidScenario(f"{prefix}{name}: required")
    for name in sorted(set(table) - allowed):
        raise InvalidScenario(f"{prefix}{name}: unknown key (known: {', '.join(sorted(allowed))})")


def _number(value: Any, key: str, *, minimum: float | None = None, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidScenario(f"{key}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise InvalidScenario(f"{key}: must be finite, got {value!r}")
    if positive and not number > 0.0:
        raise InvalidScenario(f"{key}: must be > 0, got {value!r}")
    if minimum is not None and number < minimum:
        raise InvalidScenario(f"{key}: must be >= {minimum}, got {value!r}")
    return number


def _vector(value: Any, key: str, size: int | None = None) -> FloatArray:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise InvalidScenario(f"{key}: expected a list of numbers, got {value!r}")
    vector = np.array([_number(v, f"{key}[{i}]") for i, v in enumerate(value)], dtype=np.float64)
    if size is not None and vector.size != size:
        raise InvalidScenario(f"{key}: has {vector.size} values, expected {size}")
    vector.setflags(write=False)
    return vector


def _text(value: Any, key: str) -> str:
    if not isinstance(value, str):
        raise InvalidScenario(f"{key}: expected a string, got {value!r}")
    return value


def _bool(value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise InvalidScenario(f"{key}: expected true or false, got {value!r}")
    return value


# -- the scenario -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class ExplicitReference:
    """A fixed reference velocity of one control point: ``magnitude`` (m/s) along ``direction``."""

    direction: FloatArray
    magnitude: float


@dataclass(frozen=True, eq=False)
class Scenario:
    """A parsed, validated scenario; see the module docstring for the file format.

    Attributes:
        name, description: labels.
        robot: the kinematic model (:func:`qpredund.robots.load_robot` of ``robot_spec``).
        q0: start joint positions, rad.
        path: the end-effector path (:class:`~qpredund.trajectory.Trajectory`), m.
        duration, dt: simulated time and control period, s.
        tracking_gain: ``K``, 1/s.
        link_radius: m.
        link_radii: segment name -> capsule radius, m, instead of ``link_radius`` (may be empty).
        obstacles: the obstacles.
        reference_source: ``"explicit"``, ``"obstacles"`` or ``"none"``.
        explicit: point -> :class:`ExplicitReference` (explicit source).
        posture: the :class:`~qpredund.posture.Posture` term of ``[posture]``, or ``None``.
        along_links, link_weight: also a reference at the closest point of every link segment
            (:func:`~qpredund.references.link_references`, terms ``link:<segment>``, weight
            ``k_s = link_weight``), obstacles source only.
        law: the :class:`~qpredund.references.ReferenceLaw` (obstacles source) and ``law_points``,
            the control points it applies to (default all but the end-effector).
        weights: ``k_i`` per referenced point (default 1); ``ee_weight``: ``k_n``.
        use_velocity_limits, qdot_min, qdot_max: the joint-velocity bounds (rad/s) of the problems.
        sweep_magnitudes, sweep_labels: the Figs. 6-7 family (may be empty).
        reference_magnitude: the common magnitude when a sweep value was applied, else ``None``.
        source_path: the file it came from, if any.
        constraints: the :class:`~qpredund.limits.ConstraintOptions` of ``[constraints]``
            (``dt`` and ``link_radius`` the scenario's), or ``None``: no constraint rows.
    """

    name: str
    description: str
    robot_spec: Mapping[str, Any]
    robot: Robot
    q0: FloatArray
    path: Trajectory
    duration: float
    dt: float
    tracking_gain: float
    link_radius: float = 0.0
    link_radii: Mapping[str, float] = field(default_factory=dict)
    obstacles: tuple[Obstacle, ...] = ()
    reference_source: str = "none"
    explicit: Mapping[str, ExplicitReference] = field(default_factory=dict)
    law: ReferenceLaw | None = None
    law_points: tuple[str, ...] = ()
    along_links: bool = False
    link_weight: float = 1.0
    posture: Posture | None = None
    weights: Mapping[str, float] = field(default_factory=dict)
    ee_weight: float = 1.0
    use_velocity_limits: bool = True
    qdot_min: FloatArray | None = None
    qdot_max: FloatArray | None = None
    sweep_magnitudes: tuple[float, ...] = ()
    sweep_labels: tuple[str, ...] = ()
    reference_magnitude: float | None = None
    source_path: Path | None = None
    constraints: ConstraintOptions | None = None

    @property
    def steps(self) -> int:
        """Number of control steps, ``ceil(duration / dt)``."""
        return math.ceil(self.duration / self.dt - 1e-9)

    @property
    def velocity_limit(self) -> FloatArray:
        """The upper joint-velocity limit used for the problems and the reports, rad/s."""
        return self.robot.qdot_max if self.qdot_max is None else self.qdot_max

    @property
    def velocity_floor(self) -> FloatArray:
        """The lower joint-velocity limit, rad/s."""
        return -self.velocity_limit if self.qdot_min is None else self.qdot_min

    @property
    def referenced_points(self) -> tuple[str, ...]:
        """Control points that carry a term of cost (3)."""
        if self.reference_source == "explicit":
            return tuple(self.explicit)
        if self.reference_source == "obstacles":
            return self.law_points
        return ()

    def references(self, q: ArrayLike) -> dict[str, FloatArray]:
        """``Xd_i`` (m/s) of every referenced point at ``q`` (rad)."""
        if self.reference_source == "explicit":
            return explicit_references({p: r.direction for p, r in self.explicit.items()},
                                       {p: r.magnitude for p, r in self.explicit.items()})
        if self.reference_source == "obstacles":
            assert self.law is not None
            computed = self.law(self.robot, q, self.obstacles)
            return {point: computed[point] for point in self.law_points}
        return {}

    def terms(self, references: Mapping[str, ArrayLike] | None = None) -> tuple[CostTerm, ...]:
        """The terms of cost (3) but the task (:func:`~qpredund.step.reference_terms`): the
        explicit references, or the reference law on :attr:`law_points` (and along the links), and
        the posture term. ``references``: given ``Xd_i`` (m/s) instead of the scenario's own (a
        client that computed them; no link terms then)."""
        weights = {p: self.weights.get(p, 1.0) for p in self.referenced_points}
        if references is not None:
            return reference_terms(references=references,
                                   weights={p: self.weights.get(p, 1.0) for p in references},
                                   posture=self.posture)
        if self.reference_source == "explicit":
            return reference_terms(references=self.references(self.q0), weights=weights,
                                   posture=self.posture)
        if self.reference_source == "obstacles":
            assert self.law is not None
            return reference_terms(law=self.law, law_points=self.law_points, weights=weights,
                                   along_links=self.along_links, link_weight=self.link_weight,
                                   link_radius=self.link_radius, posture=self.posture)
        return reference_terms(posture=self.posture)

    def step_spec(self, constraints: bool = True,
                  references: Mapping[str, ArrayLike] | None = None) -> StepSpec:
        """The :class:`~qpredund.step.StepSpec` of this scenario's steps: its terms, its velocity
        bounds, the limits of its ``[constraints]`` (when ``constraints`` and it has them), its
        obstacles, ``dt`` and ``k_n``."""
        use = self.use_velocity_limits
        return step_spec(self.robot, terms=self.terms(references),
                         qdot_min=self.qdot_min if use else None,
                         qdot_max=self.qdot_max if use else None, use_velocity_limits=use,
                         constraints=self.constraints if constraints else None,
                         obstacles=self.obstacles, dt=self.dt, ee_weight=self.ee_weight)

    def build_problem(self, q: ArrayLike, ee_velocity: ArrayLike,
                      references: Mapping[str, ArrayLike] | None = None) -> Problem:
        """The raw-mode problem of cost (3) at ``q`` for ``ee_velocity`` (m/s), without the
        ``[constraints]`` rows (:meth:`Problem.from_step` of :meth:`step_spec`'s step)."""
        return Problem.from_step(self.step_spec(False, references).at(q, ee_velocity))

    def with_reference_magnitude(self, magnitude: float) -> Scenario:
        """The same scenario with every explicit reference at ``magnitude`` (m/s), same directions."""
        if self.reference_source != "explicit":
            raise InvalidScenario(
                f"{self.name}: references.source is {self.reference_source!r}; a reference "
                f"magnitude applies to explicit references only")
        value = _number(magnitude, "reference magnitude", minimum=0.0)
        explicit = {p: ExplicitReference(r.direction, value) for p, r in self.explicit.items()}
        return replace(self, explicit=explicit, reference_magnitude=value)

    def with_constraints(self, options: ConstraintOptions | None) -> Scenario:
        """The same scenario with ``options`` as its ``[constraints]`` (``None``: none).

        ``dt``, ``link_radius`` and ``link_radii`` of ``options`` are replaced by the scenario's.
        """
        if options is None:
            return replace(self, constraints=None)
        return replace(self, constraints=options.replace(dt=self.dt, link_radius=self.link_radius,
                                                         link_radii=self.link_radii))

    def sweep(self) -> list[tuple[str, float, Scenario]]:
        """``(label, magnitude, scenario)`` for each value of ``[sweep]`` (empty without one)."""
        return [(label, value, self.with_reference_magnitude(value))
                for label, value in zip(self.sweep_labels, self.sweep_magnitudes)]

    def nominal_magnitude(self) -> float | None:
        """The common magnitude of the explicit references (``None`` if they differ or none)."""
        if self.reference_magnitude is not None:
            return self.reference_magnitude
        values = {r.magnitude for r in self.explicit.values()}
        return values.pop() if len(values) == 1 else None


# -- loading ----------------------------------------------------------------------------------------


def builtin_names() -> list[str]:
    """Names of the built-in scenarios (the ``.toml`` files shipped in ``qpredund/scenarios``)."""
    folder = resources.files("qpredund") / "scenarios"
    return sorted(entry.name[:-5] for entry in folder.iterdir() if entry.name.endswith(".toml"))


def builtin_path(name: str) -> Path:
    """The file of built-in scenario ``name``; raises InvalidScenario for an unknown name."""
    if name not in builtin_names():
        raise InvalidScenario(
            f"scenario: unknown built-in {name!r} (known: {', '.join(builtin_names())}; "
            f"or give a .toml file)")
    return Path(str(resources.files("qpredund") / "scenarios" / f"{name}.toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name (``"paper"``), or a TOML file by path.

    A string without a ``/`` and without a ``.toml`` suffix is a built-in name; anything else is a
    path.
    """
    text = str(name_or_path)
    if isinstance(name_or_path, str) and "/" not in text and not text.endswith(".toml"):
        path = builtin_path(text)
    else:
        path = Path(name_or_path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InvalidScenario(f"scenario: cannot read {str(path)!r} ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InvalidScenario(f"{path.name}: not valid TOML ({exc})") from None
    try:
        return parse_scenario(data, default_name=path.stem, base_dir=path.parent, source_path=path)
    except InvalidScenario as exc:
        raise InvalidScenario(f"{path.name}: {exc}") from None


def parse_scenario(data: Mapping[str, Any], *, default_name: str = "scenario",
                   base_dir: str | Path | None = None,
                   source_path: Path | None = None) -> Scenario:
    """Validate a scenario mapping (a parsed TOML document) and build the :class:`Scenario`."""
    data = _table(data, "scenario")
    _check_keys(data, "", _TOP_KEYS, _REQUIRED_TOP)
    name = _text(data.get("name", default_name), "name")
    description = _text(data.get("description", ""), "description")
    duration = _number(data["duration"], "duration", positive=True)
    dt = _number(data["dt"], "dt", positive=True)
    if dt > duration:
        raise InvalidScenario(f"dt: {dt!r} s is longer than duration = {duration!r} s")
    if duration / dt > MAX_STEPS:
        raise InvalidScenario(
            f"dt: duration / dt = {duration / dt:.0f} steps exceed the limit of {MAX_STEPS}")
    gain = _number(data["tracking_gain"], "tracking_gain", minimum=0.0)
    if gain * dt >= 2.0:
        raise InvalidScenario(
            f"tracking_gain: K dt = {gain * dt:.3g} >= 2 makes the discrete tracking loop unstable")
    link_radius = _number(data.get("link_radius", 0.0), "link_radius", minimum=0.0)

    robot_spec = dict(_table(data["robot"], "robot"))
    robot = load_robot(robot_spec, base_dir=base_dir)
    link_radii = _link_radii(data.get("link_radii", {}), robot)
    q0 = _initial(_table(data["initial"], "initial"), robot)
    path = _path(_table(data["path"], "path"), robot, duration, q0)
    obstacles = _obstacles(data.get("obstacles", []), robot)

    references = _table(data.get("references", {"source": "none"}), "references")
    source, explicit, law, law_points = _references(references, robot)
    along_links = _bool(references.get("along_links", False), "references.along_links")
    link_weight = _number(references.get("link_weight", 1.0), "references.link_weight", minimum=0.0)
    weights, ee_weight = _weights(_table(data.get("weights", {}), "weights"), robot)
    use_limits, qdot_min, qdot_max = _limits(_table(data.get("limits", {}), "limits"), robot)
    magnitudes, labels = _sweep(data.get("sweep"), source)
    posture = _posture(_table(data["posture"], "posture"), robot, q0) if "posture" in data else None
    constraints = None
    if "constraints" in data:
        constraints = _constraints(_table(data["constraints"], "constraints"), dt, link_radius,
                                   link_radii)
        constraints.per_joint("qddot_max", robot.dof)  # one value or one per joint

    return Scenario(name=name, description=description, robot_spec=robot_spec, robot=robot,
                    q0=q0, path=path, duration=duration, dt=dt, tracking_gain=gain,
                    link_radius=link_radius, link_radii=link_radii, obstacles=obstacles,
                    reference_source=source, explicit=explicit, law=law, law_points=law_points,
                    along_links=along_links, link_weight=link_weight, posture=posture,
                    weights=weights,
                    ee_weight=ee_weight, use_velocity_limits=use_limits, qdot_min=qdot_min,
                    qdot_max=qdot_max, sweep_magnitudes=magnitudes, sweep_labels=labels,
                    source_path=source_path, constraints=constraints)


def _initial(table: Mapping[str, Any], robot: Robot) -> FloatArray:
    _check_keys(table, "initial", {"q0", "q0_deg"})
    if ("q0" in table) == ("q0_deg" in table):
        raise InvalidScenario("initial.q0: give exactly one of q0 (rad) and q0_deg (degrees)")
    if "q0" in table:
        q0 = np.array(_vector(table["q0"], "initial.q0", robot.dof))
    else:
        q0 = np.radians(_vector(table["q0_deg"], "initial.q0_deg", robot.dof))
    key = "initial.q0" if "q0" in table else "initial.q0_deg"
    outside = np.flatnonzero((q0 < robot.q_min) | (q0 > robot.q_max))
    if outside.size:
        j = int(outside[0])
        raise InvalidScenario(
            f"{key}[{j}]: {q0[j]!r} rad is outside the joint limits "
            f"[{robot.q_min[j]!r}, {robot.q_max[j]!r}]")
    q0.setflags(write=False)
    return q0


def _path(table: Mapping[str, Any], robot: Robot, duration: float, q0: FloatArray) -> Trajectory:
    _check_keys(table, "path", {"waypoints", "times", "time_law"}, ("waypoints",))
    law = _text(table.get("time_law", "quintic"), "path.time_law")
    if law not in TIME_LAWS:
        raise InvalidScenario(f"path.time_law: unknown law {law!r} (known: {', '.join(TIME_LAWS)})")
    points = table["waypoints"]
    if isinstance(points, (str, bytes)) or not isinstance(points, Sequence) or not points:
        raise InvalidScenario(f"path.waypoints: expected a non-empty list of points, got {points!r}")
    start = np.asarray(robot.ee_pose(q0), dtype=np.float64)
    if start.size != robot.ee_task_size:
        raise InvalidScenario(
            f"robot.ee_task: a {robot.ee_task_size}-row task whose pose has {start.size} values "
            f"(a tool-axis task) cannot follow a scenario path yet; use \"position\" or \"pose\" "
            f"here, and the tool-axis task through the API or the server")
    for i, point in enumerate(points[1:], start=1):
        if isinstance(point, str):
            raise InvalidScenario(f"path.waypoints[{i}]: {point!r}: only the first waypoint may be "
                                  f"{START_WAYPOINT!r} (the end-effector at q0)")
    if isinstance(points[0], str):
        if points[0] != START_WAYPOINT:
            raise InvalidScenario(f"path.waypoints[0]: expected a point or {START_WAYPOINT!r} "
                                  f"(the end-effector at q0), got {points[0]!r}")
        first = start
    else:
        first = _vector(points[0], "path.waypoints[0]", robot.ee_task_size)
        _check_start(first, start, robot)
    waypoints = np.array([first] + [_vector(p, f"path.waypoints[{i}]", robot.ee_task_size)
                                    for i, p in enumerate(points[1:], start=1)])
    times = None
    if "times" in table:
        times = _vector(table["times"], "path.times", len(points))
    trajectory = Trajectory.through(waypoints, times, duration=duration)
    if trajectory.end_time > duration + 1e-9:
        raise InvalidScenario(
            f"path.times: the last waypoint time {trajectory.end_time!r} s is after "
            f"duration = {duration!r} s")
    return trajectory


def _posture(table: Mapping[str, Any], robot: Robot, q0: FloatArray) -> Posture:
    """``[posture]``: ``q_nominal`` (rad, or ``"start"`` = q0) or ``q_nominal_deg``, ``weight``,
    ``gain`` (1/s)."""
    _check_keys(table, "posture", {"q_nominal", "q_nominal_deg", "weight", "gain"})
    if ("q_nominal" in table) == ("q_nominal_deg" in table):
        raise InvalidScenario("posture.q_nominal: give exactly one of q_nominal (rad, or \"start\" "
                              "for q0) and q_nominal_deg (degrees)")
    if "q_nominal_deg" in table:
        nominal = np.radians(_vector(table["q_nominal_deg"], "posture.q_nominal_deg", robot.dof))
    elif table["q_nominal"] == START_WAYPOINT:
        nominal = np.array(q0)
    else:
        nominal = np.array(_vector(table["q_nominal"], "posture.q_nominal", robot.dof))
    return Posture(nominal, _number(table.get("weight", DEFAULT_WEIGHT), "posture.weight",
                                    minimum=0.0),
                   _number(table.get("gain", DEFAULT_GAIN), "posture.gain", minimum=0.0))


def _check_start(first: FloatArray, start: FloatArray, robot: Robot) -> None:
    """A first waypoint must be where the end-effector is at ``q0``: within
    :data:`START_TOLERANCE_M` (position rows, m) and :data:`START_TOLERANCE_RAD` (rotation rows)."""
    dim = robot.workspace_dim
    gap = float(np.linalg.norm(first[:dim] - start[:dim]))
    turn = float(np.linalg.norm(first[dim:] - start[dim:])) if first.size > dim else 0.0
    if gap > START_TOLERANCE_M or turn > START_TOLERANCE_RAD:
        where = ", ".join(f"{v:.6g}" for v in start)
        detail = f"{gap * 1e3:.3g} mm" + (f" and {turn:.3g} rad" if first.size > dim else "")
        raise InvalidScenario(
            f"path.waypoints[0]: is {detail} from the end-effector at q0, which is at [{where}] "
            f"(the tolerance is {START_TOLERANCE_M * 1e3:g} mm): write \"start\" for that point, "
            f"or fix initial.q0")


def _obstacles(value: Any, robot: Robot) -> tuple[Obstacle, ...]:
    if isinstance(value, (Mapping, str, bytes)) or not isinstance(value, Sequence):
        raise InvalidScenario(f"obstacles: expected an array of tables ([[obstacles]]), got {value!r}")
    obstacles: list[Obstacle] = []
    seen: set[str] = set()
    for index, entry in enumerate(value):
        key = f"obstacles[{index}]"
        entry = _table(entry, key)
        kind = entry.get("kind")
        if kind not in _OBSTACLE_KEYS:
            raise InvalidScenario(
                f"{key}.kind: unknown kind {kind!r} (known: {', '.join(_OBSTACLE_KEYS)})")
        required, optional = _OBSTACLE_KEYS[kind]
        _check_keys(entry, key, required | optional, sorted(required))
        obstacle_id = _text(entry.get("id", f"{kind}{index}"), f"{key}.id")
        if obstacle_id in seen:
            raise InvalidScenario(f"{key}.id: duplicate obstacle id {obstacle_id!r}")
        seen.add(obstacle_id)
        common: dict[str, Any] = dict(
            radius=_number(entry["radius"], f"{key}.radius", minimum=0.0), id=obstacle_id,
            flexible=_bool(entry.get("flexible", False), f"{key}.flexible"),
            max_impact_speed=_number(entry.get("max_impact_speed", 0.0), f"{key}.max_impact_speed",
                                     minimum=0.0))
        dim = robot.workspace_dim
        try:
            if kind == "circle":
                obstacle: Obstacle = Circle(_vector(entry["center"], f"{key}.center", 2), **common)
            elif kind == "sphere":
                obstacle = Sphere(_vector(entry["center"], f"{key}.center", 3), **common)
            elif kind == "point_cloud":
                obstacle = PointCloud(entry["points"], label=_text(entry.get("label", ""),
                                                                   f"{key}.label"), **common)
            else:
                obstacle = Capsule(_vector(entry["a"], f"{key}.a", dim),
                                   _vector(entry["b"], f"{key}.b", dim), **common)
        except InvalidScenario as exc:
            raise InvalidScenario(f"{key}: {exc}") from None
        if obstacle.dim != dim:
            raise InvalidScenario(
                f"{key}.kind: a {kind} is {obstacle.dim}-D but robot {robot.name!r} works in {dim}-D")
        obstacles.append(obstacle)
    return tuple(obstacles)


def parse_obstacles(value: Any, robot: Robot) -> tuple[Obstacle, ...]:
    """The obstacles of an ``[[obstacles]]`` array (the file format above) for ``robot``."""
    return _obstacles(value, robot)


def obstacle_table(obstacle: Obstacle) -> dict[str, Any]:
    """One ``[[obstacles]]`` entry of the file format for ``obstacle``: the inverse of
    :func:`parse_obstacles` (lists of floats, JSON- and TOML-ready)."""
    table: dict[str, Any] = {"id": obstacle.id, "radius": float(obstacle.radius),
                             "flexible": bool(obstacle.flexible),
                             "max_impact_speed": float(obstacle.max_impact_speed)}
    if isinstance(obstacle, Capsule):
        table.update(kind="capsule", a=obstacle.a.tolist(), b=obstacle.b.tolist())
    elif isinstance(obstacle, PointCloud):
        table.update(kind="point_cloud", points=obstacle.points.tolist(), label=obstacle.label)
    else:
        table.update(kind="circle" if isinstance(obstacle, Circle) else "sphere",
                     center=obstacle.center.tolist())
    return table


def scene_table(scenario: Scenario) -> dict[str, Any]:
    """What a viewer needs to redraw a run of ``scenario`` without its file: ``robot`` (the
    ``[robot]`` table, relative file paths, ``path``, ``srdf`` and ``package_dirs``, made
    absolute), ``link_radius`` (m), ``obstacles`` (``[[obstacles]]`` entries) and the end-effector
    ``path`` waypoints (m)."""
    robot = dict(scenario.robot_spec)
    source_path = scenario.source_path
    if source_path is not None:
        def absolute(value: Any) -> str:
            path = Path(str(value)).expanduser()
            return str(path if path.is_absolute() else (source_path.parent / path).resolve())

        for key in ("path", "srdf"):
            if key in robot:
                robot[key] = absolute(robot[key])
        if isinstance(robot.get("package_dirs"), list):
            robot["package_dirs"] = [absolute(folder) for folder in robot["package_dirs"]]
    return {"robot": robot, "link_radius": scenario.link_radius,
            "obstacles": [obstacle_table(o) for o in scenario.obstacles],
            "waypoints": np.asarray(scenario.path.waypoints, dtype=np.float64).tolist()}


def _references(table: Mapping[str, Any], robot: Robot):
    source = _text(table.get("source", "none"), "references.source")
    if source not in REFERENCE_SOURCES:
        raise InvalidScenario(
            f"references.source: unknown source {source!r} (known: {', '.join(REFERENCE_SOURCES)})")
    referencable = referencable_points(robot)
    if source == "none":
        _check_keys(table, "references", {"source"})
        return source, {}, None, ()
    if source == "explicit":
        _check_keys(table, "references", {"source", "points"}, ("points",))
        points = _table(table["points"], "references.points")
        explicit: dict[str, ExplicitReference] = {}
        for point, entry in points.items():
            key = f"references.points.{point}"
            _check_point(point, key, robot, referencable)
            entry = _table(entry, key)
            _check_keys(entry, key, {"direction", "magnitude"}, ("direction", "magnitude"))
            direction = _vector(entry["direction"], f"{key}.direction", robot.workspace_dim)
            magnitude = _number(entry["magnitude"], f"{key}.magnitude", minimum=0.0)
            if magnitude > 0.0 and not np.linalg.norm(direction) > 0.0:
                raise InvalidScenario(f"{key}.direction: zero vector with a non-zero magnitude")
            explicit[point] = ExplicitReference(direction, magnitude)
        return source, explicit, None, ()
    _check_keys(table, "references", {"source", "points"} | _LAW_KEYS,
                ("d_influence", "d_safe", "v_max"))
    law = ReferenceLaw(d_influence=table["d_influence"], d_safe=table["d_safe"],
                       v_max=table["v_max"], profile=table.get("profile", "linear"),
                       point_speed_limits=_table(table.get("point_speed_limits", {}),
                                                 "references.point_speed_limits"))
    for point in dict(law.point_speed_limits):
        _check_point(point, f"references.point_speed_limits.{point}", robot, referencable)
    if "points" in table:
        value = table["points"]
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise InvalidScenario(f"references.points: expected a list of point names, got {value!r}")
        law_points = tuple(_text(p, f"references.points[{i}]") for i, p in enumerate(value))
        for i, point in enumerate(law_points):
            _check_point(point, f"references.points[{i}]", robot, referencable)
    else:
        law_points = tuple(referencable)
    return source, {}, law, law_points


def _check_point(point: str, key: str, robot: Robot, referencable: Sequence[str]) -> None:
    if is_ee_name(robot, point) or (point not in referencable and point in robot.control_points):
        raise InvalidScenario(
            f"{key}: {point!r} is the end-effector, whose velocity is the constraint (the path)")
    if point not in referencable:
        raise InvalidScenario(
            f"{key}: unknown control point {point!r} of robot {robot.name!r} "
            f"(known: {', '.join(referencable)})")


def _weights(table: Mapping[str, Any], robot: Robot) -> tuple[dict[str, float], float]:
    weights: dict[str, float] = {}
    ee_weight = 1.0
    for point, value in table.items():
        key = f"weights.{point}"
        if point not in robot.control_points and not is_ee_name(robot, point):
            raise InvalidScenario(
                f"{key}: unknown control point {point!r} of robot {robot.name!r} "
                f"(known: {', '.join(robot.control_points)})")
        number = _number(value, key, minimum=0.0)
        if is_ee_name(robot, point):
            ee_weight = number
        else:
            weights[point] = number
    return weights, ee_weight


def _limits(table: Mapping[str, Any], robot: Robot):
    _check_keys(table, "limits", {"use_velocity_limits", "qdot_min", "qdot_max"})
    use = _bool(table.get("use_velocity_limits", True), "limits.use_velocity_limits")

    def per_joint(key: str) -> FloatArray | None:
        if key not in table:
            return None
        value = table[key]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return np.full(robot.dof, _number(value, f"limits.{key}"))
        return np.array(_vector(value, f"limits.{key}", robot.dof))

    upper = per_joint("qdot_max")
    lower = per_joint("qdot_min")
    if upper is not None and lower is None:
        lower = -upper
    if lower is not None and upper is None:
        upper = np.array(robot.qdot_max)
    if lower is not None and upper is not None:
        crossed = np.flatnonzero(lower > upper)
        if crossed.size:
            j = int(crossed[0])
            raise InvalidScenario(
                f"limits.qdot_min[{j}]: {lower[j]!r} rad/s is above qdot_max[{j}] = {upper[j]!r}")
        lower.setflags(write=False)
        upper.setflags(write=False)
    return use, lower, upper


def _link_radii(value: Any, robot: Robot) -> Mapping[str, float]:
    """``link_radii``: segment name -> radius (m, >= 0), every name one of the robot's segments."""
    radii = constraint_link_radii(_table(value, "link_radii"))
    known = segment_names(robot)
    for name in radii:
        if name not in known:
            raise InvalidScenario(f"link_radii.{name}: not a link segment of robot {robot.name!r} "
                                  f"(segments: {', '.join(known)})")
    return radii


def _constraints(table: Mapping[str, Any], dt: float, link_radius: float,
                 link_radii: Mapping[str, float]) -> ConstraintOptions:
    """``[constraints]``: the registered limits' options (:mod:`qpredund.limits.registry`) but
    ``dt`` and the radii, which are the scenario's own keys."""
    return options_from_table(table, "constraints", dt=dt, link_radius=link_radius,
                              link_radii=link_radii)


def _sweep(value: Any, source: str) -> tuple[tuple[float, ...], tuple[str, ...]]:
    if value is None:
        return (), ()
    table = _table(value, "sweep")
    _check_keys(table, "sweep", {"reference_magnitudes", "labels"}, ("reference_magnitudes",))
    if source != "explicit":
        raise InvalidScenario(
            f"sweep.reference_magnitudes: needs references.source = \"explicit\", got {source!r}")
    magnitudes = tuple(float(v) for v in _vector(table["reference_magnitudes"],
                                                 "sweep.reference_magnitudes"))
    if not magnitudes:
        raise InvalidScenario("sweep.reference_magnitudes: empty")
    for i, m in enumerate(magnitudes):
        if m < 0.0:
            raise InvalidScenario(f"sweep.reference_magnitudes[{i}]: must be >= 0, got {m!r}")
    if "labels" in table:
        labels_value = table["labels"]
        if isinstance(labels_value, (str, bytes)) or not isinstance(labels_value, Sequence):
            raise InvalidScenario(f"sweep.labels: expected a list of strings, got {labels_value!r}")
        labels = tuple(_text(v, f"sweep.labels[{i}]") for i, v in enumerate(labels_value))
        if len(labels) != len(magnitudes):
            raise InvalidScenario(
                f"sweep.labels: has {len(labels)} labels, expected {len(magnitudes)} "
                f"(one per magnitude)")
    else:
        labels = tuple("abcdefghijklmnopqrstuvwxyz"[i] if i < 26 else str(i)
                       for i in range(len(magnitudes)))
    return magnitudes, labels


__all__ = ["ExplicitReference", "REFERENCE_SOURCES", "Scenario",
           "builtin_names", "builtin_path", "load_scenario", "parse_scenario"]
