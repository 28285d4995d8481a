"""What a physics engine measured over one closed-loop run (no MuJoCo import: traces read anywhere).

Per control step ``k`` (``N`` steps of ``dt``, each ``substeps`` physics steps of ``physics_dt``):

* ``qdot_achieved[k]``: the joint velocities at the end of the period, rad/s (what a driver
  reads back), against the command ``qdot[k]`` held over it: the *tracking error*
  ``e_k = qdot_achieved[k] - qdot[k]``; ``qdot_mean[k] = (q_{k+1} - q_k) / dt``, the period's mean
  velocity (what the kinematic engine assumes equal to the command);
* ``saturated[k, j]``: physics steps of the period at which joint ``j``'s total actuator torque
  (servo and gravity compensation) sat at its limit ``torque_limit[j]`` (N m);
* ``contact_steps[k, o]``: physics steps of the period with at least one MuJoCo contact between
  the arm and obstacle ``o`` (MuJoCo's own contact list, the arm's collision shapes);
  ``impact_speed[k, o]``: the largest approach speed of an arm contact point towards ``o`` along
  the contact normal over those contacts, m/s (NaN: none); ``contact_force[k, o]``: the largest
  normal contact force, N;
* ``distance[k, o]``: the smallest signed distance between an arm geom and ``o``'s geom at state
  ``k`` (MuJoCo's ``mj_geomDistance``, m; negative inside, capped at :data:`DISTANCE_CAP`);
* ``events``: each contact's onset (a pair of arm body and obstacle going from no contact to
  contact), with the approach speed and depth then, and the link model's clearance to that
  obstacle at the same state (what qpredund believed).

Trouble (:meth:`PhysicsRecord.trouble`): any contact with a rigid obstacle, a flexible one hit
faster than its ``max_impact_speed`` (+ :data:`IMPACT_TOLERANCE`), or a tracking error above
``tracking_bound`` (rad/s, any joint, any step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..arrays import FloatArray

#: ``mj_geomDistance`` is asked for distances up to this, m; farther ones read as this value.
DISTANCE_CAP = 1.0
#: A MuJoCo approach speed this much above an obstacle's ``max_impact_speed`` (m/s) is over it.
IMPACT_TOLERANCE = 1e-6


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class ContactEvent:
    """The onset of a contact between an arm body and an obstacle in the physics engine."""

    t: float                  # s, the physics time of the first contact
    step: int                 # the control step k it fell in
    body: str                 # the arm body (URDF link) in contact
    obstacle: str
    kind: str                 # "rigid" or "flexible"
    speed: float              # m/s, approach speed along the contact normal at the onset
    depth: float              # m, penetration at the onset (>= 0)
    model_clearance: float    # m, the link model's clearance to the obstacle at state k
    physics_steps: int = 0    # physics steps until the pair separated (or the run ended)

    def as_dict(self) -> dict[str, Any]:
        return {"t": self.t, "step": self.step, "body": self.body, "obstacle": self.obstacle,
                "kind": self.kind, "speed_mps": self.speed, "depth_m": self.depth,
                "model_clearance_m": _finite(self.model_clearance),
                "physics_steps": self.physics_steps}


@dataclass(eq=False)
class PhysicsRecord:
    """One run's physics measurements (module docstring). Arrays: steps (N) or states (N+1)."""

    engine: str
    model: str                         # which arm model the engine used, in words
    physics_dt: float                  # s
    substeps: int                      # physics steps per control period
    flexible_contacts: str             # how flexible obstacles push back: "sensor" or "soft"
    joint_names: tuple[str, ...]
    servo_gain: FloatArray             # (dof,) kv, N m s/rad
    armature: FloatArray               # (dof,) kg m^2
    damping: FloatArray                # (dof,) N m s/rad
    torque_limit: FloatArray           # (dof,) N m
    obstacle_ids: tuple[str, ...]
    obstacle_flexible: tuple[bool, ...]
    impact_limits: FloatArray          # (O,) m/s, 0 for rigid obstacles
    qdot: FloatArray                   # (N, dof) rad/s, the commands
    qdot_achieved: FloatArray          # (N, dof) rad/s, at each period's end
    qdot_mean: FloatArray              # (N, dof) rad/s, (q_{k+1} - q_k) / dt
    saturated: np.ndarray              # (N, dof) int, physics steps at the torque limit
    contact_steps: np.ndarray          # (N, O) int, physics steps in contact
    impact_speed: FloatArray           # (N, O) m/s, NaN without contact
    contact_force: FloatArray          # (N, O) N, 0 without contact
    distance: FloatArray               # (N+1, O) m
    tracking_bound: float              # rad/s
    events: list[ContactEvent] = field(default_factory=list)

    # -- summaries --------------------------------------------------------------------------------

    @property
    def tracking_error(self) -> FloatArray:
        """(N, dof) rad/s: ``qdot_achieved - qdot``."""
        return self.qdot_achieved - self.qdot

    @property
    def max_tracking_error(self) -> float:
        """``max_{k, j} |e_kj|``, rad/s."""
        return float(np.max(np.abs(self.tracking_error), initial=0.0))

    @property
    def rms_tracking_error(self) -> float:
        """``sqrt(mean_{k, j} e_kj^2)``, rad/s."""
        error = self.tracking_error
        return float(np.sqrt(np.mean(error ** 2))) if error.size else 0.0

    def worst_tracking(self) -> tuple[int, str] | None:
        """``(step, joint)`` of the largest tracking error (``None`` for an empty run)."""
        error = np.abs(self.tracking_error)
        if not error.size:
            return None
        k, j = np.unravel_index(int(np.argmax(error)), error.shape)
        return int(k), self.joint_names[int(j)]

    @property
    def max_mean_velocity_error(self) -> float:
        """``max |(q_{k+1} - q_k)/dt - qd_k|``, rad/s: the period's mean against the command."""
        return float(np.max(np.abs(self.qdot_mean - self.qdot), initial=0.0))

    @property
    def rms_mean_velocity_error(self) -> float:
        error = self.qdot_mean - self.qdot
        return float(np.sqrt(np.mean(error ** 2))) if error.size else 0.0

    @property
    def saturated_steps(self) -> int:
        """Control steps with some joint at its torque limit in some physics step."""
        return int(np.sum(np.any(self.saturated > 0, axis=1))) if self.saturated.size else 0

    def saturated_joints(self) -> dict[str, int]:
        """Joint -> control steps at its torque limit (joints that never were left out)."""
        counts = np.sum(self.saturated > 0, axis=0) if self.saturated.size else []
        return {name: int(c) for name, c in zip(self.joint_names, counts) if c}

    def contacts(self) -> dict[str, int]:
        """Obstacle id -> physics steps with an arm contact (MuJoCo's count)."""
        return {o: int(np.sum(self.contact_steps[:, i])) for i, o in enumerate(self.obstacle_ids)}

    def contact_events(self) -> dict[str, int]:
        """Obstacle id -> contact onsets (arm body and obstacle coming into contact)."""
        counts = {o: 0 for o in self.obstacle_ids}
        for event in self.events:
            counts[event.obstacle] += 1
        return counts

    @property
    def rigid_contact_steps(self) -> int:
        """Physics steps in contact with rigid obstacles, summed over them."""
        rigid = ~np.array(self.obstacle_flexible, dtype=bool)
        return int(np.sum(self.contact_steps[:, rigid])) if rigid.any() else 0

    def max_impact_speeds(self) -> dict[str, float | None]:
        """Obstacle id -> the largest approach speed at a contact, m/s (``None``: no contact)."""
        found: dict[str, float | None] = {}
        for i, o in enumerate(self.obstacle_ids):
            values = self.impact_speed[:, i][np.isfinite(self.impact_speed[:, i])]
            found[o] = float(np.max(values)) if values.size else None
        return found

    @property
    def max_flexible_impact_speed(self) -> float | None:
        """The largest approach speed at a contact with a flexible obstacle, m/s."""
        flexible = np.array(self.obstacle_flexible, dtype=bool)
        if not flexible.any():
            return None
        values = self.impact_speed[:, flexible]
        values = values[np.isfinite(values)]
        return float(np.max(values)) if values.size else None

    @property
    def impacts_over_limit(self) -> int:
        """(step, flexible obstacle) pairs whose approach speed at a contact exceeds the limit."""
        flexible = np.array(self.obstacle_flexible, dtype=bool)
        speeds = np.nan_to_num(self.impact_speed, nan=-np.inf)
        over = (speeds > self.impact_limits[None, :] + IMPACT_TOLERANCE) & flexible[None, :]
        return int(np.sum(over))

    def min_distances(self) -> dict[str, float]:
        """Obstacle id -> the smallest MuJoCo distance over the run, m."""
        return {o: float(np.min(self.distance[:, i])) for i, o in enumerate(self.obstacle_ids)}

    def min_distance(self, *, rigid_only: bool = False) -> float | None:
        """The smallest MuJoCo distance to any (rigid) obstacle over the run, m."""
        mask = np.ones(len(self.obstacle_ids), dtype=bool)
        if rigid_only:
            mask &= ~np.array(self.obstacle_flexible, dtype=bool)
        if not mask.any() or not self.distance.size:
            return None
        return float(np.min(self.distance[:, mask]))

    @property
    def max_contact_force(self) -> float:
        """The largest normal contact force on the arm, N."""
        return float(np.max(self.contact_force, initial=0.0))

    def trouble(self) -> list[str]:
        """Rigid contacts, impacts over their limit and tracking errors above the bound (module
        docstring), as sentences (empty when none)."""
        reasons = []
        rigid = [e for e in self.events if e.kind == "rigid"]
        if rigid:
            first = rigid[0]
            believed = ("" if not math.isfinite(first.model_clearance)
                        else f"; the link model had {first.model_clearance * 1e3:.1f} mm there")
            reasons.append(f"{self.engine}: {self.rigid_contact_steps} physics steps of rigid "
                           f"contact ({first.body} with {first.obstacle} at t = {first.t:.3f} s, "
                           f"{first.depth * 1e3:.1f} mm deep{believed})")
        if self.impacts_over_limit:
            worst = self.max_flexible_impact_speed
            reasons.append(f"{self.engine}: {self.impacts_over_limit} impacts over the limit "
                           f"(up to {worst:.3f} m/s)")
        if self.max_tracking_error > self.tracking_bound:
            where = self.worst_tracking()
            detail = "" if where is None else f" ({where[1]} at step {where[0]})"
            reasons.append(f"{self.engine}: joint velocity tracking error "
                           f"{self.max_tracking_error:.3g} rad/s > {self.tracking_bound:g} rad/s"
                           f"{detail}")
        return reasons

    def summary(self) -> dict[str, Any]:
        """The run's physics numbers, JSON-ready (the ``physics`` key of a trace's summary)."""
        return {
            "engine": self.engine,
            "model": self.model,
            "physics_dt_s": self.physics_dt,
            "substeps": self.substeps,
            "flexible_contacts": self.flexible_contacts,
            "contacts": self.contacts(),
            "contact_events": self.contact_events(),
            "rigid_contact_steps": self.rigid_contact_steps,
            "first_rigid_contact": next((e.as_dict() for e in self.events if e.kind == "rigid"),
                                        None),
            "max_impact_speed_mps": self.max_impact_speeds(),
            "max_flexible_impact_speed_mps": self.max_flexible_impact_speed,
            "impacts_over_limit": self.impacts_over_limit,
            "max_contact_force_n": self.max_contact_force,
            "min_distance_m": self.min_distances(),
            "min_rigid_distance_m": self.min_distance(rigid_only=True),
            "max_tracking_error_rad_s": self.max_tracking_error,
            "rms_tracking_error_rad_s": self.rms_tracking_error,
            "max_tracking_error_per_joint_rad_s": {
                name: float(v) for name, v in zip(
                    self.joint_names, np.max(np.abs(self.tracking_error), axis=0, initial=0.0))},
            "max_mean_velocity_error_rad_s": self.max_mean_velocity_error,
            "rms_mean_velocity_error_rad_s": self.rms_mean_velocity_error,
            "tracking_bound_rad_s": self.tracking_bound,
            "saturated_steps": self.saturated_steps,
            "saturated_joints": self.saturated_joints(),
            "servo": {"joints": list(self.joint_names), "kv": self.servo_gain.tolist(),
                      "armature": self.armature.tolist(), "damping": self.damping.tolist(),
                      "torque_limit": self.torque_limit.tolist()},
            "trouble": self.trouble(),
        }

    def to_dict(self) -> dict[str, Any]:
        """Summary plus every recorded array (lists; NaN as null), for the JSON trace."""
        def rows(values: FloatArray) -> list[list[float | None]]:
            return [[_finite(v) for v in row] for row in np.asarray(values, dtype=np.float64)]

        return {
            "summary": self.summary(),
            "qdot_achieved": self.qdot_achieved.tolist(),
            "qdot_mean": self.qdot_mean.tolist(),
            "saturated": self.saturated.tolist(),
            "contact_steps": self.contact_steps.tolist(),
            "impact_speed": rows(self.impact_speed),
            "contact_force": self.contact_force.tolist(),
            "distance": self.distance.tolist(),
            "events": [e.as_dict() for e in self.events],
        }
