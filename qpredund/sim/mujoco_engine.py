"""MuJoCo as the plant of the closed loop: ``qpredund simulate --engine mujoco``.

The loop is :func:`qpredund.simulation.run_closed_loop` with the same
:class:`~qpredund.servo.Servo` step as the kinematic engine; only the plant differs. At control
step ``k`` the servo reads MuJoCo's joint positions ``q_k`` and answers ``qd_k``; the plant
(:class:`MujocoPlant`) sets every joint velocity servo's command to ``qd_k`` and runs
``substeps = dt / physics_dt`` physics steps (:mod:`.mujoco_model`: velocity servos with gravity
compensation within the URDF torque limits, the arm's collision shapes, the obstacles as geoms);
``q_{k+1}`` is where the arm got to. Per physics step it reads MuJoCo's contact list (arm against
obstacle pairs), the approach speed of each contact point along its normal,

    v_n = -n' (v_o + omega x (p - o))                                              [m/s]

(``n`` the unit normal from the obstacle to the arm, ``(omega, v_o)`` the arm geom's velocity at
its centre ``o``, ``p`` the contact point), the normal contact force, and which joints' total
actuator torque sits at the limit; per control state the smallest ``mj_geomDistance`` between the
arm's geoms and each obstacle's. The run's :class:`~qpredund.sim.record.PhysicsRecord` is the
trace's ``physics``.

Options (:class:`MujocoOptions`): ``physics_dt`` (1 ms), ``flexible`` (``"sensor"`` or
``"soft"``), ``tracking_bound`` (:data:`TRACKING_BOUND`), ``servo`` (a
:class:`~qpredund.sim.mujoco_model.ServoParameters` instead of the arm's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..arrays import FloatArray
from ..errors import InvalidScenario
from .mujoco_model import FLEXIBLE_MODES, PhysicsModel, ServoParameters, build_model
from .record import DISTANCE_CAP, ContactEvent, PhysicsRecord

if TYPE_CHECKING:
    from ..scenario import Scenario

#: pip install line of the optional extra.
EXTRA = "pip install 'qpredund[mujoco]'"
#: Largest joint velocity tracking error (rad/s, any joint, at any control period's end) of a run
#: that "executes its commands": over one 10 ms period it moves a joint 1 mrad off the kinematic
#: prediction, 1 mm at 1 m from the joint, a twentieth of the collision rows' 20 mm safety
#: distance. Above it the run's trouble says so.
TRACKING_BOUND = 0.1
#: A joint whose total actuator torque is within this fraction of its limit is saturated.
SATURATION_FRACTION = 1e-6


@dataclass(frozen=True)
class MujocoOptions:
    """The MuJoCo engine's options (module docstring); validated, errors name the field."""

    physics_dt: float = 0.001
    flexible: str = "sensor"
    tracking_bound: float = TRACKING_BOUND
    servo: ServoParameters | None = None

    def __post_init__(self) -> None:
        for name in ("physics_dt", "tracking_bound"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0.0:
                raise InvalidScenario(f"physics.{name}: must be a finite number > 0, got {value!r}")
        if self.flexible not in FLEXIBLE_MODES:
            raise InvalidScenario(f"physics.flexible: unknown mode {self.flexible!r} "
                                  f"(known: {', '.join(FLEXIBLE_MODES)})")

    def substeps(self, dt: float) -> int:
        """Physics steps per control period ``dt`` (s): ``dt / physics_dt``, an integer."""
        count = round(dt / self.physics_dt)
        if count < 1 or abs(count * self.physics_dt - dt) > 1e-9 * max(dt, 1.0):
            raise InvalidScenario(f"physics.physics_dt: {self.physics_dt!r} s does not divide the "
                                  f"scene's dt = {dt!r} s into whole physics steps")
        return count


def require_mujoco() -> Any:
    """The ``mujoco`` module, or InvalidScenario saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise InvalidScenario(f"engine 'mujoco' needs the package mujoco ({EXTRA})") from None
    return mujoco


def mujoco_plant(scenario: Scenario, options: MujocoOptions | None = None) -> MujocoPlant:
    """The plant of ``scenario`` in MuJoCo (raises InvalidScenario naming the scene)."""
    require_mujoco()
    options = options or MujocoOptions()
    if not isinstance(options, MujocoOptions):
        raise InvalidScenario(f"physics: expected MujocoOptions, got {type(options).__name__}")
    substeps = options.substeps(scenario.dt)
    physics = build_model(scenario, flexible=options.flexible, physics_dt=options.physics_dt,
                          servo=options.servo)
    return MujocoPlant(physics, scenario, options, substeps)


class MujocoPlant:
    """The closed loop's plant in MuJoCo (module docstring)."""

    engine = "mujoco"

    def __init__(self, physics: PhysicsModel, scenario: Scenario, options: MujocoOptions,
                 substeps: int) -> None:
        import mujoco

        self._mj = mujoco
        self.physics = physics
        self.scenario = scenario
        self.options = options
        self.substeps = substeps
        self.model = physics.model
        self.data = mujoco.MjData(self.model)
        model = self.model
        self._body_of_geom = np.array(model.geom_bodyid, dtype=int)
        self._obstacles = scenario.obstacles
        self._flexible = np.array([o.flexible for o in self._obstacles], dtype=bool)
        self._velocity = np.zeros(6)
        self._force = np.zeros(6)
        self._reset_logs()

    def _reset_logs(self) -> None:
        self._achieved: list[FloatArray] = []
        self._mean: list[FloatArray] = []
        self._saturated: list[np.ndarray] = []
        self._contact_steps: list[np.ndarray] = []
        self._impact: list[FloatArray] = []
        self._force_log: list[FloatArray] = []
        self._distance: list[FloatArray] = []
        self._events: list[dict[str, Any]] = []
        self._open: dict[tuple[int, int], dict[str, Any]] = {}
        self._step = 0

    # -- the plant ----------------------------------------------------------------------------

    def start(self, q0: FloatArray) -> None:
        mujoco = self._mj
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.physics.qpos_index] = q0
        mujoco.mj_forward(self.model, self.data)
        self._reset_logs()
        self._distance.append(self._distances())

    def advance(self, qdot: FloatArray, dt: float) -> FloatArray:
        if abs(dt - self.substeps * self.options.physics_dt) > 1e-9 * max(dt, 1.0):
            raise InvalidScenario(f"dt: {dt!r} s is not the {self.substeps} physics steps this "
                                  f"plant was built for")
        mujoco, model, data, physics = self._mj, self.model, self.data, self.physics
        q_before = data.qpos[physics.qpos_index].copy()
        data.ctrl[physics.actuators] = qdot
        n_obstacles = len(self._obstacles)
        contact_steps = np.zeros(n_obstacles, dtype=int)
        impact = np.full(n_obstacles, np.nan)
        force = np.zeros(n_obstacles)
        saturated = np.zeros(len(physics.joint_names), dtype=int)
        limit = physics.torque_limit * (1.0 - SATURATION_FRACTION)
        for _ in range(self.substeps):
            time = float(data.time)
            mujoco.mj_step(model, data)
            saturated += np.abs(data.qfrc_actuator[physics.dof_index]) >= limit
            self._contacts(time, contact_steps, impact, force)
        mujoco.mj_kinematics(model, data)
        q = data.qpos[physics.qpos_index].copy()
        self._achieved.append(data.qvel[physics.dof_index].copy())
        self._mean.append((q - q_before) / dt)
        self._saturated.append(saturated)
        self._contact_steps.append(contact_steps)
        self._impact.append(impact)
        self._force_log.append(force)
        self._distance.append(self._distances())
        self._step += 1
        return q

    def _contacts(self, time: float, contact_steps: np.ndarray, impact: FloatArray,
                  force: FloatArray) -> None:
        """One physics step's arm-obstacle contacts into the period's counts (module docstring).

        ``data.contact`` holds the contacts found at the start of the step just taken (state at
        ``time``)."""
        mujoco, model, data = self._mj, self.model, self.data
        touching: set[tuple[int, int]] = set()
        count = int(data.ncon)
        if count:
            contacts = data.contact
            geoms = np.column_stack([contacts.geom1[:count], contacts.geom2[:count]])
            owner = self.physics.geom_obstacle[geoms]                  # (n, 2), -1 for the arm
            seen = np.zeros(len(self._obstacles), dtype=bool)
            for i in range(count):
                first_is_obstacle = owner[i, 0] >= 0
                obstacle = int(owner[i, 0] if first_is_obstacle else owner[i, 1])
                arm_geom = int(geoms[i, 1] if first_is_obstacle else geoms[i, 0])
                if obstacle < 0 or (owner[i, 0] >= 0 and owner[i, 1] >= 0):
                    continue
                frame = np.asarray(contacts.frame[i][:3])
                # MuJoCo's normal points from geom1 to geom2: make it point from obstacle to arm
                normal = frame if first_is_obstacle else -frame
                mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_GEOM, arm_geom,
                                         self._velocity, 0)
                point = np.asarray(contacts.pos[i])
                velocity = self._velocity[3:] + np.cross(self._velocity[:3],
                                                         point - data.geom_xpos[arm_geom])
                speed = float(-normal @ velocity)
                mujoco.mj_contactForce(model, data, i, self._force)
                seen[obstacle] = True
                impact[obstacle] = speed if math.isnan(impact[obstacle]) else max(impact[obstacle],
                                                                                 speed)
                force[obstacle] = max(force[obstacle], abs(float(self._force[0])))
                key = (int(self._body_of_geom[arm_geom]), obstacle)
                touching.add(key)
                if key not in self._open:
                    self._open[key] = {"t": time, "step": self._step, "body": key[0],
                                       "obstacle": obstacle, "speed": speed,
                                       "depth": max(0.0, -float(contacts.dist[i])), "physics_steps": 0}
                    self._events.append(self._open[key])
            contact_steps += seen
        for key in list(self._open):
            if key in touching:
                self._open[key]["physics_steps"] += 1
            else:
                del self._open[key]

    def _distances(self) -> FloatArray:
        """Per obstacle, the smallest ``mj_geomDistance`` from an arm geom, m (capped)."""
        mujoco, model, data = self._mj, self.model, self.data
        found = np.full(len(self._obstacles), DISTANCE_CAP)
        for index, geoms in enumerate(self.physics.obstacle_geoms):
            for obstacle_geom in geoms:
                for arm_geom in self.physics.arm_geoms:
                    found[index] = min(found[index], mujoco.mj_geomDistance(
                        model, data, int(arm_geom), int(obstacle_geom), DISTANCE_CAP, None))
        return found

    # -- the record ---------------------------------------------------------------------------

    def record(self, qdot: FloatArray, clearance: FloatArray) -> PhysicsRecord:
        physics, model = self.physics, self.model
        steps, dof = qdot.shape
        n_obstacles = len(self._obstacles)

        def stack(rows: list[Any], width: int, dtype: Any = np.float64) -> np.ndarray:
            return np.array(rows, dtype=dtype).reshape(len(rows), width)

        index = {o.id: i for i, o in enumerate(self._obstacles)}
        events = []
        for raw in self._events:
            obstacle = self._obstacles[raw["obstacle"]]
            column = clearance[min(raw["step"], clearance.shape[0] - 1), :,
                                     index[obstacle.id]]
            events.append(ContactEvent(
                t=raw["t"], step=raw["step"], body=model.body(raw["body"]).name,
                obstacle=obstacle.id, kind="flexible" if obstacle.flexible else "rigid",
                speed=raw["speed"], depth=raw["depth"],
                model_clearance=float(np.min(column)) if column.size else math.nan,
                physics_steps=raw["physics_steps"]))
        return PhysicsRecord(
            engine=self.engine, model=physics.source.description,
            physics_dt=self.options.physics_dt, substeps=self.substeps,
            flexible_contacts=self.options.flexible, joint_names=physics.joint_names,
            servo_gain=physics.kv.copy(),
            armature=np.full(dof, physics.servo.armature), damping=np.full(dof, physics.servo.damping),
            torque_limit=physics.torque_limit.copy(),
            obstacle_ids=tuple(o.id for o in self._obstacles),
            obstacle_flexible=tuple(bool(f) for f in self._flexible),
            impact_limits=np.array([o.max_impact_speed for o in self._obstacles], dtype=np.float64),
            qdot=qdot.copy(), qdot_achieved=stack(self._achieved, dof),
            qdot_mean=stack(self._mean, dof), saturated=stack(self._saturated, dof, int),
            contact_steps=stack(self._contact_steps, n_obstacles, int),
            impact_speed=stack(self._impact, n_obstacles),
            contact_force=stack(self._force_log, n_obstacles),
            distance=stack(self._distance, n_obstacles)[:steps + 1],
            tracking_bound=self.options.tracking_bound, events=events)
