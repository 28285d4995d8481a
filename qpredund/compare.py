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

A row (:func:`row`, the ``--json`` output) has the keys

* ``method``, ``solver``: proto enum names (``"METHOD_CLOSED_FORM"``, ``"SOLVER_OSQP"``);
  ``solver`` is ``""`` for the non-QP methods;
* ``collided``: any contact (rigid clearance <= 0, or a flexible obstacle entered faster than its
  ``max_impact_speed``), see :mod:`qpredund.simulation`;
* ``min_clearance_m``: the smallest signed link-obstacle clearance over the run, every obstacle
  (``null`` without obstacles);
* ``max_ee_error_m``: the largest ``|x_d - x|``;
* ``max_abs_qdot``: the largest commanded ``|qd_j|``, rad/s;
* ``max_qdot_diff_vs_closed_form``: QP rows, the largest per-step ``max_j |qd_j - qd21_j|``
  (rad/s), with Eq. (21) evaluated on the same state (bound-active steps included). The
  closed-form row has ``0.0`` because it *is* Eq. (21). The other closed forms have ``null``
  (not compared);
* ``mean_step_us``: mean wall time of one control step (references, problem, solve), µs;

and, for paths followed on the scaled clock (:mod:`qpredund.simulation`, issue 11):

* ``max_time_lag_error_m``: the largest ``|x_d(t_k) - x_k|`` against the *nominal-time* target
  (``max_ee_error_m`` is against the clock's target ``x_d(tau_k)``; the two agree when no step is
  scaled);
* ``max_path_distance_m``: the largest distance of the end-effector from the path's geometry;
* ``duration_s`` (the time the run took), ``nominal_duration_s`` (without scaling) and
  ``path_done`` (false: stopped at ``MAX_DURATION_FACTOR`` times the nominal length);
* ``max_qdot_jump``: the largest ``|qd_k - qd_{k-1}|`` over joints and steps, rad/s
  (``qd_{-1} = 0``);

and these extras: ``max_qdot_diff_vs_closed_form_unbound`` (the same over the steps where no
velocity bound is active: the claim "QP = Eq. (21) while no limit binds"), ``bound_active_steps``,
``exceeds_velocity_limit``, ``min_rigid_clearance_m``, ``contacts``, ``first_contact_t_s``,
``trouble`` (reasons, see :meth:`~qpredund.simulation.Trace.trouble`; never empty for a run
with ``unanswered_steps``, steps with no ``qd``), ``statuses``,
``reference_magnitude_mps`` and ``scenario``.

A scenario with constraints (a ``[constraints]`` table, or ``compare --constraints``) is a
*constraint scene* instead: its runs are Eq. (21), the QP with joint limits only and the QP with
the collision constraints (both solvers), with the extra keys of :mod:`qpredund.scenes`
(``run``, ``constraints``, ``rigid_contacts``, ``max_impact_speed_mps``, ...).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from .cli.table import format_table
from .result import DEFAULT_SOLVER, Method, Solver, Status
from .scenario import Scenario
from .simulation import Trace, progress_enabled, simulate
from .wire import METHOD_TO_PROTO, SOLVER_TO_PROTO, pb

#: The runs of ``compare``, in order: (method, solver or None).
RUNS: tuple[tuple[Method, Solver | None], ...] = (
    (Method.CLOSED_FORM, None),
    (Method.CLOSED_FORM_PARTICULAR, None),
    (Method.MOORE_PENROSE, None),
    (Method.MOORE_PENROSE_PARTICULAR, None),
    (Method.QP, Solver.OSQP),
    (Method.QP, Solver.PROXSUITE),
)

#: The solvers of the constrained QP runs, as in the constraint scenes (:mod:`qpredund.scenes`):
#: every one, the default first. (OSQP was left out until its answers were finished on their
#: active set, :mod:`qpredund.solvers.polish`: on paper_contrast at magnitude a 1183 of 1500
#: steps had failed the controller's checks.)
CONSTRAINED_SOLVERS: tuple[Solver, ...] = (
    DEFAULT_SOLVER, *(s for s in (Solver.PROXSUITE, Solver.OSQP) if s is not DEFAULT_SOLVER))

#: The keys every row has (the ``compare --json`` contract).
ROW_KEYS = ("method", "solver", "collided", "min_clearance_m", "max_ee_error_m", "max_abs_qdot",
            "max_qdot_diff_vs_closed_form", "mean_step_us")


def method_name(method: Method) -> str:
    """The proto enum name of ``method``, e.g. ``"METHOD_CLOSED_FORM"``."""
    return pb.Method.Name(METHOD_TO_PROTO[method])


def solver_name(solver: Solver | None) -> str:
    """The proto enum name of ``solver`` (``""`` for ``None``)."""
    return "" if solver is None else pb.Solver.Name(SOLVER_TO_PROTO[solver])


def run_all(scenario: Scenario, runs: Sequence[tuple[Method, Solver | None]] = RUNS, *,
            progress: bool | None = None) -> list[Trace]:
    """Simulate ``scenario`` once per run (bar over the runs on a terminal only)."""
    show = progress_enabled(progress)
    iterator: Any = runs
    bar = None
    if show:
        from tqdm import tqdm
        bar = tqdm(runs, desc=f"compare {scenario.name}", unit="run", leave=False, file=sys.stderr)
        iterator = bar
    try:
        return [simulate(scenario, method, solver, progress=False) for method, solver in iterator]
    finally:
        if bar is not None:
            bar.close()


def row(trace: Trace) -> dict[str, Any]:
    """The ``compare --json`` row of one run (keys in the module docstring)."""
    summary = trace.summary()
    if trace.method is Method.QP:
        difference = trace.max_qdot_diff_vs_closed_form()
    elif trace.method is Method.CLOSED_FORM:
        difference = 0.0
    else:
        difference = None
    first = trace.first_contact
    return {
        "method": method_name(trace.method),
        "solver": solver_name(trace.solver),
        "collided": trace.collided,
        "min_clearance_m": summary["min_clearance_m"],
        "max_ee_error_m": trace.max_ee_error,
        "max_abs_qdot": trace.max_abs_qdot,
        "max_qdot_diff_vs_closed_form": difference,
        "mean_step_us": trace.mean_step_us,
        "max_time_lag_error_m": trace.max_time_lag_error,
        "max_path_distance_m": trace.max_path_distance,
        "duration_s": trace.duration,
        "nominal_duration_s": trace.nominal_duration,
        "path_done": trace.path_done,
        "max_qdot_jump": trace.max_qdot_jump,
        "max_qdot_diff_vs_closed_form_unbound": (
            trace.max_qdot_diff_vs_closed_form(unbound_only=True) if trace.is_qp else difference),
        "bound_active_steps": summary["bound_active_steps"],
        "exceeds_velocity_limit": trace.exceeds_velocity_limit,
        "min_rigid_clearance_m": summary["min_rigid_clearance_m"],
        "contacts": len(trace.contacts),
        "first_contact_t_s": None if first is None else first.t,
        "trouble": trace.trouble(),
        "unanswered_steps": int(sum(s not in (Status.OK, Status.SCALED) for s in trace.status)),
        "statuses": trace.status_counts(),
        "reference_magnitude_mps": trace.reference_magnitude,
        "scenario": trace.scenario,
    }


def compare(scenario: Scenario, *, progress: bool | None = None) -> list[dict[str, Any]]:
    """The rows of every run of :data:`RUNS` on ``scenario`` (of a constraint scene's runs)."""
    if scenario.constraints is not None:
        from .scenes import compare_scene
        return compare_scene(scenario, progress=progress)
    return [row(trace) for trace in run_all(scenario, progress=progress)]


def sweep_runs(scenario: Scenario) -> list[tuple[str, str, Scenario, Method, Solver | None]]:
    """``compare --sweep``: for each ``[sweep]`` magnitude, the runs of :data:`RUNS` and the QP with
    the default collision constraints (:func:`qpredund.scenes.default_constraints`, every solver):
    ``(label, constraints, scenario, method, solver)``; ``constraints`` is ``"none"`` (closed
    forms), ``"velocity"`` (the QP's joint-velocity bounds) or ``"collision+limits"``."""
    from .scenes import default_constraints

    runs = []
    for label, _, variant in scenario.sweep():
        for method, solver in RUNS:
            runs.append((label, "velocity" if method is Method.QP else "none", variant, method, solver))
        constrained = variant.with_constraints(default_constraints(variant))
        for solver in CONSTRAINED_SOLVERS:
            runs.append((label, "collision+limits", constrained, Method.QP, solver))
    return runs


def compare_sweep(scenario: Scenario, *, progress: bool | None = None) -> list[dict[str, Any]]:
    """The rows of :func:`sweep_runs` (:func:`row` plus ``variant`` and ``constraints``)."""
    from .errors import InvalidScenario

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
            result = row(simulate(variant, method, solver, progress=False))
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
                     _fmt(r["min_clearance_m"], "{:.1f}", 1e3), f"{r['max_ee_error_m'] * 1e3:.3f}",
                     *path_cells(r), f"{r['max_abs_qdot']:.3f}", f"{r['max_qdot_jump']:.3f}",
                     "; ".join(r["trouble"]) or "-"))
    return format_table(headers, body)


def format_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The human table of ``qpredund compare``."""
    if rows and "variant" in rows[0]:
        return format_sweep_rows(rows)
    if rows and "run" in rows[0]:
        from .scenes import format_scene_rows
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
                     _fmt(r["min_clearance_m"], "{:.3f}"), f"{r['max_ee_error_m'] * 1e3:.3f}",
                     *path_cells(r), f"{r['max_abs_qdot']:.3f}", f"{r['max_qdot_jump']:.3f}",
                     str(r["bound_active_steps"]),
                     "-" if diff is None else f"{diff:.1e}", f"{r['mean_step_us']:.0f}",
                     "; ".join(r["trouble"]) or "-"))
    return format_table(headers, body)


def path_cells(r: dict[str, Any]) -> tuple[str, str, str]:
    """The table cells of the path metrics: time-lag error, distance from the path (mm), and the
    run's duration (s; ``!`` when it was stopped before its path was done)."""
    done = "" if r["path_done"] else "!"
    return (f"{r['max_time_lag_error_m'] * 1e3:.3f}", f"{r['max_path_distance_m'] * 1e3:.3f}",
            f"{r['duration_s']:.2f}{done}")


def _fmt(value: float | None, pattern: str, scale: float = 1.0) -> str:
    return "-" if value is None else pattern.format(value * scale)
