"""Constraint scenes: Eq. (21) with its references against the QP with limits and with collisions.

The paper keeps the links away from obstacles only through the reference velocities; a scene with
a ``[constraints]`` table (or any scenario given :func:`default_constraints`) is run five ways:

================  ==========  ============  ================================================================
run               old name    method        what bounds ``qd``
================  ==========  ============  ================================================================
``closed-form``   ``eq21``    closed-form   nothing: Eq. (21) with the scenario's references (paper, Fig. 2)
``qp+limits``     ``qp-       qp, DAQP      velocity bounds, position and acceleration limits of
                  limits``                  ``[constraints]`` (no collision rows)
``qp+collision``  ``qp-       qp, DAQP      the same plus the damper rows (rigid obstacles) and the impact
                  constrained``             rows (flexible obstacles) of :mod:`qpredund.limits`
``qp+collision``  (same)      qp, ProxSuite the same with the other solvers (their iterates finished on their
``qp+collision``  (same)      qp, OSQP      active set: :mod:`qpredund.solvers.polish`)
================  ==========  ============  ================================================================

A run is named after its method and what it adds (``run`` in the rows); ``run_alias`` keeps the
name it had before (``eq21``, ``qp-limits``, ``qp-constrained``) for scripts that select on it.

Every run uses the same references, weights, path and tracking law (:mod:`qpredund.simulation`).

Row metrics (:func:`scene_row`, on top of :func:`qpredund.experiments.rows.row`'s keys):

* ``rigid_contacts``, ``min_rigid_clearance_m``: states with a link touching a rigid obstacle and
  the smallest clearance to one (m);
* ``max_impact_speed_mps``: the largest instantaneous approach speed ``-n^T J_p qd_k`` at ``q_k`` of
  a segment in contact with a flexible obstacle (at ``k`` or ``k + 1``), the quantity the impact
  rows bound, and ``max_impact_speed_step_mps``: the same contacts measured over the whole step,
  ``(d_k - d_{k+1}) / dt`` (which adds the step's curvature error); ``impacts_over_limit``: contact
  steps whose instantaneous speed exceeds the obstacle's ``max_impact_speed`` (by > 1e-6 m/s);
* ``max_ee_error_m``, ``final_ee_error_m``: tracking error over the run and at its end (m),
  against the path clock's target; ``max_time_lag_error_m`` against the nominal-time target,
  ``max_path_distance_m`` from the path's geometry, ``duration_s`` / ``nominal_duration_s`` /
  ``path_done`` and ``max_qdot_jump`` (largest ``|qd_k - qd_{k-1}|``, rad/s): the keys of
  :func:`qpredund.experiments.rows.row`;
* ``final_target_error_m``: ``|x_N - x_path(end)|``, the end against the path's last point (the
  fruit) whether or not the clock got there; ``velocity_limit_reversals``: chattering, the
  (step, joint) pairs where a command went from one velocity limit to the opposite one
  (:func:`velocity_limit_reversals`); :func:`done_when_misses` checks a row against issue 11's
  "Done when";
* ``exceeds_velocity_limit``, ``max_position_excess_rad`` (how far a joint went beyond its position
  limits), ``max_acceleration_ratio`` (largest ``|qd_k - qd_{k-1}| / (qddot_max dt)``; ``null``
  without acceleration limits): the limit violations;
* ``mean_solve_us``, ``max_solve_us``: solver time per step; ``scaled_steps``,
  ``unanswered_steps`` (no ``qd``: the simulation holds the arm still for that step),
  ``acceleration_relaxed_steps`` (the acceleration limit yielded to the position/velocity
  limits), ``constraint_steps`` (steps each kind of row was active), ``constraint_violations``
  (:func:`constraint_violations`, QP runs).

:func:`constraint_violations` is the scene check: at every step where the QP returned a ``qd``
(``ok`` or ``scaled``), no rigid contact, no impact above the limit, no position, velocity or
acceleration limit exceeded.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..limits import ConstraintOptions
from ..limits.acceleration import acceleration_velocity_interval
from ..limits.position import position_velocity_interval
from ..reachability import TargetClearance, best_clearance_at
from ..result import DEFAULT_SOLVER, Method, Solver, Status
from ..scenario import Scenario, builtin_names, load_scenario
from ..simulation import Trace, progress_enabled, simulate
from .rows import row
from .table import format_table, number_cell, path_cells

#: An instantaneous impact speed this much above the limit (m/s) counts as over it (solver noise).
IMPACT_TOLERANCE = 1e-6
#: Relative slack on the acceleration check (the rows hold to the solver's tolerance).
ACCELERATION_TOLERANCE = 1e-6
#: A command within this fraction of a velocity limit is "at" it, for the chattering count
#: (:func:`velocity_limit_reversals`).
REVERSAL_FRACTION = 0.9
#: Issue 11's "Done when": the largest final end-effector error at the path's end point (m) and
#: the largest distance from the path (m) of a QP run.
FINAL_TARGET_TOLERANCE = 2e-3
PATH_DISTANCE_TOLERANCE = 5e-3
#: A blocked target (:func:`target_blocked`): the run must hold the safety distance to this (m:
#: the discrete damper lets a link dip a fraction of a millimetre inside ``d_s``) and end with
#: the task scale at most :data:`BLOCKED_TASK_SCALE` (the controller reports that it is stuck).
BLOCKED_DIP_TOLERANCE = 1e-3
BLOCKED_TASK_SCALE = 0.01

#: The solvers of the constrained QP runs, as in the constraint scenes (here and in :mod:`.compare`):
#: every one, the default first. (OSQP was left out until its answers were finished on their
#: active set, :mod:`qpredund.solvers.polish`: on paper_contrast at magnitude a 1183 of 1500
#: steps had failed the controller's checks.)
CONSTRAINED_SOLVERS: tuple[Solver, ...] = (
    DEFAULT_SOLVER, *(s for s in (Solver.PROXSUITE, Solver.OSQP) if s is not DEFAULT_SOLVER))


@dataclass(frozen=True, eq=False)
class SceneRun:
    """One run of a scene: its name, method, solver and the scenario it simulates."""

    name: str
    method: Method
    solver: Solver | None
    constraints: str              # "none", "limits" or "collision+limits"
    scenario: Scenario
    alias: str = ""               # the run's earlier name (eq21, qp-limits, qp-constrained)


def default_constraints(scenario: Scenario) -> ConstraintOptions:
    """:class:`ConstraintOptions` defaults with the scenario's ``dt`` and ``link_radius``."""
    return ConstraintOptions(dt=scenario.dt, link_radius=scenario.link_radius)


def scene_runs(scenario: Scenario) -> tuple[SceneRun, ...]:
    """The runs of the module docstring (``[constraints]``, or the defaults without one): the
    collision rows with every solver of :data:`CONSTRAINED_SOLVERS`."""

    options = scenario.constraints or default_constraints(scenario)
    limits = scenario.with_constraints(options.replace(collision=False))
    constrained = scenario.with_constraints(options.replace(collision=True))
    return (SceneRun("closed-form", Method.CLOSED_FORM, None, "none",
                     scenario.with_constraints(None), "eq21"),
            SceneRun("qp+limits", Method.QP, DEFAULT_SOLVER, "limits", limits, "qp-limits"),
            *(SceneRun("qp+collision", Method.QP, solver, "collision+limits", constrained,
                       "qp-constrained") for solver in CONSTRAINED_SOLVERS))


def run_scene(scenario: Scenario, runs: Sequence[SceneRun] | None = None, *,
              progress: bool | None = None, engine: str = "kinematic",
              physics: Any = None) -> list[tuple[SceneRun, Trace]]:
    """Simulate every run (a bar over the runs on a terminal only) with ``engine``
    (:func:`qpredund.simulation.simulate`)."""
    runs = scene_runs(scenario) if runs is None else tuple(runs)
    iterator: Any = runs
    bar = None
    if progress_enabled(progress):
        from tqdm import tqdm
        bar = tqdm(runs, desc=f"scene {scenario.name}", unit="run", leave=False, file=sys.stderr)
        iterator = bar
    try:
        return [(run, simulate(run.scenario, run.method, run.solver, progress=False, engine=engine,
                               physics=physics))
                for run in iterator]
    finally:
        if bar is not None:
            bar.close()


def _flexible_contacts(trace: Trace) -> np.ndarray:
    """(N, S, O) bool: a segment touches a flexible obstacle at ``k`` or ``k + 1``."""
    flexible = np.array(trace.obstacle_flexible, dtype=bool)
    if not flexible.size:
        return np.zeros((trace.qdot.shape[0], 0, 0), dtype=bool)
    touching = (trace.clearance[:-1] <= 0.0) | (trace.clearance[1:] <= 0.0)
    return touching & flexible[None, None, :]


def step_impact_speed(trace: Trace) -> float | None:
    """Largest ``(d_k - d_{k+1}) / dt`` over flexible contacts, m/s (``None``: no contact)."""
    touching = _flexible_contacts(trace)
    return float(np.max(trace.approach_speed[touching])) if touching.any() else None


def _impact_limits(scenario: Scenario) -> np.ndarray:
    return np.array([o.max_impact_speed for o in scenario.obstacles], dtype=np.float64)


def acceleration_ratio(trace: Trace, scenario: Scenario) -> np.ndarray | None:
    """(N, dof): ``|qd_k - qd_{k-1}| / (qddot_max dt)`` (``qd_{-1} = 0``), or ``None`` without limits."""
    options = scenario.constraints
    if options is None:
        return None
    limit = options.per_joint("qddot_max", scenario.robot.dof)
    if limit is None:
        return None
    previous = np.vstack([np.zeros((1, trace.qdot.shape[1])), trace.qdot[:-1]])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.abs(trace.qdot - previous) / (limit * scenario.dt)
    return np.nan_to_num(ratio, nan=0.0, posinf=0.0)


def acceleration_intervals(trace: Trace, scenario: Scenario
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Per step, the acceleration interval the rows imposed, ``(lo, hi, relaxed)``: (N, dof) rad/s
    and (N,) bool (the limit conflicted with the position/velocity interval and was relaxed, see
    :mod:`qpredund.limits.acceleration`); recomputed from ``q_k`` and ``qd_{k-1}``. ``None``
    without acceleration limits."""
    options = scenario.constraints
    if options is None:
        return None
    limit = options.per_joint("qddot_max", scenario.robot.dof)
    if limit is None:
        return None
    robot = scenario.robot
    dof = robot.dof
    if scenario.use_velocity_limits:
        v_lo = np.asarray(scenario.velocity_floor, dtype=np.float64)
        v_hi = np.asarray(scenario.velocity_limit, dtype=np.float64)
    else:
        v_lo, v_hi = np.full(dof, -np.inf), np.full(dof, np.inf)
    steps = trace.qdot.shape[0]
    lows, highs = np.zeros((steps, dof)), np.zeros((steps, dof))
    relaxed = np.zeros(steps, dtype=bool)
    previous = np.zeros(dof)
    for k in range(steps):
        lo, hi = v_lo, v_hi
        if options.position_limits:
            lo, hi = position_velocity_interval(
                trace.q[k], np.asarray(robot.q_min), np.asarray(robot.q_max), v_lo, v_hi,
                dt=options.dt, gain=options.position_gain,
                recovery_fraction=options.recovery_fraction)
        step = limit * options.dt
        # The controller's reported relaxation sigma widens every acceleration interval by
        # sigma qddot_max dt (only on steps where even rest was infeasible within them).
        sigma = float(trace.acceleration_relaxation[k]) if trace.acceleration_relaxation.size else 0.0
        widened = np.where(np.isfinite(limit), (1.0 + sigma) * limit, limit)
        lows[k], highs[k] = acceleration_velocity_interval(previous, widened, options.dt, lo, hi)
        relaxed[k] = bool(np.any((previous + step < lo) | (previous - step > hi))) or sigma > 0.0
        previous = trace.qdot[k]
    return lows, highs, relaxed


def velocity_limit_reversals(trace: Trace) -> int:
    """Chattering: how often a joint goes from one velocity limit to the opposite one in one step
    (``qd_{k-1, j}`` within :data:`REVERSAL_FRACTION` of one limit, ``qd_{k, j}`` of the other),
    over every joint and step."""
    if trace.qdot.shape[0] < 2:
        return 0
    limit = REVERSAL_FRACTION * trace.qdot_limit
    high, low = trace.qdot >= limit, trace.qdot <= -limit
    return int(np.sum((high[1:] & low[:-1]) | (low[1:] & high[:-1])))


def final_target_error(trace: Trace, scenario: Scenario) -> float:
    """``|x_N - x_path(end)|`` (m): how far the run ended from the path's last point (the fruit),
    whether or not its clock got there."""
    return float(np.linalg.norm(trace.x[-1] - scenario.path.position(scenario.duration)))


def target_blocked(scenario: Scenario) -> TargetClearance | None:
    """The best clearance of a posture at the path's last point near the start
    (:func:`qpredund.reachability.best_clearance_at`, links as the rows' capsules), when the
    scenario's collision rows have a safety distance that it does not reach; else ``None``.

    A target for which it is not ``None`` cannot be reached by a local controller that holds
    ``d_s``: the "Done when" asks such a run to stop safely instead (:func:`done_when_misses`).
    """
    options = scenario.constraints
    if options is None or not options.collision:
        return None
    found = best_clearance_at(scenario.robot, scenario.path.position(scenario.duration),
                              scenario.obstacles, scenario.q0, link_radius=options.link_radius,
                              link_radii=options.link_radii)
    return found if found.clearance < options.safety_distance else None


def constraint_violations(trace: Trace, scenario: Scenario) -> list[str]:
    """Where a constraint failed at a step the QP answered (``ok``/``scaled``); empty when none.

    Checked per answered step ``k``, for what the scenario's constraints promise: with collision
    rows, no rigid contact at ``k + 1`` and the instantaneous impact speed on every flexible
    obstacle in contact within its limit (+ :data:`IMPACT_TOLERANCE`); with position limits,
    ``q_{k+1}`` inside them; always ``|qd_k|`` within the velocity limit; and, with acceleration
    limits, ``qd_k`` inside the acceleration interval of :func:`acceleration_intervals`: that is
    ``|qd_k - qd_{k-1}| <= qddot_max dt``, except on the steps where the position/velocity limits
    forced the documented relaxation (counted by :func:`scene_row` as ``acceleration_relaxed_steps``,
    not a violation). Tolerances: :data:`IMPACT_TOLERANCE`, :data:`ACCELERATION_TOLERANCE`.
    """
    answered = np.array([s in (Status.OK, Status.SCALED) for s in trace.status], dtype=bool)
    problems: list[str] = []
    options = scenario.constraints
    collision = options is not None and options.collision
    positions = options is not None and options.position_limits
    rigid = ~np.array(trace.obstacle_flexible, dtype=bool) & collision
    limits = _impact_limits(scenario)
    intervals = acceleration_intervals(trace, scenario)
    for k in np.flatnonzero(answered):
        if rigid.any() and (trace.clearance[k + 1][:, rigid] <= 0.0).any():
            problems.append(f"step {k}: rigid contact, clearance "
                            f"{float(np.min(trace.clearance[k + 1][:, rigid])):.4g} m")
        if collision and trace.impact_speed.size:
            speeds = trace.impact_speed[k]
            over = np.isfinite(speeds) & (speeds > limits + IMPACT_TOLERANCE)
            for o in np.flatnonzero(over):
                problems.append(f"step {k}: impact on {trace.obstacle_ids[o]} at "
                                f"{speeds[o]:.4g} m/s > {limits[o]:g} m/s")
        if positions and trace.position_excess.size and trace.position_excess[k + 1] > 1e-9:
            problems.append(f"step {k}: a joint {trace.position_excess[k + 1]:.3g} rad beyond "
                            f"its position limits")
        if np.any(np.abs(trace.qdot[k]) > trace.qdot_limit * (1.0 + 1e-9) + 1e-12):
            problems.append(f"step {k}: |qd| above the velocity limit")
        if intervals is not None:
            lows, highs, _ = intervals
            slack = ACCELERATION_TOLERANCE * (1.0 + np.abs(trace.qdot[k]))
            if np.any((trace.qdot[k] < lows[k] - slack) | (trace.qdot[k] > highs[k] + slack)):
                problems.append(f"step {k}: qd outside its acceleration interval")
    return problems


def scene_row(run: SceneRun, trace: Trace, *,
              blocked: Callable[[Scenario], TargetClearance | None] = target_blocked
              ) -> dict[str, Any]:
    """The ``compare`` row of one run (keys in the module docstring).

    ``blocked``: :func:`target_blocked` (a posture search, ~1 s), or a memo of it shared by the
    runs of one scene (:func:`scene_rows`), which share their scenario.
    """
    summary = trace.summary()
    limits = _impact_limits(run.scenario)
    over = 0
    if trace.impact_speed.size:
        finite = np.isfinite(trace.impact_speed)
        over = int(np.sum(finite & (np.nan_to_num(trace.impact_speed, nan=-np.inf)
                                    > limits[None, :] + IMPACT_TOLERANCE)))
    ratio = acceleration_ratio(trace, run.scenario)
    intervals = acceleration_intervals(trace, run.scenario) if run.method is Method.QP else None
    rigid = [c for c in trace.contacts if c.kind == "rigid"]
    base = row(trace)
    base.update({
        "run": run.name,
        "run_alias": run.alias,
        "constraints": run.constraints,
        "rigid_contacts": len(rigid),
        "max_impact_speed_mps": trace.max_impact_speed(),
        "max_impact_speed_step_mps": step_impact_speed(trace),
        "impacts_over_limit": over,
        "final_ee_error_m": summary["final_ee_error_m"],
        "final_target_error_m": final_target_error(trace, run.scenario),
        "velocity_limit_reversals": velocity_limit_reversals(trace),
        "max_position_excess_rad": trace.max_position_excess,
        "max_acceleration_ratio": None if ratio is None else float(np.max(ratio, initial=0.0)),
        "mean_solve_us": trace.mean_solve_us,
        "max_solve_us": float(np.max(trace.solve_time_s, initial=0.0) * 1e6),
        "scaled_steps": int(sum(s is Status.SCALED for s in trace.status)),
        "acceleration_relaxed_steps": None if intervals is None else int(np.sum(intervals[2])),
        "constraint_steps": trace.constraint_steps(),
        "constraint_violations": len(constraint_violations(trace, run.scenario))
        if run.method is Method.QP else None,
        "final_task_scale": float(trace.task_scale[-1]) if trace.task_scale.size else 1.0,
        "safety_distance_m": None, "target_best_clearance_m": None,
    })
    options = run.scenario.constraints
    if (run.constraints == "collision+limits" and options is not None
            and base["final_target_error_m"] > FINAL_TARGET_TOLERANCE):
        found = blocked(run.scenario)
        base["safety_distance_m"] = options.safety_distance
        if found is not None:
            base["target_best_clearance_m"] = found.clearance
    return base


def done_when_misses(row: dict[str, Any]) -> list[str]:
    """Which of issue 11's "Done when" criteria a QP scene row misses (empty: all met).

    Every run: every step answered by the QP (``unanswered_steps`` 0); no limit violated at an
    answered step (``constraint_violations`` 0: positions, velocities and, where ``qddot_max`` is
    set, the acceleration interval widened by the reported relaxation); without an acceleration
    limit, no chattering (``velocity_limit_reversals`` 0); the end at most
    :data:`FINAL_TARGET_TOLERANCE` from the path's last point and the hand at most
    :data:`PATH_DISTANCE_TOLERANCE` from the path. Runs with collision rows also: no rigid contact
    and no impact above its limit. The closed forms are not held to them (``[]``).

    A physics run (``physics``, e.g. ``--engine mujoco``) is also held to what the physics engine
    saw: with collision rows no contact with a rigid obstacle and no flexible one hit faster than
    its limit (MuJoCo's contacts, the arm's collision shapes), and in every run the joint velocity
    tracking within the engine's stated bound.

    A target that no posture near the start reaches with the safety distance
    (``target_best_clearance_m`` set: :func:`target_blocked`) cannot be reached without breaking
    ``d_s``; such a run must instead stop safely: the links at least ``d_s`` minus
    :data:`BLOCKED_DIP_TOLERANCE` from every rigid obstacle throughout, and the last step's task
    scale at most :data:`BLOCKED_TASK_SCALE` (the arm reports that it is stuck).
    """
    if row["solver"] == "":
        return []
    misses = []
    if row["unanswered_steps"]:
        misses.append(f"{row['unanswered_steps']} unanswered steps")
    if row["constraint_violations"]:
        misses.append(f"{row['constraint_violations']} constraint violations")
    if row["max_acceleration_ratio"] is None and row["velocity_limit_reversals"]:
        misses.append(f"{row['velocity_limit_reversals']} jumps between opposite velocity limits")
    if row["constraints"] == "collision+limits":
        if row["rigid_contacts"]:
            misses.append(f"{row['rigid_contacts']} rigid contacts")
        if row["impacts_over_limit"]:
            misses.append(f"{row['impacts_over_limit']} impacts over the limit")
    blocked = row.get("target_best_clearance_m")
    if blocked is not None:
        d_s = row["safety_distance_m"]
        clearance = row["min_rigid_clearance_m"]
        if clearance is not None and clearance < d_s - BLOCKED_DIP_TOLERANCE:
            misses.append(f"target blocked, but the links came {clearance * 1e3:.2f} mm from a "
                          f"rigid obstacle (d_s {d_s * 1e3:g} mm)")
        if row["final_task_scale"] > BLOCKED_TASK_SCALE:
            misses.append(f"target blocked, but the last task scale is {row['final_task_scale']:.3g}")
    elif row["final_target_error_m"] > FINAL_TARGET_TOLERANCE:
        misses.append(f"final error {row['final_target_error_m'] * 1e3:.2f} mm at the target")
    if row["max_path_distance_m"] > PATH_DISTANCE_TOLERANCE:
        misses.append(f"{row['max_path_distance_m'] * 1e3:.2f} mm off the path")
    physics = row.get("physics")
    if physics:
        engine = physics["engine"]
        if row["constraints"] == "collision+limits" and physics["rigid_contact_steps"]:
            misses.append(f"{engine}: {physics['rigid_contact_steps']} physics steps of rigid "
                          f"contact")
        if row["constraints"] == "collision+limits" and physics["impacts_over_limit"]:
            misses.append(f"{engine}: {physics['impacts_over_limit']} impacts over the limit (up "
                          f"to {physics['max_flexible_impact_speed_mps']:.3f} m/s)")
        if physics["max_tracking_error_rad_s"] > physics["tracking_bound_rad_s"]:
            misses.append(f"{engine}: tracking error {physics['max_tracking_error_rad_s']:.3g} "
                          f"rad/s > {physics['tracking_bound_rad_s']:g} rad/s")
    return misses


def checkout_configs() -> Path | None:
    """The ``configs/`` folder of a source checkout (next to the package), or ``None``."""
    folder = Path(__file__).resolve().parents[2] / "configs"
    return folder if folder.is_dir() else None


def bundled_scenes(configs: Path | None = None) -> list[tuple[str, Scenario]]:
    """Every bundled scene as a constraint scene, ``(label, scenario)``: each built-in scenario
    (each ``[sweep]`` magnitude as ``name:label``) and each scenario file in ``configs`` (default:
    :func:`checkout_configs`; files with a ``[path]`` table), with its ``[constraints]`` or
    :func:`default_constraints` (what ``compare --constraints`` runs)."""
    import tomllib

    scenes: list[tuple[str, Scenario]] = []
    for name in builtin_names():
        base = load_scenario(name)
        variants = [(f"{name}:{label}", variant) for label, _, variant in base.sweep()]
        for label, scenario in variants or [(name, base)]:
            scenes.append((label, scenario))
    folder = checkout_configs() if configs is None else configs
    if folder is not None:
        for path in sorted(folder.glob("*.toml")):
            if "path" in tomllib.loads(path.read_text()):
                scenario = load_scenario(path)
                scenes.append((scenario.name, scenario))
    return [(label, scenario if scenario.constraints is not None
             else scenario.with_constraints(default_constraints(scenario)))
            for label, scenario in scenes]


def scene_rows(results: Sequence[tuple[SceneRun, Trace]]) -> list[dict[str, Any]]:
    """:func:`scene_row` of each run, the posture search of a blocked target done once per
    scenario (the collision runs of both solvers share theirs)."""
    blocked = functools.cache(target_blocked)
    return [scene_row(run, trace, blocked=blocked) for run, trace in results]


def compare_scene(scenario: Scenario, *, progress: bool | None = None, engine: str = "kinematic",
                  physics: Any = None) -> list[dict[str, Any]]:
    """The rows of every run of :func:`scene_runs` on ``scenario`` with ``engine``."""
    return scene_rows(run_scene(scenario, progress=progress, engine=engine, physics=physics))


def format_scene_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The human table of a constraint scene (``qpredund compare`` on a ``[constraints]`` scene)."""
    headers = ("run", "solver", "rigid contacts", "min rigid clear. mm", "max impact m/s",
               "(over step)", "max ee err mm", "final ee err mm", "lag mm", "off path mm",
               "time s", "to target mm", "|qd| > limit", "q beyond limit rad", "max acc/limit",
               "max jump", "limit flips", "scaled/no qd", "violations", "mean solve us",
               "trouble")
    body = []
    for r in rows:
        solver = r["solver"].removeprefix("SOLVER_").lower() or "-"
        body.append((r["run"], solver, str(r["rigid_contacts"]),
                     number_cell(r["min_rigid_clearance_m"], "{:.1f}", 1e3),
                     number_cell(r["max_impact_speed_mps"], "{:.3f}"),
                     number_cell(r["max_impact_speed_step_mps"], "{:.3f}"),
                     f"{r['max_ee_error_m'] * 1e3:.2f}", f"{r['final_ee_error_m'] * 1e3:.3f}",
                     *path_cells(r), f"{r['final_target_error_m'] * 1e3:.3f}",
                     "YES" if r["exceeds_velocity_limit"] else "no",
                     f"{r['max_position_excess_rad']:.3g}",
                     number_cell(r["max_acceleration_ratio"], "{:.2f}"), f"{r['max_qdot_jump']:.3f}",
                     str(r["velocity_limit_reversals"]),
                     f"{r['scaled_steps']}/{r['unanswered_steps']}",
                     "-" if r["constraint_violations"] is None else str(r["constraint_violations"]),
                     f"{r['mean_solve_us']:.0f}", "; ".join(r["trouble"]) or "-"))
    return format_table(headers, body)


def _target_cell(row: dict[str, Any]) -> str:
    """``to target mm``, with the best clearance at a blocked target (``blocked by 0.7 mm``)."""
    cell = f"{row['final_target_error_m'] * 1e3:.3f}"
    blocked = row.get("target_best_clearance_m")
    return cell if blocked is None else f"{cell} (blocked: {blocked * 1e3:.1f} mm clear)"


def format_done_when_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The table of ``qpredund scenes``: one row per QP run with the "Done when" numbers and the
    solver's time per step (mean and largest, µs: each solver's beside the others')."""
    headers = ("scene", "run", "solver", "steps", "no qd", "rigid", "impacts over", "violations",
               "max acc/limit", "relaxed", "max jump", "limit flips", "to target mm",
               "off path mm", "time s", "solve us mean/max", "misses")
    body = []
    for r in rows:
        body.append((r["scene"], r["run"], r["solver"].removeprefix("SOLVER_").lower(),
                     str(sum(r["statuses"].values())),
                     str(r["unanswered_steps"]), str(r["rigid_contacts"]),
                     str(r["impacts_over_limit"]), str(r["constraint_violations"]),
                     number_cell(r["max_acceleration_ratio"], "{:.2f}"),
                     "-" if r["acceleration_relaxed_steps"] is None
                     else str(r["acceleration_relaxed_steps"]),
                     f"{r['max_qdot_jump']:.3f}", str(r["velocity_limit_reversals"]),
                     _target_cell(r), f"{r['max_path_distance_m'] * 1e3:.3f}",
                     f"{r['duration_s']:.2f}{'' if r['path_done'] else '!'}",
                     f"{r['mean_solve_us']:.0f}/{r['max_solve_us']:.0f}",
                     "; ".join(r["misses"]) or "-"))
    return format_table(headers, body)
