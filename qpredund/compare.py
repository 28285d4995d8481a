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
from typing import Any, Sequence

from .cli.table import format_table
from .result import Method, Solver, Status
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


def format_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The human table of ``qpredund compare``."""
    if rows and "run" in rows[0]:
        from .scenes import format_scene_rows
        return format_scene_rows(rows)
    headers = ("method", "solver", "collided", "min clear. m", "max ee err mm", "max |qd| rad/s",
               "bound steps", "max diff vs (21)", "mean step us", "trouble")
    body = []
    for r in rows:
        method = r["method"].removeprefix("METHOD_").lower().replace("_", "-")
        solver = r["solver"].removeprefix("SOLVER_").lower()
        diff = r["max_qdot_diff_vs_closed_form"]
        body.append((method, solver or "-", "YES" if r["collided"] else "no",
                     _fmt(r["min_clearance_m"], "{:.3f}"), f"{r['max_ee_error_m'] * 1e3:.3f}",
                     f"{r['max_abs_qdot']:.3f}", str(r["bound_active_steps"]),
                     "-" if diff is None else f"{diff:.1e}", f"{r['mean_step_us']:.0f}",
                     "; ".join(r["trouble"]) or "-"))
    return format_table(headers, body)


def _fmt(value: float | None, pattern: str) -> str:
    return "-" if value is None else pattern.format(value)
