"""The row of one run: what ``qpredund compare`` reports of a :class:`~qpredund.simulation.Trace`.

A row (:func:`row`, the ``compare --json`` output; :data:`ROW_KEYS` are its contract) has the keys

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
``reference_magnitude_mps``, ``scenario``, ``engine`` (``"kinematic"`` or ``"mujoco"``) and
``physics`` (what the physics engine measured,
:meth:`qpredund.sim.record.PhysicsRecord.summary`; ``null`` for the kinematic engine; its table:
:func:`qpredund.experiments.compare.format_physics_rows`).
"""

from __future__ import annotations

from typing import Any

from ..result import Method, Solver, Status
from ..simulation import Trace
from ..wire import METHOD_TO_PROTO, SOLVER_TO_PROTO, pb

#: The keys every row has (the ``compare --json`` contract).
ROW_KEYS = ("method", "solver", "collided", "min_clearance_m", "max_ee_error_m", "max_abs_qdot",
            "max_qdot_diff_vs_closed_form", "mean_step_us")


def method_name(method: Method) -> str:
    """The proto enum name of ``method``, e.g. ``"METHOD_CLOSED_FORM"``."""
    return pb.Method.Name(METHOD_TO_PROTO[method])


def solver_name(solver: Solver | None) -> str:
    """The proto enum name of ``solver`` (``""`` for ``None``)."""
    return "" if solver is None else pb.Solver.Name(SOLVER_TO_PROTO[solver])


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
        "engine": trace.engine,
        "physics": summary["physics"],
    }
