"""The MuJoCo model of a scene: the arm from its URDF and collision shapes, the obstacles as geoms.

Which arm (:func:`physics_source`):

* ``kind = "example-robot-data"``: the package's URDF, with its collision meshes;
* ``kind = "panda"`` (the bundled Panda, kinematics only): example-robot-data's ``panda``, whose
  joints, limits and frames are the same (checked below); its fingers locked open at 0.04 m, as
  the catalog's default;
* ``kind = "urdf"``: the file itself when it has ``<collision>`` shapes (meshes found through
  ``package_dirs`` and relative to the file); a URDF without any (``configs/ur5.urdf``) is run
  as the catalog arm with the same joint names whose kinematics equal it (its *kinematic twin*,
  e.g. example-robot-data's ``ur5``), or refused;
* ``kind = "planar"``: refused, a 2-D arm has no physics model here.

The URDF is prepared before MuJoCo reads it (:func:`prepared_urdf`): ``<visual>`` elements are
dropped (``discardvisual``; the Panda's visual meshes are .dae, which MuJoCo cannot read), mesh
paths made absolute (``strippath="false"``), bodies of fixed joints kept (``fusestatic="false"``:
their names stay those of the URDF's links), and the locked joints (the scene's ``locked_joints``,
and a twin's joints the scene does not have) turned into fixed ones at their positions. A collision
mesh MuJoCo cannot read (not STL, OBJ or MSH), a mesh file that is missing, a joint without an
effort limit, or a URDF MuJoCo refuses is an :class:`~qpredund.errors.InvalidScenario` naming the
scene and the link or joint.

The compiled model is checked against the scene's kinematics: at ``q0`` and
:data:`KINEMATIC_POSTURES` random postures every MuJoCo body named like a frame of the scene's
model must sit where Pinocchio puts that frame (:data:`KINEMATIC_TOLERANCE`), else the scene is
refused naming the body.

The servos (:class:`ServoParameters`, :data:`SERVOS`): one MuJoCo ``velocity`` actuator per
controlled joint, torque ``tau_j = kv_j (qd_cmd_j - qd_j)``, plus gravity compensation
(``gravcomp = 1`` on every body, applied through the actuators: ``actuatorgravcomp``), the sum
clamped at the URDF effort limit (the joint's ``actuatorfrcrange``, the vendor torque limit). The
gain is set per joint from the arm's inertia, ``kv_j = max_q M_jj(q) / T`` (``M`` MuJoCo's joint
space inertia including the armature, the maximum over ``q0`` and the sampled postures, ``T`` the
arm's servo time constant): an unsaturated joint that moved alone would reach a step in its
command with the time constant ``T``. Armature and damping are Menagerie's (0.1 kg m^2, 1 N m s/rad):
with them the torque-limited wrists do not chatter between their limits. Integration:
``implicitfast`` (the velocity servo's damping is implicit), ``physics_dt`` (1 ms) steps, an
integer number per control period.

The obstacles (:func:`add_obstacles`) are geoms of the world body, compiled with the arm (geoms
moved after compilation never produce contacts): spheres and capsules as they are, a point cloud as
one sphere per point. Arm geoms collide with obstacle geoms only (``contype``/``conaffinity``: no
self contacts, which the kinematic engine does not model either). Rigid obstacles have MuJoCo's
default (stiff) contact. Flexible ones are, as ``flexible``:

* ``"sensor"`` (default): MuJoCo detects their contacts (``margin = -1 m``, ``gap = 1 m``: contacts
  at distance <= 0 are listed but inactive, no force) -- a leaf that gives way;
* ``"soft"``: an active contact, softened (:data:`SOFT_SOLREF`, :data:`SOFT_SOLIMP`: impedance
  0.01, time constant 0.1 s); a fixed sphere still pushes back on a hand inside it (up to 41 N on
  harvest_panda's leaf, docs/mujoco.md), so it is the option, not the default.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..arrays import FloatArray
from ..errors import InvalidScenario
from ..geometry.obstacles import Capsule, Obstacle, PointCloud, Sphere

if TYPE_CHECKING:
    import mujoco

    from ..scenario import Scenario

#: Mesh formats MuJoCo reads (its ``<mesh file>`` extensions).
MESH_FORMATS = (".stl", ".obj", ".msh")
#: Random postures (and ``q0``) at which MuJoCo's bodies are compared with the scene's frames.
KINEMATIC_POSTURES = 5
#: Largest position (m) and rotation-matrix (1) difference of a body from the scene's frame.
KINEMATIC_TOLERANCE = 1e-6
#: Postures sampled (besides ``q0``) for the servo gains' largest ``M_jj``.
INERTIA_POSTURES = 20
#: Flexible obstacles as soft contacts: MuJoCo's solref (time constant s, damping ratio) and
#: solimp (impedance 0.01 at any depth, where MuJoCo's default is 0.9-0.95).
SOFT_SOLREF = (0.1, 1.0)
SOFT_SOLIMP = (0.01, 0.01, 0.001, 0.5, 2.0)
#: Flexible obstacles as sensors: contacts detected at distance <= margin + gap = 0, active
#: (with force) only below margin = -1 m, which no arm reaches.
SENSOR_MARGIN, SENSOR_GAP = -1.0, 1.0
#: How flexible obstacles push back (``flexible``).
FLEXIBLE_MODES = ("sensor", "soft")
#: Geom names of obstacles: this prefix and the obstacle's id (``/<index>`` per cloud point).
OBSTACLE_PREFIX = "obstacle/"


@dataclass(frozen=True)
class ServoParameters:
    """A joint velocity servo (module docstring): ``kv_j = max M_jj / time_constant``.

    Attributes:
        time_constant: ``T``, s.
        armature: added to every joint's inertia, kg m^2 (motor and gear).
        damping: viscous joint friction, N m s/rad.
    """

    time_constant: float = 0.005
    armature: float = 0.1
    damping: float = 1.0

    def __post_init__(self) -> None:
        for name in ("time_constant", "armature", "damping"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0.0 \
                    or (name == "time_constant" and value <= 0.0):
                raise InvalidScenario(f"servo.{name}: must be a finite number "
                                      f"{'> 0' if name == 'time_constant' else '>= 0'}, got {value!r}")


#: The servos per arm (catalog model, or ``"panda"`` for the bundled one); others get
#: :data:`DEFAULT_SERVO`. The same values for each so far: Menagerie's armature and damping for
#: the Panda and the UR5e, a 5 ms time constant (docs/mujoco.md: the gains they give, and the
#: 2 ms physics step at which they oscillated).
DEFAULT_SERVO = ServoParameters()
SERVOS: dict[str, ServoParameters] = {
    "panda": ServoParameters(0.005, 0.1, 1.0),
    "ur5": ServoParameters(0.005, 0.1, 1.0), "ur5_limited": ServoParameters(0.005, 0.1, 1.0),
    "ur10": ServoParameters(0.005, 0.1, 1.0), "ur10_limited": ServoParameters(0.005, 0.1, 1.0),
}


@dataclass(frozen=True)
class PhysicsSource:
    """The URDF MuJoCo reads for a scene's arm, and why that one."""

    urdf: Path
    package_dirs: tuple[Path, ...]
    locked: Mapping[str, float]        # joint -> position (m or rad), made fixed
    description: str                   # which model, in words (for the report)
    arm: str                           # key of SERVOS


@dataclass(eq=False)
class PhysicsModel:
    """A compiled MuJoCo model of a scene and the maps between it and the scene's arm."""

    model: mujoco.MjModel
    source: PhysicsSource
    servo: ServoParameters
    joint_names: tuple[str, ...]
    qpos_index: np.ndarray             # (dof,) qpos address of each controlled joint
    dof_index: np.ndarray              # (dof,) qvel/qfrc address
    actuators: np.ndarray              # (dof,) actuator ids
    kv: FloatArray                     # (dof,) N m s/rad
    torque_limit: FloatArray           # (dof,) N m
    arm_geoms: np.ndarray              # geoms on moving arm bodies
    geom_obstacle: np.ndarray          # (ngeom,) obstacle index of a geom, -1 for arm geoms
    obstacle_geoms: tuple[np.ndarray, ...] = field(default_factory=tuple)  # per obstacle


def _scene(scenario: Scenario) -> str:
    return f"scene {scenario.name!r}"


# -- which URDF ------------------------------------------------------------------------------------


def _locks(defaults: Mapping[str, float], scenario: Scenario) -> dict[str, float]:
    """The joints to fix: the catalog's defaults for the joints the scene does not control, and
    the scene's own locked joints."""
    controlled = set(scenario.robot.joint_names)
    return {**{k: v for k, v in defaults.items() if k not in controlled},
            **dict(getattr(scenario.robot, "locked_joints", {}) or {})}


def physics_source(scenario: Scenario) -> PhysicsSource:
    """The URDF of the scene's arm MuJoCo runs (module docstring), or InvalidScenario naming it."""
    from ..robots.catalog import ARMS, load_package_arm

    spec = dict(scenario.robot_spec)
    kind = spec.get("kind")
    robot = scenario.robot
    if kind == "planar" or robot.workspace_dim != 3:
        raise InvalidScenario(
            f"{_scene(scenario)}: robot kind {kind!r} is a {robot.workspace_dim}-D arm: MuJoCo "
            f"runs 3-D arms from a URDF only (run this scene with --engine kinematic)")
    if kind == "example-robot-data":
        model = str(spec["model"])
        loaded = load_package_arm(model)
        return PhysicsSource(Path(loaded.urdf_path).resolve(), (),
                             _locks(ARMS[model].locked_joints, scenario),
                             f"example-robot-data {model} ({Path(loaded.urdf_path).name}, its "
                             f"collision shapes)", model)
    if kind == "panda":
        loaded = load_package_arm("panda")
        return PhysicsSource(Path(loaded.urdf_path).resolve(), (),
                             _locks(ARMS["panda"].locked_joints, scenario),
                             f"example-robot-data panda ({Path(loaded.urdf_path).name}, collision "
                             f"meshes; the scene's bundled Panda URDF is kinematics only), fingers "
                             f"locked at {ARMS['panda'].locked_joints['panda_finger_joint1']:g} m",
                             "panda")
    if kind == "urdf":
        path = Path(str(spec["path"])).expanduser()
        if not path.is_absolute() and scenario.source_path is not None:
            path = scenario.source_path.parent / path
        path = path.resolve()
        base = path.parent
        dirs = tuple((base / str(d)).resolve() for d in spec.get("package_dirs", []) or [])
        root = _parse(path, scenario)
        if root.find(".//collision") is not None:
            return PhysicsSource(path, dirs, _locks({}, scenario),
                                 f"{path.name} (its collision shapes)",
                                 str(root.get("name", "")))
        twin = _kinematic_twin(scenario)
        if twin is None:
            raise InvalidScenario(
                f"{_scene(scenario)}: {path.name} has no <collision> shapes, so MuJoCo would see no "
                f"contact, and no arm of the catalog ({', '.join(ARMS)}) has its joints and "
                f"kinematics: add the arm's collision geometry to the URDF")
        loaded = load_package_arm(twin)
        return PhysicsSource(Path(loaded.urdf_path).resolve(), (),
                             _locks(ARMS[twin].locked_joints, scenario),
                             f"example-robot-data {twin} ({Path(loaded.urdf_path).name}, collision "
                             f"meshes): the kinematic twin of {path.name}, which has no collision "
                             f"shapes", twin)
    raise InvalidScenario(f"{_scene(scenario)}: robot kind {kind!r} has no MuJoCo model")


def _kinematic_twin(scenario: Scenario) -> str | None:
    """The first catalog arm with the scene's joint names whose joint placements equal the
    scene's model at :data:`KINEMATIC_POSTURES` postures (``None``: none)."""
    import pinocchio as pin

    from ..robots.catalog import ARMS, load_package_arm

    robot = scenario.robot
    ours = getattr(robot, "model", None)
    if ours is None:
        return None
    names = list(ours.names)
    rng = np.random.default_rng(0)
    for arm in ARMS:
        try:
            theirs = load_package_arm(arm).model
        except InvalidScenario:
            return None                                    # the robots extra is not installed
        if list(theirs.names)[:len(names)] != names:
            continue
        ours_data, their_data = ours.createData(), theirs.createData()
        same = True
        for _ in range(KINEMATIC_POSTURES):
            q = rng.uniform(-math.pi, math.pi, ours.nq)
            q_theirs = pin.neutral(theirs)
            q_theirs[:ours.nq] = q
            pin.forwardKinematics(ours, ours_data, q)
            pin.forwardKinematics(theirs, their_data, q_theirs)
            for j in range(1, ours.njoints):
                gap = ours_data.oMi[j].inverse() * their_data.oMi[j]
                if (np.linalg.norm(gap.translation) > KINEMATIC_TOLERANCE
                        or np.linalg.norm(gap.rotation - np.eye(3)) > KINEMATIC_TOLERANCE):
                    same = False
        if same:
            return arm
    return None


# -- the URDF MuJoCo reads --------------------------------------------------------------------------


def _parse(path: Path, scenario: Scenario) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InvalidScenario(f"{_scene(scenario)}: cannot read the URDF {str(path)!r} "
                              f"({exc})") from None


def _floats(text: str | None, count: int, default: float = 0.0) -> FloatArray:
    if text is None:
        return np.full(count, default)
    return np.array([float(v) for v in text.split()], dtype=np.float64)


def _resolve_mesh(filename: str, urdf: Path, dirs: Sequence[Path]) -> Path | None:
    """The file a URDF mesh name refers to (``package://``, ``file://``, relative or absolute)."""
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        candidates = [ancestor / rest for ancestor in urdf.parents if ancestor.name == package]
        candidates += [d / package / rest for d in dirs] + [d / rest for d in dirs]
    else:
        path = Path(filename).expanduser()
        candidates = [path if path.is_absolute() else urdf.parent / path]
    return next((c.resolve() for c in candidates if c.is_file()), None)


def _lock(joint: ET.Element, value: float) -> None:
    """Make ``joint`` fixed at ``value`` (rad or m): its motion folded into its origin."""
    import pinocchio as pin

    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = _floats(origin.get("xyz"), 3)
    rotation = pin.rpy.rpyToMatrix(_floats(origin.get("rpy"), 3))
    axis_element = joint.find("axis")
    axis = _floats(None if axis_element is None else axis_element.get("xyz"), 3, 0.0)
    if axis_element is None:
        axis = np.array([1.0, 0.0, 0.0])
    axis = axis / np.linalg.norm(axis)
    if joint.get("type") == "prismatic":
        xyz = xyz + rotation @ axis * value
    else:
        rotation = rotation @ pin.AngleAxis(value, axis).toRotationMatrix()
    origin.set("xyz", " ".join(f"{v:.17g}" for v in xyz))
    origin.set("rpy", " ".join(f"{v:.17g}" for v in pin.rpy.matrixToRpy(rotation)))
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "mimic", "dynamics", "calibration", "safety_controller"):
        for child in joint.findall(tag):
            joint.remove(child)


def prepared_urdf(source: PhysicsSource, scenario: Scenario
                  ) -> tuple[str, dict[str, float], dict[str, str]]:
    """The URDF text MuJoCo reads (module docstring), each controlled joint's effort limit
    (N m or N) and the link of each collision mesh file (absolute path -> link name).

    Raises:
        InvalidScenario: a collision mesh that is missing or in a format MuJoCo cannot read
            (naming the link), a joint of the URDF that the scene neither controls nor locks, a
            scene joint the URDF lacks, or a controlled joint without an effort limit.
    """
    root = _parse(source.urdf, scenario)
    where = f"{_scene(scenario)}: {source.urdf.name}"
    meshes: dict[str, str] = {}
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        for collision in link.findall("collision"):
            for mesh in collision.iter("mesh"):
                name = mesh.get("filename", "")
                found = _resolve_mesh(name, source.urdf, source.package_dirs)
                if found is None:
                    raise InvalidScenario(f"{where}: link {link.get('name')!r}: collision mesh "
                                          f"{name!r} not found")
                if found.suffix.lower() not in MESH_FORMATS:
                    raise InvalidScenario(
                        f"{where}: link {link.get('name')!r}: collision mesh {found.name!r} is a "
                        f"{found.suffix} file, which MuJoCo cannot read (it reads "
                        f"{', '.join(f[1:].upper() for f in MESH_FORMATS)}): convert it")
                mesh.set("filename", str(found))
                meshes[str(found)] = str(link.get("name"))
    controlled = set(scenario.robot.joint_names)
    efforts: dict[str, float] = {}
    present = set()
    for joint in root.iter("joint"):
        name = str(joint.get("name"))
        if joint.get("type") in (None, "fixed"):
            continue
        present.add(name)
        if name in source.locked:
            _lock(joint, float(source.locked[name]))
            continue
        if name not in controlled:
            raise InvalidScenario(f"{where}: joint {name!r} is neither a joint of the scene's arm "
                                  f"nor locked (give it in robot.locked_joints)")
        limit = joint.find("limit")
        effort = None if limit is None else limit.get("effort")
        value = float(effort) if effort is not None else 0.0
        if not (math.isfinite(value) and value > 0.0):
            raise InvalidScenario(
                f"{where}: joint {name!r} has no torque limit (<limit effort=...> is "
                f"{effort!r}): MuJoCo's servos need the vendor's effort limits")
        efforts[name] = value
    missing = sorted(controlled - present)
    if missing:
        raise InvalidScenario(f"{where}: has no joint {missing[0]!r} of the scene's arm")
    for old in root.findall("mujoco"):
        root.remove(old)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", discardvisual="true", strippath="false",
                  fusestatic="false", angle="radian")
    return ET.tostring(root, encoding="unicode"), efforts, meshes


# -- the model ---------------------------------------------------------------------------------------


def add_obstacles(spec: mujoco.MjSpec, obstacles: Sequence[Obstacle], flexible: str
                  ) -> list[list[str]]:
    """The obstacles as world geoms (module docstring); the geom names of each obstacle."""
    import mujoco

    names: list[list[str]] = []
    for obstacle in obstacles:
        shapes: list[tuple[str, dict[str, Any]]] = []
        base = OBSTACLE_PREFIX + obstacle.id
        if isinstance(obstacle, PointCloud):
            shapes = [(f"{base}/{i}", {"type": mujoco.mjtGeom.mjGEOM_SPHERE, "pos": point})
                      for i, point in enumerate(np.asarray(obstacle.points, dtype=np.float64))]
        elif isinstance(obstacle, Capsule) and float(np.linalg.norm(obstacle.b - obstacle.a)) > 1e-12:
            shapes = [(base, {"type": mujoco.mjtGeom.mjGEOM_CAPSULE,
                              "fromto": np.concatenate([obstacle.a, obstacle.b])})]
        elif isinstance(obstacle, (Sphere, Capsule)):
            shapes = [(base, {"type": mujoco.mjtGeom.mjGEOM_SPHERE,
                              "pos": np.asarray(obstacle.core()[0], dtype=np.float64)})]
        else:
            raise InvalidScenario(f"obstacle {obstacle.id!r}: a {obstacle.dim}-D obstacle has no "
                                  f"MuJoCo geom")
        for name, placement in shapes:
            geom = spec.worldbody.add_geom()
            geom.name = name
            geom.type = placement["type"]
            if "fromto" in placement:
                geom.fromto = placement["fromto"]
            else:
                geom.pos = placement["pos"]
            geom.size = [float(obstacle.radius), 0.0, 0.0]
            geom.contype, geom.conaffinity, geom.priority = 0, 1, 1
            if obstacle.flexible and flexible == "sensor":
                geom.margin, geom.gap = SENSOR_MARGIN, SENSOR_GAP
            elif obstacle.flexible:
                geom.solref = list(SOFT_SOLREF)
                geom.solimp = list(SOFT_SOLIMP)
        names.append([name for name, _ in shapes])
    return names


def _refusal(exc: ValueError, scenario: Scenario, source: PhysicsSource, stage: str,
             meshes: Mapping[str, str]) -> InvalidScenario:
    """MuJoCo's error as an InvalidScenario naming the scene (and the link of a mesh it names)."""
    message = " ".join(str(exc).split())
    links = sorted({link for path, link in meshes.items() if path in message})
    where = "" if not links else f" (link {', '.join(repr(link) for link in links)})"
    return InvalidScenario(f"{_scene(scenario)}: MuJoCo cannot {stage} {source.urdf.name}{where} "
                           f"({message})")


def _compile(spec: mujoco.MjSpec, scenario: Scenario, source: PhysicsSource,
             meshes: Mapping[str, str]) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:
        raise _refusal(exc, scenario, source, "compile", meshes) from None


def _postures(model: mujoco.MjModel, q0: FloatArray, qpos_index: np.ndarray, count: int
              ) -> list[FloatArray]:
    """``q0`` and ``count`` random postures within the controlled joints' ranges (+-pi where a
    joint has none)."""
    rng = np.random.default_rng(0)
    joints = [int(np.flatnonzero(model.jnt_qposadr == a)[0]) for a in qpos_index]
    low = np.array([model.jnt_range[j, 0] if model.jnt_limited[j] else -math.pi for j in joints])
    high = np.array([model.jnt_range[j, 1] if model.jnt_limited[j] else math.pi for j in joints])
    return [np.asarray(q0, dtype=np.float64)] + [rng.uniform(low, high) for _ in range(count)]


def build_model(scenario: Scenario, *, flexible: str = "sensor", physics_dt: float = 0.001,
                servo: ServoParameters | None = None) -> PhysicsModel:
    """The compiled MuJoCo model of ``scenario`` (module docstring).

    Raises:
        InvalidScenario: naming the scene, and the link or joint where one is at fault.
    """
    import mujoco

    if flexible not in FLEXIBLE_MODES:
        raise InvalidScenario(f"flexible: unknown mode {flexible!r} (known: "
                              f"{', '.join(FLEXIBLE_MODES)})")
    source = physics_source(scenario)
    servo = servo or SERVOS.get(source.arm, DEFAULT_SERVO)
    text, efforts, meshes = prepared_urdf(source, scenario)
    try:
        spec = mujoco.MjSpec.from_string(text)
    except ValueError as exc:
        raise _refusal(exc, scenario, source, "import", meshes) from None
    spec.option.timestep = physics_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    names = tuple(scenario.robot.joint_names)
    for body in spec.bodies:
        body.gravcomp = 1.0
    for joint in spec.joints:
        joint.armature = servo.armature
        joint.damping = [servo.damping, 0.0, 0.0]
        joint.actgravcomp = 1
        if joint.name in efforts:
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.actfrcrange = [-efforts[joint.name], efforts[joint.name]]
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 1, 0
    obstacle_names = add_obstacles(spec, scenario.obstacles, flexible)

    bare = _compile(spec, scenario, source, meshes)
    qpos_index = np.array([bare.jnt_qposadr[bare.joint(n).id] for n in names], dtype=int)
    dof_index = np.array([bare.jnt_dofadr[bare.joint(n).id] for n in names], dtype=int)
    data = mujoco.MjData(bare)
    inertia = np.zeros((bare.nv, bare.nv))
    largest = np.zeros(len(names))
    for q in _postures(bare, scenario.q0, qpos_index, INERTIA_POSTURES):
        data.qpos[qpos_index] = q
        mujoco.mj_forward(bare, data)
        mujoco.mj_fullM(bare, data, inertia)
        largest = np.maximum(largest, np.diag(inertia)[dof_index])
    kv = largest / servo.time_constant
    for name, gain in zip(names, kv):
        actuator = spec.add_actuator()
        actuator.name = f"servo/{name}"
        actuator.target = name
        actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
        actuator.set_to_velocity(kv=float(gain))
    model = _compile(spec, scenario, source, meshes)
    _check_kinematics(model, scenario, qpos_index, source)

    geom_obstacle = np.full(model.ngeom, -1, dtype=int)
    obstacle_geoms = []
    for index, geoms in enumerate(obstacle_names):
        ids = np.array([model.geom(name).id for name in geoms], dtype=int)
        geom_obstacle[ids] = index
        obstacle_geoms.append(ids)
    moving = np.array([model.body_weldid[model.geom_bodyid[g]] != 0 for g in range(model.ngeom)])
    arm_geoms = np.flatnonzero((geom_obstacle < 0) & moving)
    return PhysicsModel(
        model=model, source=source, servo=servo, joint_names=names, qpos_index=qpos_index,
        dof_index=dof_index,
        actuators=np.array([model.actuator(f"servo/{n}").id for n in names], dtype=int),
        kv=kv, torque_limit=np.array([efforts[n] for n in names], dtype=np.float64),
        arm_geoms=arm_geoms, geom_obstacle=geom_obstacle, obstacle_geoms=tuple(obstacle_geoms))


def _check_kinematics(model: mujoco.MjModel, scenario: Scenario, qpos_index: np.ndarray,
                      source: PhysicsSource) -> None:
    """Every MuJoCo body named like a frame of the scene's model where Pinocchio puts it."""
    import mujoco
    import pinocchio as pin

    robot = scenario.robot
    ours = robot.model  # type: ignore[attr-defined]
    ours_data = ours.createData()
    bodies = [(b, model.body(b).name) for b in range(1, model.nbody)]
    frames = {name: ours.getFrameId(name) for _, name in bodies if ours.existFrame(name)}
    data = mujoco.MjData(model)
    for q in _postures(model, scenario.q0, qpos_index, KINEMATIC_POSTURES):
        data.qpos[:] = model.qpos0
        data.qpos[qpos_index] = q
        mujoco.mj_kinematics(model, data)
        pin.framesForwardKinematics(ours, ours_data, robot.configuration(q))  # type: ignore[attr-defined]
        for body, name in bodies:
            if name not in frames:
                continue
            placement = ours_data.oMf[frames[name]]
            gap = float(np.linalg.norm(data.xpos[body] - placement.translation))
            turn = float(np.linalg.norm(data.xmat[body].reshape(3, 3) - placement.rotation))
            if gap > KINEMATIC_TOLERANCE or turn > KINEMATIC_TOLERANCE:
                raise InvalidScenario(
                    f"{_scene(scenario)}: the MuJoCo model ({source.description}) is not the "
                    f"scene's arm: its body {name!r} is {gap * 1e3:.3g} mm and {turn:.3g} (rotation) "
                    f"from the scene's frame at q = {np.round(q, 3).tolist()}")
