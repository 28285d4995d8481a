"""Constraint scenes: Eq. (21) with its references against the QP with limits and with collisions.

The paper keeps the links away from obstacles only through the reference velocities; a scene with
a ``[constraints]`` table (or any scenario given :func:`default_constraints`) is run four ways:

==================  ============  ==================================================================
run                 method        what bounds ``qd``
==================  ============  ==================================================================
``eq21``            closed-form   nothing: Eq. (21) with the scenario's references (paper, Fig. 2)
``qp-limits``       qp, OSQP      velocity bounds, position and acceleration limits of
                                  ``[constraints]`` (no collision rows)
``qp-constrained``  qp, OSQP      the same plus the damper rows (rigid obstacles) and the impact rows
                                  (flexible obstacles) of :mod:`qpredund.constraints`
``qp-constrained``  qp, ProxSuite the same, the other solver
==================  ============  ==================================================================

Every run uses the same references, weights, path and tracking law (:mod:`qpredund.simulation`).

Row metrics (:func:`scene_row`, on top of :func:`qpredund.compare.row`'s keys):

* ``rigid_contacts``, ``min_rigid_clearance_m``: states with a link touching a rigid obstacle and
  the smallest clearance to one (m);
* ``max_impact_speed_mps``: the largest instantaneous approach speed ``-n^T J_p qd_k`` at ``q_k`` of
  a segment in contact with a flexible obstacle (at ``k`` or ``k + 1``), the quantity the impact
  rows bound, and ``max_impact_speed_step_mps``: the same contacts measured over the whole step,
  ``(d_k - d_{k+1}) / dt`` (which adds the step's curvature error); ``impacts_over_limit``: contact
  steps whose instantaneous speed exceeds the obstacle's ``max_impact_speed`` (by > 1e-6 m/s);
* ``max_ee_error_m``, ``final_ee_error_m``: tracking error over the run and at its end (m);
* ``exceeds_velocity_limit``, ``max_position_excess_rad`` (how far a joint went beyond its position
  limits), ``max_acceleration_ratio`` (largest ``|qd_k - qd_{k-1}| / (qddot_max dt)``; ``null``
  without acceleration limits): the limit violations;
* ``mean_solve_us``, ``max_solve_us``: solver time per step; ``scaled_steps``; ``constraint_steps``
  (steps each kind of row was active).

:func:`constraint_violations` is the scene check: at every step where the QP returned a ``qd``
(``ok`` or ``scaled``), no rigid contact, no impact above the limit, no position, velocity or
acceleration limit exceeded.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np

from .constraints import ConstraintOptions
from .result import Method, Solver, Status
from .scenario import Scenario
from .simulation import Trace, progress_enabled, simulate

#: An instantaneous impact speed this much above the limit (m/s) counts as over it (solver noise).
IMPACT_TOLERANCE = 1e-6
#: Relative slack on the acceleration check (the rows hold to the solver's tolerance).
ACCELERATION_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class SceneRun:
    """One run of a scene: its name, method, solver and the scenario it simulates."""

    name: str
    method: Method
    solver: Solver | None
    constraints: str              # "none", "limits" or "collision+limits"
    scenario: Scenario


def default_constraints(scenario: Scenario) -> ConstraintOptions:
    """:class:`ConstraintOptions` defaults with the scenario's ``dt`` and ``link_radius``."""
    return ConstraintOptions(dt=scenario.dt, link_radius=scenario.link_radius)


def scene_runs(scenario: Scenario) -> tuple[SceneRun, ...]:
    """The four runs of the module docstring (``[constraints]``, or the defaults without one)."""
    options = scenario.constraints or default_constraints(scenario)
    limits = scenario.with_constraints(replace(options, collision=False))
    constrained = scenario.with_constraints(replace(options, collision=True))
    return (SceneRun("eq21", Method.CLOSED_FORM, None, "none", scenario.with_constraints(None)),
            SceneRun("qp-limits", Method.QP, Solver.OSQP, "limits", limits),
            SceneRun("qp-constrained", Method.QP, Solver.OSQP, "collision+limits", constrained),
            SceneRun("qp-constrained", Method.QP, Solver.PROXSUITE, "collision+limits",
                     constrained))


def run_scene(scenario: Scenario, runs: Sequence[SceneRun] | None = None, *,
              progress: bool | None = None) -> list[tuple[SceneRun, Trace]]:
    """Simulate every run (a bar over the runs on a terminal only)."""
    runs = scene_runs(scenario) if runs is None else tuple(runs)
    iterator: Any = runs
    bar = None
    if progress_enabled(progress):
        from tqdm import tqdm
        bar = tqdm(runs, desc=f"scene {scenario.name}", unit="run", leave=False, file=sys.stderr)
        iterator = bar
    try:
        return [(run, simulate(run.scenario, run.method, run.solver, progress=False))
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
    limit = None if options is None else options.per_joint("qddot_max", scenario.robot.dof)
    if limit is None:
        return None
    previous = np.vstack([np.zeros((1, trace.qdot.shape[1])), trace.qdot[:-1]])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.abs(trace.qdot - previous) / (limit * scenario.dt)
    return np.nan_to_num(ratio, nan=0.0, posinf=0.0)


def constraint_violations(trace: Trace, scenario: Scenario) -> list[str]:
    """Where a constraint failed at a step the QP answered (``ok``/``scaled``); empty when none.

    Checked per answered step ``k``: no rigid contact at ``k + 1``, instantaneous impact speed on
    every flexible obstacle in contact within its limit (+ :data:`IMPACT_TOLERANCE`), ``q_{k+1}``
    inside the position limits, ``|qd_k|`` within the velocity limit and, with acceleration
    limits, ``|qd_k - qd_{k-1}| <= qddot_max dt`` (relative slack
    :data:`ACCELERATION_TOLERANCE`).
    """
    answered = np.array([s in (Status.OK, Status.SCALED) for s in trace.status], dtype=bool)
    problems: list[str] = []
    rigid = ~np.array(trace.obstacle_flexible, dtype=bool)
    limits = _impact_limits(scenario)
    ratio = acceleration_ratio(trace, scenario)
    for k in np.flatnonzero(answered):
        if rigid.any() and (trace.clearance[k + 1][:, rigid] <= 0.0).any():
            problems.append(f"step {k}: rigid contact, clearance "
                            f"{float(np.min(trace.clearance[k + 1][:, rigid])):.4g} m")
        if trace.impact_speed.size:
            speeds = trace.impact_speed[k]
            over = np.isfinite(speeds) & (speeds > limits + IMPACT_TOLERANCE)
            for o in np.flatnonzero(over):
                problems.append(f"step {k}: impact on {trace.obstacle_ids[o]} at "
                                f"{speeds[o]:.4g} m/s > {limits[o]:g} m/s")
        if trace.position_excess.size and trace.position_excess[k + 1] > 1e-9:
            problems.append(f"step {k}: a joint {trace.position_excess[k + 1]:.3g} rad beyond "
                            f"its position limits")
        if np.any(np.abs(trace.qdot[k]) > trace.qdot_limit * (1.0 + 1e-9) + 1e-12):
            problems.append(f"step {k}: |qd| above the velocity limit")
        if ratio is not None and np.max(ratio[k]) > 1.0 + ACCELERATION_TOLERANCE:
            problems.append(f"step {k}: acceleration {float(np.max(ratio[k])):.4g} x the limit")
    return problems


def scene_row(run: SceneRun, trace: Trace) -> dict[str, Any]:
    """The ``compare`` row of one run (keys in the module docstring)."""
    from .compare import row

    summary = trace.summary()
    limits = _impact_limits(run.scenario)
    over = 0
    if trace.impact_speed.size:
        finite = np.isfinite(trace.impact_speed)
        over = int(np.sum(finite & (np.nan_to_num(trace.impact_speed, nan=-np.inf)
                                    > limits[None, :] + IMPACT_TOLERANCE)))
    ratio = acceleration_ratio(trace, run.scenario)
    rigid = [c for c in trace.contacts if c.kind == "rigid"]
    base = row(trace)
    base.update({
        "run": run.name,
        "constraints": run.constraints,
        "rigid_contacts": len(rigid),
        "max_impact_speed_mps": trace.max_impact_speed(),
        "max_impact_speed_step_mps": step_impact_speed(trace),
        "impacts_over_limit": over,
        "final_ee_error_m": summary["final_ee_error_m"],
        "max_position_excess_rad": trace.max_position_excess,
        "max_acceleration_ratio": None if ratio is None else float(np.max(ratio, initial=0.0)),
        "mean_solve_us": trace.mean_solve_us,
        "max_solve_us": float(np.max(trace.solve_time_s, initial=0.0) * 1e6),
        "scaled_steps": int(sum(s is Status.SCALED for s in trace.status)),
        "constraint_steps": trace.constraint_steps(),
        "constraint_violations": len(constraint_violations(trace, run.scenario))
        if run.method is Method.QP else None,
    })
    return base


def compare_scene(scenario: Scenario, *, progress: bool | None = None) -> list[dict[str, Any]]:
    """The rows of every run of :func:`scene_runs` on ``scenario``."""
    return [scene_row(run, trace) for run, trace in run_scene(scenario, progress=progress)]


def _fmt(value: float | None, pattern: str, scale: float = 1.0) -> str:
    return "-" if value is None or not math.isfinite(value) else pattern.format(value * scale)


def format_scene_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The human table of a constraint scene (``qpredund compare`` on a ``[constraints]`` scene)."""
    headers = ("run", "solver", "rigid contacts", "min rigid clear. mm", "max impact m/s",
               "(over step)", "max ee err mm", "final ee err mm", "|qd| > limit",
               "q beyond limit rad", "max acc/limit", "scaled steps", "mean solve us")
    body = []
    for r in rows:
        solver = r["solver"].removeprefix("SOLVER_").lower() or "-"
        body.append((r["run"], solver, str(r["rigid_contacts"]),
                     _fmt(r["min_rigid_clearance_m"], "{:.1f}", 1e3),
                     _fmt(r["max_impact_speed_mps"], "{:.3f}"),
                     _fmt(r["max_impact_speed_step_mps"], "{:.3f}"),
                     f"{r['max_ee_error_m'] * 1e3:.2f}", f"{r['final_ee_error_m'] * 1e3:.3f}",
                     "YES" if r["exceeds_velocity_limit"] else "no",
                     f"{r['max_position_excess_rad']:.3g}",
                     _fmt(r["max_acceleration_ratio"], "{:.2f}"), str(r["scaled_steps"]),
                     f"{r['mean_solve_us']:.0f}"))
    widths = [max(len(h), *(len(line[i]) for line in body)) if body else len(h)
              for i, h in enumerate(headers)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths)).rstrip(),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip() for line in body]
    return "\n".join(lines)
