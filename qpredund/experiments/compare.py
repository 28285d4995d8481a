"""Every method on the same scenario: the rows of ``qpredund compare``.

The six runs, in this order (the paper's figure in brackets):

========================  ==========  =====================================================
method                    solver      qd
========================  ==========  =====================================================
closed-form               -           Eq. (21), ``J+ Xd_n + (I - J+ J_n) W^-1 Sigma2^`` [Fig. 2]
closed-form-particular    -           ``J+ Xd_n``, the weighted minimum-norm part [Fig. 3]
moore-penrose             -           ``J* Xd_n + (I - J* J_n) W^-1 Sigma2`` [Fig. 4]
moore-penrose-particular  -           ``J* Xd_n`` [Fig. 5]
qp                        osqp        cost (3) with the velocity bounds (OSQP)
qp                        proxsuite   cost (3) with the velocity bounds (ProxSuite)
========================  ==========  =====================================================

(The paper calls ``J+ Xd_n`` the "homogeneous solution"; it is the particular, minimum-norm part;
see :mod:`qpredund.closed_form`.)

A row is :func:`qpredund.experiments.rows.row` (the ``--json`` output; its keys are documented
there).

A scenario with constraints (a ``[constraints]`` table, or ``compare --constraints``) is a
*constraint scene* instead: its runs are Eq. (21), the QP with joint limits only and the QP with
the collision constraints (both solvers), with the extra keys of :mod:`qpredund.experiments.scenes`
(``run``, ``constraints``, ``rigid_contacts``, ``max_impact_speed_mps``, ...).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from ..errors import InvalidScenario
from ..result import Method, Solver
from ..scenario import Scenario
from ..simulation import Trace, progress_enabled, simulate
from .rows import row
from .scenes import CONSTRAINED_SOLVERS, compare_scene, default_constraints, format_scene_rows
from .table import format_table, number_cell, path_cells

#: The runs of ``compare``, in order: (method, solver or None).
RUNS: tuple[tuple[Method, Solver | None], ...] = (
    (Method.CLOSED_FORM, None),
    (Method.CLOSED_FORM_PARTICULAR, None),
    (Method.MOORE_PENROSE, None),
    (Method.MOORE_PENROSE_PARTICULAR, None),
    (Method.QP, Solver.OSQP),
    (Method.QP, Solver.PROXSUITE),
)


def run_all(scenario: Scenario, runs: Sequence[tuple[Method, Solver | None]] = RUNS, *,
            progress: bool | None = None, engine: str = "kinematic",
            physics: Any = None) -> list[Trace]:
    """Simulate ``scenario`` once per run (bar over the runs on a terminal only)."""
    show = progress_enabled(progress)
    iterator: Any = runs
    bar = None
    if show:
        from tqdm import tqdm
        bar = tqdm(runs, desc=f"compare {scenario.name}", unit="run", leave=False, file=sys.stderr)
        iterator = bar
    try:
        return [simulate(scenario, method, solver, progress=False, engine=engine, physics=physics)
                for method, solver in iterator]
    finally:
        if bar is not None:
            bar.close()


def compare(scenario: Scenario, *, progress: bool | None = None, engine: str = "kinematic",
            physics: Any = None) -> list[dict[str, Any]]:
    """The rows of every run of :data:`RUNS` on ``scenario`` (of a constraint scene's runs), with
    ``engine``."""
    if scenario.constraints is not None:
        return compare_scene(scenario, progress=progress, engine=engine, physics=physics)
    return [row(trace) for trace in run_all(scenario, progress=progress, engine=engine,
                                            physics=physics)]


def sweep_runs(scenario: Scenario) -> list[tuple[str, str, Scenario, Method, Solver | None]]:
    """``compare --sweep``: for each ``[sweep]`` magnitude, the runs of :data:`RUNS` and the QP with
    the default collision constraints (:func:`.scenes.default_constraints`, every solver):
    ``(label, constraints, scenario, method, solver)``; ``constraints`` is ``"none"`` (closed
    forms), ``"velocity"`` (the QP's joint-velocity bounds) or ``"collision+limits"``."""
    runs = []
    for label, _, variant in scenario.sweep():
        for method, solver in RUNS:
            runs.append((label, "velocity" if method is Method.QP else "none", variant, method, solver))
        constrained = variant.with_constraints(default_constraints(variant))
        for solver in CONSTRAINED_SOLVERS:
            runs.append((label, "collision+limits", constrained, Method.QP, solver))
    return runs


def compare_sweep(scenario: Scenario, *, progress: bool | None = None, engine: str = "kinematic",
                  physics: Any = None) -> list[dict[str, Any]]:
    """The rows of :func:`sweep_runs` (:func:`row` plus ``variant`` and ``constraints``)."""
    if not scenario.sweep_magnitudes:
        raise InvalidScenario(f"{scenario.name}: --sweep needs a [sweep] of reference magnitudes")
    runs = sweep_runs(scenario)
    iterator: Any = runs
    bar = None
    if progress_enabled(progress):
        from tqdm import tqdm
        bar = tqdm(runs, desc=f"sweep {scenario.name}", unit="run", leave=False, file=sys.stderr)
        iterator = bar
    rows = []
    try:
        for label, constraints, variant, method, solver in iterator:
            result = row(simulate(variant, method, solver, progress=False, engine=engine,
                                  physics=physics))
            result.update(variant=label, constraints=constraints)
            rows.append(result)
    finally:
        if bar is not None:
            bar.close()
    return rows


def format_sweep_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The human table of ``qpredund compare --sweep``: one row per magnitude and run."""
    headers = ("m", "m/s", "method", "solver", "constraints", "collided", "min clear. mm",
               "max ee err mm", "lag mm", "off path mm", "time s", "max |qd| rad/s", "max jump",
               "trouble")
    body = []
    for r in rows:
        method = r["method"].removeprefix("METHOD_").lower().replace("_", "-")
        solver = r["solver"].removeprefix("SOLVER_").lower()
        body.append((r["variant"], f"{r['reference_magnitude_mps']:g}", method, solver or "-",
                     r["constraints"], "YES" if r["collided"] else "no",
                     number_cell(r["min_clearance_m"], "{:.1f}", 1e3),
                     f"{r['max_ee_error_m'] * 1e3:.3f}",
                     *path_cells(r), f"{r['max_abs_qdot']:.3f}", f"{r['max_qdot_jump']:.3f}",
                     "; ".join(r["trouble"]) or "-"))
    return format_table(headers, body)


def format_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The human table of ``qpredund compare``."""
    if rows and "variant" in rows[0]:
        return format_sweep_rows(rows)
    if rows and "run" in rows[0]:
        return format_scene_rows(rows)
    headers = ("method", "solver", "collided", "min clear. m", "max ee err mm", "lag mm",
               "off path mm", "time s", "max |qd| rad/s", "max jump", "bound steps",
               "max diff vs (21)", "mean step us", "trouble")
    body = []
    for r in rows:
        method = r["method"].removeprefix("METHOD_").lower().replace("_", "-")
        solver = r["solver"].removeprefix("SOLVER_").lower()
        diff = r["max_qdot_diff_vs_closed_form"]
        body.append((method, solver or "-", "YES" if r["collided"] else "no",
                     number_cell(r["min_clearance_m"], "{:.3f}"), f"{r['max_ee_error_m'] * 1e3:.3f}",
                     *path_cells(r), f"{r['max_abs_qdot']:.3f}", f"{r['max_qdot_jump']:.3f}",
                     str(r["bound_active_steps"]),
                     "-" if diff is None else f"{diff:.1e}", f"{r['mean_step_us']:.0f}",
                     "; ".join(r["trouble"]) or "-"))
    return format_table(headers, body)


def format_physics_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The physics engine's table of the rows that have one (``physics``): which model it ran,
    then per run MuJoCo's contacts with rigid obstacles (physics steps, and where the first one
    was while the link model believed it clear), its smallest distance to a rigid obstacle against
    the link model's clearance, the fastest approach to a flexible one (against its limit), the
    joint velocity tracking (max and RMS of achieved minus commanded at each period's end) and the
    control steps with a joint at its torque limit. Empty when no row has physics."""
    measured = [r for r in rows if r.get("physics")]
    if not measured:
        return ""
    headers = ("scene", "run", "solver", "rigid contact steps", "first rigid contact",
               "min rigid dist mm", "(link model)", "max impact m/s", "impacts over",
               "track max rad/s", "track RMS rad/s", "saturated steps", "physics trouble")
    body = []
    for r in measured:
        p = r["physics"]
        first = p["first_rigid_contact"]
        where = "-" if first is None else (
            f"{first['body']}/{first['obstacle']} t={first['t']:.2f} s"
            + ("" if first["model_clearance_m"] is None
               else f" (model {first['model_clearance_m'] * 1e3:.1f} mm)"))
        run = r.get("run") or r["method"].removeprefix("METHOD_").lower().replace("_", "-")
        body.append((r.get("scene", r["scenario"]), run,
                     r["solver"].removeprefix("SOLVER_").lower() or "-",
                     str(p["rigid_contact_steps"]), where,
                     number_cell(p["min_rigid_distance_m"], "{:.2f}", 1e3),
                     number_cell(r.get("min_rigid_clearance_m"), "{:.2f}", 1e3),
                     number_cell(p["max_flexible_impact_speed_mps"], "{:.3f}"),
                     str(p["impacts_over_limit"]), f"{p['max_tracking_error_rad_s']:.3f}",
                     f"{p['rms_tracking_error_rad_s']:.4f}", str(p["saturated_steps"]),
                     "; ".join(t.removeprefix("mujoco: ") for t in p["trouble"]) or "-"))
    models = sorted({r["physics"]["model"] for r in measured})
    servo = measured[0]["physics"]
    intro = [f"physics engine {servo['engine']}: {servo['substeps']} steps of "
             f"{servo['physics_dt_s'] * 1e3:g} ms per control period, flexible obstacles as "
             f"{servo['flexible_contacts']}, tracking bound {servo['tracking_bound_rad_s']:g} rad/s"]
    intro += [f"  model: {m}" for m in models]
    return "\n".join(intro) + "\n" + format_table(headers, body)


def compare_table(traces: Sequence[Trace]) -> str:
    """The table of ``qpredund compare`` for runs made elsewhere (through the server,
    :func:`qpredund.remote.simulate_remote`): :func:`format_rows` of their rows."""
    return format_rows([row(trace) for trace in traces])
