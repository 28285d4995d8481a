"""Closed-loop kinematic simulation of a scenario with one method: the paper's Figs. 2-7 experiment.

Step ``k`` (``t_k = k dt``), at the state ``q_k`` and the path clock ``tau_k`` (s, ``tau_0 = 0``):

1. the desired point, velocity ``(x_d, xdot_d) = path(tau_k)`` and the actual ``x_k = ee(q_k)``;
2. the end-effector velocity with closed-loop tracking ``Xd_n = xdot_d + K (x_d - x_k)``;
3. the references ``Xd_i`` (explicit, or from the obstacles at ``q_k``) and the
   :class:`~qpredund.Problem` of cost (3) (:meth:`Scenario.build_problem`);
4. ``qd_k`` from the method's :class:`~qpredund.Controller` (one per run, kept warm); for a QP
   run also Eq. (21) on the *same* problem, for the step-by-step comparison;
5. ``q_{k+1} = q_k + qd_k dt``. That is exact for a joint velocity held over the step, so the only
   tracking error is the controller's linearisation, corrected by ``K`` on the next step;
6. the path clock advances by the step's task scale: ``tau_{k+1} = tau_k + s_k dt``, with
   ``s_k = task_scale`` of the answer (1 unless ``scaled``) and ``s_k = 0`` when it has no ``qd``.

Why step 6 (issue 11): a scaled answer meets ``J_n qd = s Xd_n``, so the whole commanded
end-effector velocity, the path's feed-forward *and* its correction, shrinks by ``s``. With the
clock on wall time the target would run on while the hand moves at ``s`` times its speed: the arm
falls behind, and the correction ``K (x_d - x)`` then cuts the corner towards a target further
along. With the clock scaled too, the target waits for the hand: the arm stays on the path and
arrives later ("approach slowly"). When no step is scaled, ``tau_k = t_k`` and the run is the
wall-clock run.

The run ends when the clock reaches the scenario's ``duration`` (``N = ceil(duration / dt)``
steps when nothing was scaled), and after at most :data:`MAX_DURATION_FACTOR` ``* N`` steps
whatever the clock says (``Trace.path_done`` is then false): an arm stopped by its constraints
does not run for ever.

If a method returns no ``qd`` (status ``singular``, ``infeasible``, ``solver_failed``), the arm is
stopped for that step (``qd = 0``) and the status is recorded.

Recorded for every state ``k = 0 .. N``: ``q``, the clock ``tau_k``, the end-effector position, its
tracking error ``|x_d(tau_k) - x_k|`` (``ee_error``), its *time-lag error* ``|x_d(t_k) - x_k|``
against the nominal-time target (what an arm on wall-clock time would be judged by), its distance
from the path's geometry (the nearest point of the waypoint polyline,
:meth:`~qpredund.trajectory.Trajectory.distance`), and the signed clearance of every link segment to
every obstacle (:func:`~qpredund.geometry.clearances`, exact). For every step: ``qd``, status, solve
time, whole step time (references + problem + solve), whether a velocity bound was active, the task
scale, and for QP runs the difference ``max_j |qd_j - qd21_j|`` (rad/s) against Eq. (21) on the
same state. Summaries add the largest command jump ``max_k max_j |qd_k - qd_{k-1}|`` (rad/s,
``qd_{-1} = 0``: the arm starts at rest), the run's length and whether the path was done.

Contacts, checked at every state (and the step that led to it):

* rigid obstacle: clearance ``<= 0``;
* flexible obstacle: clearance ``<= 0`` *and* the approach speed of the step that led there,
  ``(c_{k-1} - c_k) / dt`` (m/s), above its ``max_impact_speed`` (the paper's extended workspace:
  brushing slowly is allowed).

Contacts between samples (a link passing through an obstacle within one step) are not detected;
at the default ``dt`` a link moves a few cm per step, less than the obstacles' sizes.

Constraints (opt-in, the scenario's ``[constraints]``): a local QP run adds the rows of its
limits (:mod:`qpredund.limits`) to every step (:class:`~qpredund.servo.Servo`), at ``q_k`` with the
previous step's command as ``qdot_previous`` (zeros at ``k = 0``); the closed forms ignore them. Recorded per
step: the labels of the binding rows (``active_constraints``) and, for every flexible obstacle in
contact at ``k`` or ``k + 1``, the instantaneous approach speed ``-n^T J_p qd_k`` at ``q_k`` of the
segments in contact (``impact_speed``, m/s; NaN without contact): the speed the impact rows bound.
Per state: ``position_excess``, how far (rad) the furthest joint is beyond its position limits.
Per step: ``references``, the reference velocity ``Xd_i`` (m/s) of every referenced control point.
Per run: ``scene`` (:func:`~qpredund.scenario.scene_table`: robot, link radius, obstacles, path
waypoints), so that ``qpredund view --trace`` redraws the run without its scenario file.

Engines (``engine``): ``"kinematic"`` is step 5 above, exact. ``"mujoco"`` replaces step 5 by a
physics simulation (:mod:`qpredund.sim.mujoco_engine`, the optional extra ``qpredund[mujoco]``):
the command ``qd_k`` goes to joint velocity servos and ``q_{k+1}`` is what MuJoCo's arm reached
after ``dt``; everything else, the :class:`~qpredund.servo.Servo` step included, is the same loop,
and the :class:`Trace` carries MuJoCo's own figures in ``physics``
(:class:`~qpredund.sim.record.PhysicsRecord`). A :class:`Plant` is what the loop drives.

A progress bar (tqdm) is shown only when ``progress`` is true, or ``None`` and stderr is a terminal.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .arrays import FloatArray
from .controller import Controller
from .geometry import clearances
from .limits import ConstraintOptions
from .limits.collision import approach_speeds
from .result import Method, Solver, Status
from .scenario import Scenario, scene_table
from .servo import Servo
from .state import StepState

if TYPE_CHECKING:
    from .sim.mujoco_engine import MujocoOptions
    from .sim.record import PhysicsRecord

#: The engines of :func:`simulate` (``--engine``): exact integration, or MuJoCo's physics.
ENGINES = ("kinematic", "mujoco")

#: Largest end-effector error (m) of a run that "tracks the path" (the paper claims' threshold).
TRACKING_TOLERANCE = 1e-3
#: Largest |qd - qd21| (rad/s) for the QP to "agree with Eq. (21)" while no bound binds.
AGREEMENT_TOLERANCE = 1e-6
#: A run stops after this many times its nominal steps ``ceil(duration / dt)`` even when its path
#: clock (slowed by scaled steps) has not reached ``duration``.
MAX_DURATION_FACTOR = 3.0


def progress_enabled(progress: bool | None) -> bool:
    """``progress``, or when ``None`` whether stderr is a terminal."""
    if progress is None:
        try:
            return sys.stderr.isatty()
        except (AttributeError, ValueError):
            return False
    return bool(progress)


class Plant(Protocol):
    """What the closed loop commands: it starts at ``q0`` and, given a joint velocity command held
    for one period, returns the joint positions at the period's end (rad)."""

    engine: str

    def start(self, q0: FloatArray) -> None:
        """At rest at ``q0`` (rad)."""

    def advance(self, qdot: FloatArray, dt: float) -> FloatArray:
        """``qdot`` (rad/s) commanded for ``dt`` (s): the joint positions at the end, rad."""

    def record(self, qdot: FloatArray, clearance: FloatArray) -> PhysicsRecord | None:
        """What the plant measured over the run (``None``: nothing beyond the trace), given the
        run's commands (steps x dof, rad/s) and the link model's clearances (states x segments x
        obstacles, m)."""


class ExactIntegration:
    """The kinematic plant: ``q_{k+1} = q_k + qd_k dt``, exact for a velocity held over the step."""

    engine = "kinematic"

    def __init__(self) -> None:
        self.q = np.zeros(0)

    def start(self, q0: FloatArray) -> None:
        self.q = np.array(q0, dtype=np.float64)

    def advance(self, qdot: FloatArray, dt: float) -> FloatArray:
        self.q = self.q + qdot * dt
        return self.q

    def record(self, qdot: FloatArray, clearance: FloatArray) -> PhysicsRecord | None:
        return None


@dataclass(frozen=True)
class Contact:
    """A contact event: a link touching a rigid obstacle, or entering a flexible one too fast."""

    step: int                 # state index k (t = k dt)
    t: float                  # s
    segment: str
    obstacle: str
    kind: str                 # "rigid" or "flexible"
    clearance: float          # m (<= 0)
    approach_speed: float     # m/s, (c_{k-1} - c_k) / dt; nan at k = 0

    def as_dict(self) -> dict[str, Any]:
        return {"step": self.step, "t": self.t, "segment": self.segment, "obstacle": self.obstacle,
                "kind": self.kind, "clearance_m": self.clearance,
                "approach_speed_mps": None if math.isnan(self.approach_speed) else self.approach_speed}


@dataclass(eq=False)
class Trace:
    """Everything a run recorded; see the module docstring. Arrays: states (N+1) or steps (N)."""

    scenario: str
    method: Method
    solver: Solver | None
    reference_magnitude: float | None
    dt: float
    t: FloatArray                      # (N+1,) s
    q: FloatArray                      # (N+1, dof) rad
    qdot: FloatArray                   # (N, dof) rad/s, commanded over [t_k, t_k+1)
    x: FloatArray                      # (N+1, m) m, end-effector
    x_desired: FloatArray              # (N+1, m) m
    ee_error: FloatArray               # (N+1,) m
    segment_names: tuple[str, ...]
    obstacle_ids: tuple[str, ...]
    obstacle_flexible: tuple[bool, ...]
    clearance: FloatArray              # (N+1, segments, obstacles) m
    approach_speed: FloatArray         # (N, segments, obstacles) m/s, (c_k - c_k+1) / dt
    status: list[Status]               # (N,)
    solve_time_s: FloatArray           # (N,)
    step_time_s: FloatArray            # (N,)
    bound_active: FloatArray           # (N,) bool
    task_scale: FloatArray             # (N,)
    qdot_diff_vs_closed_form: FloatArray  # (N,) rad/s; nan unless a QP run
    qdot_limit: FloatArray             # (dof,) rad/s, the scenario's upper velocity limit
    contacts: list[Contact] = field(default_factory=list)
    constraints: ConstraintOptions | None = None   # the rows applied (QP runs), None: none
    active_constraints: list[tuple[str, ...]] = field(default_factory=list)  # (N,) labels
    impact_speed: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))  # (N, obstacles)
    position_excess: FloatArray = field(default_factory=lambda: np.zeros(0))   # (N+1,) rad
    path_time: FloatArray = field(default_factory=lambda: np.zeros(0))   # (N+1,) s, the clock tau_k
    time_lag_error: FloatArray = field(default_factory=lambda: np.zeros(0))  # (N+1,) m, vs x_d(t_k)
    path_distance: FloatArray = field(default_factory=lambda: np.zeros(0))   # (N+1,) m, to the path
    nominal_steps: int = 0             # ceil(duration / dt): the run's length without scaling
    path_done: bool = True             # the clock reached duration (False: stopped by the cap)
    references: list[dict[str, FloatArray]] = field(default_factory=list)  # (N,) point -> Xd_i, m/s
    scene: dict[str, Any] = field(default_factory=dict)  # scenario.scene_table: robot, obstacles
    acceleration_relaxation: FloatArray = field(default_factory=lambda: np.zeros(0))  # (N,) sigma
    engine: str = "kinematic"          # the plant: "kinematic" (q += qd dt) or "mujoco"
    physics: PhysicsRecord | None = None  # what MuJoCo measured (engine "mujoco")

    # -- summaries ------------------------------------------------------------------------------

    @property
    def label(self) -> str:
        """``method`` or ``qp+solver``."""
        return self.method.value if self.solver is None else f"{self.method.value}+{self.solver.value}"

    @property
    def collided(self) -> bool:
        return bool(self.contacts)

    @property
    def first_contact(self) -> Contact | None:
        return self.contacts[0] if self.contacts else None

    def min_clearance(self, *, rigid_only: bool = False) -> float:
        """Smallest signed clearance over every state, link and obstacle (of one kind), m."""
        if not self.obstacle_ids:
            return math.inf
        clearance = self.clearance
        if rigid_only:
            mask = ~np.array(self.obstacle_flexible, dtype=bool)
            if not mask.any():
                return math.inf
            clearance = clearance[:, :, mask]
        return float(np.min(clearance))

    @property
    def max_ee_error(self) -> float:
        """Largest tracking error ``|x_d(tau_k) - x_k|`` against the clock's target, m."""
        return float(np.max(self.ee_error))

    @property
    def max_time_lag_error(self) -> float:
        """Largest ``|x_d(t_k) - x_k|`` against the nominal-time target, m."""
        return float(np.max(self.time_lag_error, initial=0.0))

    @property
    def max_path_distance(self) -> float:
        """Largest distance of the end-effector from the path's geometry, m."""
        return float(np.max(self.path_distance, initial=0.0))

    @property
    def duration(self) -> float:
        """How long the run took, s (``steps * dt``)."""
        return float(self.qdot.shape[0] * self.dt)

    @property
    def nominal_duration(self) -> float:
        """The run's length had no step been scaled, s."""
        return float(self.nominal_steps * self.dt)

    @property
    def max_qdot_jump(self) -> float:
        """``max_k max_j |qd_k - qd_{k-1}|`` (rad/s), ``qd_{-1} = 0`` (the arm starts at rest)."""
        if not self.qdot.size:
            return 0.0
        previous = np.vstack([np.zeros((1, self.qdot.shape[1])), self.qdot[:-1]])
        return float(np.max(np.abs(self.qdot - previous)))

    def max_impact_speed(self) -> float | None:
        """Largest recorded ``impact_speed`` on a flexible obstacle, m/s (``None``: no contact)."""
        values = self.impact_speed[np.isfinite(self.impact_speed)]
        return float(np.max(values)) if values.size else None

    @property
    def max_position_excess(self) -> float:
        """Furthest any joint went beyond its position limits over the run, rad (0: never)."""
        return float(np.max(self.position_excess, initial=0.0))

    def constraint_steps(self) -> dict[str, int]:
        """Steps on which each kind of row (``damper``, ``impact``, ...) was active."""
        counts: dict[str, int] = {}
        for labels in self.active_constraints:
            for kind in sorted({label.split(":", 1)[0] for label in labels}):
                counts[kind] = counts.get(kind, 0) + 1
        return counts

    @property
    def max_abs_qdot(self) -> float:
        return float(np.max(np.abs(self.qdot), initial=0.0))

    @property
    def exceeds_velocity_limit(self) -> bool:
        """A commanded ``|qd_j|`` above the scenario's limit (only the closed forms can do this)."""
        return bool(np.any(np.abs(self.qdot) > self.qdot_limit * (1.0 + 1e-9) + 1e-12))

    @property
    def mean_step_us(self) -> float:
        return float(np.mean(self.step_time_s) * 1e6) if self.step_time_s.size else 0.0

    @property
    def mean_solve_us(self) -> float:
        return float(np.mean(self.solve_time_s) * 1e6) if self.solve_time_s.size else 0.0

    @property
    def is_qp(self) -> bool:
        return self.method is Method.QP

    def max_qdot_diff_vs_closed_form(self, *, unbound_only: bool = False) -> float | None:
        """Largest per-step ``max_j |qd_j - qd21_j|`` (rad/s): QP runs only (``None`` otherwise).

        With ``unbound_only``, over the steps where no velocity bound is active (``None`` if none).
        """
        if not self.is_qp:
            return None
        values = self.qdot_diff_vs_closed_form
        if unbound_only:
            values = values[~self.bound_active.astype(bool)]
        values = values[np.isfinite(values)]
        return float(np.max(values)) if values.size else None

    def status_counts(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for status in self.status:
            counts[status.value] = counts.get(status.value, 0) + 1
        return counts

    @property
    def all_ok(self) -> bool:
        return all(status is Status.OK for status in self.status)

    def trouble(self) -> list[str]:
        """Why the run is "in trouble" (empty when it is not), a definition fixed before any run:

        ``collided`` (a contact), ``ee error > 1 mm``, ``|qd| above the velocity limit`` (a
        command the arm cannot execute) and ``status not ok`` on some step.
        """
        reasons = []
        if self.collided:
            first = self.contacts[0]
            reasons.append(f"collided ({first.segment} with {first.obstacle} at t = {first.t:.2f} s)")
        if self.max_ee_error > TRACKING_TOLERANCE:
            reasons.append(f"ee error {self.max_ee_error * 1e3:.3g} mm > 1 mm")
        if self.exceeds_velocity_limit:
            reasons.append(f"|qd| = {self.max_abs_qdot:.3g} rad/s above the limit "
                           f"{float(np.min(self.qdot_limit)):.3g} rad/s")
        bad = {k: v for k, v in self.status_counts().items() if k != Status.OK.value}
        if bad:
            reasons.append("status " + ", ".join(f"{k} x{v}" for k, v in sorted(bad.items())))
        unanswered = sum(s not in (Status.OK, Status.SCALED) for s in self.status)
        if unanswered:
            reasons.append(f"no qd on {unanswered} of {len(self.status)} steps: the arm was held "
                           f"still there, so its clearances say nothing about the method")
        if self.physics is not None:
            reasons += self.physics.trouble()
        return reasons

    def summary(self) -> dict[str, Any]:
        """The run's numbers as a JSON-ready mapping."""
        first = self.first_contact
        return {
            "scenario": self.scenario,
            "method": self.method.value,
            "solver": None if self.solver is None else self.solver.value,
            "reference_magnitude_mps": self.reference_magnitude,
            "steps": int(self.qdot.shape[0]),
            "dt_s": self.dt,
            "collided": self.collided,
            "contacts": len(self.contacts),
            "first_contact": None if first is None else first.as_dict(),
            "min_clearance_m": _finite(self.min_clearance()),
            "min_rigid_clearance_m": _finite(self.min_clearance(rigid_only=True)),
            "max_ee_error_m": self.max_ee_error,
            "max_abs_qdot": self.max_abs_qdot,
            "exceeds_velocity_limit": self.exceeds_velocity_limit,
            "bound_active_steps": int(np.sum(self.bound_active)),
            "max_qdot_diff_vs_closed_form": self.max_qdot_diff_vs_closed_form(),
            "max_qdot_diff_vs_closed_form_unbound":
                self.max_qdot_diff_vs_closed_form(unbound_only=True),
            "mean_step_us": self.mean_step_us,
            "mean_solve_us": self.mean_solve_us,
            "status_counts": self.status_counts(),
            "trouble": self.trouble(),
            "constraints": self.constraints is not None,
            "constraint_steps": self.constraint_steps(),
            "max_impact_speed_mps": self.max_impact_speed(),
            "max_position_excess_rad": self.max_position_excess,
            "final_ee_error_m": float(self.ee_error[-1]),
            "max_time_lag_error_m": self.max_time_lag_error,
            "max_path_distance_m": self.max_path_distance,
            "duration_s": self.duration,
            "nominal_duration_s": self.nominal_duration,
            "path_done": self.path_done,
            "max_qdot_jump": self.max_qdot_jump,
            "engine": self.engine,
            "physics": None if self.physics is None else self.physics.summary(),
        }

    # -- output ---------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Summary plus every recorded array (lists), for the JSON trace."""
        return {
            "summary": self.summary(),
            "segments": list(self.segment_names),
            "obstacles": list(self.obstacle_ids),
            "qdot_limit": self.qdot_limit.tolist(),
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "qdot": self.qdot.tolist(),
            "x": self.x.tolist(),
            "x_desired": self.x_desired.tolist(),
            "ee_error": self.ee_error.tolist(),
            "clearance": self.clearance.tolist(),
            "approach_speed": self.approach_speed.tolist(),
            "status": [s.value for s in self.status],
            "solve_time_s": self.solve_time_s.tolist(),
            "step_time_s": self.step_time_s.tolist(),
            "bound_active": [bool(b) for b in self.bound_active],
            "task_scale": self.task_scale.tolist(),
            "qdot_diff_vs_closed_form": [None if not math.isfinite(v) else float(v)
                                         for v in self.qdot_diff_vs_closed_form],
            "contacts": [c.as_dict() for c in self.contacts],
            "active_constraints": [list(labels) for labels in self.active_constraints],
            "impact_speed": [[None if not math.isfinite(v) else float(v) for v in row]
                             for row in self.impact_speed],
            "position_excess": self.position_excess.tolist(),
            "path_time": self.path_time.tolist(),
            "time_lag_error": self.time_lag_error.tolist(),
            "path_distance": self.path_distance.tolist(),
            "references": [{point: np.asarray(v).tolist() for point, v in step.items()}
                           for step in self.references],
            "scene": self.scene,
            "engine": self.engine,
            "physics": None if self.physics is None else self.physics.to_dict(),
        }

    def write_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), allow_nan=False) + "\n")
        return path

    def csv_header(self) -> list[str]:
        dof = self.q.shape[1]
        dim = self.x.shape[1]
        axes = "xyz"[:dim] if dim <= 3 else [str(i) for i in range(dim)]
        header = (["step", "t", "path_time"] + [f"q{j + 1}" for j in range(dof)]
                  + [f"qd{j + 1}" for j in range(dof)])
        header += [f"ee_{a}" for a in axes] + [f"ee_desired_{a}" for a in axes] + ["ee_error"]
        header += [f"clearance_{s}_{o}" for s in self.segment_names for o in self.obstacle_ids]
        header += ["status", "solve_time_us", "step_time_us", "bound_active", "task_scale",
                   "qdot_diff_vs_closed_form", "contact"]
        return header

    def write_csv(self, path: str | Path) -> Path:
        """One row per state ``k = 0 .. N``; the step columns of the last row are empty."""
        path = Path(path)
        steps = self.qdot.shape[0]
        contact_steps = {c.step for c in self.contacts}
        with path.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.csv_header())
            for k in range(steps + 1):
                row: list[Any] = [k, f"{self.t[k]:.6g}", f"{self.path_time[k]:.6g}"]
                row += [f"{v:.10g}" for v in self.q[k]]
                if k < steps:
                    row += [f"{v:.10g}" for v in self.qdot[k]]
                else:
                    row += [""] * self.q.shape[1]
                row += [f"{v:.10g}" for v in self.x[k]] + [f"{v:.10g}" for v in self.x_desired[k]]
                row.append(f"{self.ee_error[k]:.6g}")
                row += [f"{v:.6g}" for v in self.clearance[k].ravel()]
                if k < steps:
                    diff = self.qdot_diff_vs_closed_form[k]
                    row += [self.status[k].value, f"{self.solve_time_s[k] * 1e6:.2f}",
                            f"{self.step_time_s[k] * 1e6:.2f}", int(bool(self.bound_active[k])),
                            f"{self.task_scale[k]:.6g}", "" if not math.isfinite(diff) else f"{diff:.3e}"]
                else:
                    row += [""] * 6
                row.append(int(k in contact_steps))
                writer.writerow(row)
        return path


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def simulate(scenario: Scenario, method: Method | str = Method.CLOSED_FORM,
             solver: Solver | str | None = None, *, progress: bool | None = None,
             cross_check: bool | None = None, engine: str = "kinematic",
             physics: MujocoOptions | None = None) -> Trace:
    """Run ``scenario`` with one method (and solver for the QP); see the module docstring.

    Args:
        cross_check: evaluate Eq. (21) on every state too (default: for QP runs only).
        engine: one of :data:`ENGINES`; ``"mujoco"`` needs the extra ``qpredund[mujoco]``.
        physics: the MuJoCo engine's :class:`~qpredund.sim.mujoco_engine.MujocoOptions`
            (``None``: its defaults); only with ``engine = "mujoco"``.

    Raises:
        InvalidScenario: an unknown engine, or a scene the engine cannot run (naming it).
    """
    return run_closed_loop(scenario, Servo.from_scenario(scenario, method, solver),
                           progress=progress, cross_check=cross_check,
                           plant=make_plant(scenario, engine, physics))


def make_plant(scenario: Scenario, engine: str = "kinematic",
               physics: MujocoOptions | None = None) -> Plant:
    """The plant of ``engine`` for ``scenario`` (MuJoCo's model is built here, and refused with a
    message naming the scene when it cannot be)."""
    from .errors import InvalidScenario

    if engine == "kinematic":
        if physics is not None:
            raise InvalidScenario("physics: options of the mujoco engine given to the kinematic one")
        return ExactIntegration()
    if engine == "mujoco":
        from .sim.mujoco_engine import mujoco_plant
        return mujoco_plant(scenario, physics)
    raise InvalidScenario(f"engine: unknown engine {engine!r} (known: {', '.join(ENGINES)})")


def run_closed_loop(scenario: Scenario, servo: Servo, *, progress: bool | None = None,
                    cross_check: bool | None = None, plant: Plant | None = None) -> Trace:
    """The closed loop of the module docstring around ``servo`` (local, or a remote one).

    At each step ``servo.step(q)`` (the path's ``Xd_n`` at the clock, the step, the answer, the
    clock advanced by ``s dt``); the returned ``qd`` (zero velocity when the step got none) held
    for ``dt`` by the ``plant`` (default :class:`ExactIntegration`, ``q += qd dt``), whose ``q``
    the next step measures, until the clock reaches the duration or the run reaches
    :data:`MAX_DURATION_FACTOR` times its nominal steps; ``step_time_s`` is the whole step.
    """
    plant = ExactIntegration() if plant is None else plant
    method, solver = servo.method, servo.solver
    check = method is Method.QP if cross_check is None else cross_check
    reference = Controller(Method.CLOSED_FORM) if check else None
    plain = scenario.step_spec(constraints=False) if check else None

    robot = scenario.robot
    obstacles = scenario.obstacles
    nominal = servo.nominal_steps
    capacity = math.ceil(MAX_DURATION_FACTOR * nominal - 1e-9)
    dt = servo.dt
    dof = robot.dof
    dim = robot.ee_task_size
    segment_names = tuple(name for name, _, _ in robot.segments(scenario.q0))
    n_seg, n_obs = len(segment_names), len(obstacles)

    t = np.arange(capacity + 1, dtype=np.float64) * dt
    q_log = np.zeros((capacity + 1, dof))
    qdot_log = np.zeros((capacity, dof))
    x_log = np.zeros((capacity + 1, dim))
    xd_log = np.zeros((capacity + 1, dim))
    xn_log = np.zeros((capacity + 1, dim))       # the nominal-time target x_d(t_k)
    clock = np.zeros(capacity + 1)               # tau_k, s
    clearance = np.zeros((capacity + 1, n_seg, n_obs))
    status: list[Status] = []
    solve_time = np.zeros(capacity)
    step_time = np.zeros(capacity)
    bound_active = np.zeros(capacity, dtype=bool)
    task_scale = np.ones(capacity)
    diff = np.full(capacity, np.nan)
    active_log: list[tuple[str, ...]] = []
    relaxation = np.zeros(capacity)
    reference_log: list[dict[str, FloatArray]] = []

    def record_state(k: int, q: FloatArray, tau: float, x: FloatArray, x_desired: FloatArray,
                     state: StepState | None = None) -> None:
        q_log[k] = q
        x_log[k] = x
        xd_log[k] = x_desired
        xn_log[k] = scenario.path.position(float(t[k]))
        clock[k] = tau
        if n_obs:
            found = (state.clearances(scenario.link_radius, scenario.link_radii)
                     if state is not None and state.obstacles == obstacles
                     else clearances(robot, q, obstacles, scenario.link_radius,
                                     scenario.link_radii))
            clearance[k] = np.asarray([c.distance for c in found]).reshape(n_seg, n_obs)

    q = np.array(scenario.q0, dtype=np.float64)
    plant.start(q)
    bar = None
    if progress_enabled(progress):
        from tqdm import tqdm
        bar = tqdm(total=nominal, desc=f"{scenario.name} {method.value}", unit="step", leave=False,
                   file=sys.stderr)
    steps = 0
    try:
        while not servo.done and steps < capacity:
            k = steps
            tau = servo.path_time
            started = time.perf_counter()
            command = servo.step(q)
            step_time[k] = time.perf_counter() - started
            assert command.x is not None and command.x_desired is not None  # a path's servo
            step = command.step
            record_state(k, q, tau, command.x, command.x_desired,
                         None if step is None else step.state)
            solve_time[k] = command.solve_time_s
            status.append(command.status)
            task_scale[k] = command.task_scale
            bound_active[k] = command.bound_active
            active_log.append(command.active_constraints)
            relaxation[k] = command.acceleration_relaxation
            if plain is not None and step is None:   # a remote step: Eq. (21) on the local model
                step = plain.at(q, command.ee_velocity)
            if reference is not None and command.answered:
                assert step is not None
                closed = reference.solve(step)
                if closed.qdot is not None:
                    diff[k] = float(np.max(np.abs(command.qdot - closed.qdot)))
            reference_log.append({term.point: term.velocity for term in step.reference_terms}
                                 if step is not None else scenario.references(q))
            qdot_log[k] = command.qdot
            q = plant.advance(command.qdot, dt)
            steps += 1
            if bar is not None:
                bar.update(command.task_scale if command.answered else 0.0)
    finally:
        if bar is not None:
            bar.close()
    x_end = robot.ee_pose(q)
    record_state(steps, q, servo.path_time, x_end, scenario.path(servo.path_time)[0])
    path_done = servo.done
    t, q_log, x_log, xd_log, xn_log, clock = (
        a[:steps + 1] for a in (t, q_log, x_log, xd_log, xn_log, clock))
    clearance = clearance[:steps + 1]
    qdot_log, solve_time, step_time, bound_active, task_scale, diff, relaxation = (
        a[:steps] for a in (qdot_log, solve_time, step_time, bound_active, task_scale, diff,
                            relaxation))

    ee_error = np.linalg.norm(xd_log - x_log, axis=1)
    time_lag = np.linalg.norm(xn_log - x_log, axis=1)
    path_distance = np.array([scenario.path.distance(x) for x in x_log])
    approach = (clearance[:-1] - clearance[1:]) / dt
    contacts = detect_contacts(t, clearance, approach, segment_names, obstacles)
    impact = contact_impact_speeds(scenario, q_log, qdot_log, clearance)
    excess = np.maximum(np.maximum(q_log - robot.q_max, robot.q_min - q_log), 0.0).max(axis=1)
    trace = Trace(scenario=scenario.name, method=method, solver=solver,
                  reference_magnitude=scenario.nominal_magnitude(), dt=dt, t=t, q=q_log,
                  qdot=qdot_log, x=x_log, x_desired=xd_log, ee_error=ee_error,
                  segment_names=segment_names, obstacle_ids=tuple(o.id for o in obstacles),
                  obstacle_flexible=tuple(bool(o.flexible) for o in obstacles),
                  clearance=clearance, approach_speed=approach, status=status,
                  solve_time_s=solve_time, step_time_s=step_time, bound_active=bound_active,
                  task_scale=task_scale, qdot_diff_vs_closed_form=diff,
                  qdot_limit=np.array(scenario.velocity_limit, dtype=np.float64), contacts=contacts,
                  constraints=scenario.constraints if method is Method.QP else None,
                  active_constraints=active_log, impact_speed=impact, position_excess=excess,
                  path_time=clock, time_lag_error=time_lag, path_distance=path_distance,
                  nominal_steps=nominal, path_done=bool(path_done),
                  references=reference_log, scene=scene_table(scenario),
                  acceleration_relaxation=relaxation, engine=plant.engine)
    trace.physics = plant.record(trace.qdot, trace.clearance)
    return trace


def contact_impact_speeds(scenario: Scenario, q: FloatArray, qdot: FloatArray,
                          clearance: FloatArray) -> FloatArray:
    """(N, obstacles) m/s: per step and flexible obstacle, the largest ``-n^T J_p qd_k`` at ``q_k``
    over the segments in contact (clearance <= 0) at ``k`` or ``k + 1``; NaN where none is."""
    steps = qdot.shape[0]
    flexible = np.array([o.flexible for o in scenario.obstacles], dtype=bool)
    impact = np.full((steps, len(scenario.obstacles)), np.nan)
    if not flexible.any():
        return impact
    touching = (clearance[:-1] <= 0.0) | (clearance[1:] <= 0.0)     # (N, S, O)
    touching &= flexible[None, None, :]
    for k in np.flatnonzero(touching.any(axis=(1, 2))):
        speeds = approach_speeds(scenario.robot, q[k], qdot[k], scenario.obstacles,
                                 scenario.link_radius, scenario.link_radii)
        for o in np.flatnonzero(touching[k].any(axis=0)):
            impact[k, o] = float(np.max(speeds[touching[k, :, o], o]))
    return impact


def detect_contacts(t: FloatArray, clearance: FloatArray, approach: FloatArray,
                    segment_names: tuple[str, ...], obstacles) -> list[Contact]:
    """Contact events from recorded clearances (N+1, S, O) and approach speeds (N, S, O), in time order.

    Rigid: clearance <= 0. Flexible: clearance <= 0 reached at an approach speed above the
    obstacle's ``max_impact_speed`` (see the module docstring).
    """
    contacts = []
    touching = np.argwhere(clearance <= 0.0)  # rows (k, segment, obstacle), in k order
    for k, s, o in touching:
        obstacle = obstacles[o]
        speed = float(approach[k - 1, s, o]) if k > 0 else math.nan
        if obstacle.flexible:
            if not (k > 0 and speed > obstacle.max_impact_speed):
                continue
            kind = "flexible"
        else:
            kind = "rigid"
        contacts.append(Contact(step=int(k), t=float(t[k]), segment=segment_names[s],
                                obstacle=obstacle.id, kind=kind, clearance=float(clearance[k, s, o]),
                                approach_speed=speed))
    return contacts

