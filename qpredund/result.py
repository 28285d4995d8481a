"""The answer of a :class:`~qpredund.Controller`: the joint velocity and how it was reached."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

from .arrays import FloatArray
from .errors import InvalidProblem
from .lazy import derived, materialised


class Method(enum.Enum):
    """How ``qd`` is computed; the values are the command-line names."""

    QP = "qp"                                              # cost (3) as a bounded QP
    CLOSED_FORM = "closed-form"                            # Eq. (21), Fig. 2
    CLOSED_FORM_PARTICULAR = "closed-form-particular"      # J+ Xd_n, Fig. 3
    MOORE_PENROSE = "moore-penrose"                        # Fig. 4
    MOORE_PENROSE_PARTICULAR = "moore-penrose-particular"  # J* Xd_n, Fig. 5


class Solver(enum.Enum):
    """The QP solvers; the values are the names in Python, TOML and the CLI."""

    OSQP = "osqp"
    PROXSUITE = "proxsuite"
    DAQP = "daqp"

    @classmethod
    def _missing_(cls, value: object) -> Solver:
        """``Solver("x")`` for a name that is not one: refused, naming the real ones."""
        raise InvalidProblem(f"solver: unknown solver {value!r} (known: {solver_names()})")


def solver_names() -> str:
    """``"daqp (default), proxsuite, osqp"``: the solvers, the default first."""
    others = [s.value for s in Solver if s is not DEFAULT_SOLVER]
    return ", ".join([f"{DEFAULT_SOLVER.value} (default)", *others])


#: The QP solver used when none is named, everywhere (Controller, dispatch, the service's
#: defaults, the CLI): DAQP, chosen by measurement (README, "Solvers").
DEFAULT_SOLVER = Solver.DAQP


class Status(enum.Enum):
    OK = "ok"
    SCALED = "scaled"                # task speed scaled by task_scale < 1 to fit the bounds
    INFEASIBLE = "infeasible"        # no qd returned
    SINGULAR = "singular"            # a matrix that must be positive definite is not
    SOLVER_FAILED = "solver_failed"
    INVALID_REQUEST = "invalid_request"


@dataclass(frozen=True)
class Result:
    """Outcome of one solve.

    Attributes:
        qdot: joint velocities (dof,), rad/s; ``None`` unless the status is ``ok`` or ``scaled``.
            Always finite; for the QP within the bounds (to 1e-9 after clipping solver noise).
        status, message: what happened, in words.
        task_scale: ``s`` with ``J_n qd = s Xd_n`` (1 unless ``scaled``; 0 when no ``qd``).
        ee_residual: ``|J_n qd - s Xd_n|`` (2-norm, m/s).
        cost: value of cost (3) at ``qd`` (reference terms only).
        active_bounds: joints at (or, for the closed forms, beyond) a velocity bound.
        active_constraints: labels of the extra inequality rows that are active.
        solve_time_s: wall time of the solve, s.
        cross_check_max_diff: ``max|qd - qd_21| / max(1, max|qd|)`` against Eq. (21), if asked.
        solver: the QP solver of the Controller (``None`` for the closed forms); it was called
            unless ``shortcut`` is set.
        iterations: solver iterations (0 for the closed forms and the shortcut).
        acceleration_relaxation: ``sigma >= 0``: the acceleration intervals were widened by
            ``sigma qddot_max dt`` because even rest was infeasible within them (0 otherwise).
        shortcut: the QP's answer is the optimum on the task alone (Eq. (21)), which was within
            every bound and row, so none of them binds and the solver was not called
            (:class:`~qpredund.Controller`, ``shortcut``); ``active_bounds`` and
            ``active_constraints`` still list what lies within the activity tolerance of a limit.

    ``message``, ``ee_residual``, ``cost``, ``active_bounds`` and ``active_constraints`` are
    derived from ``qdot`` and the step's QP: a Result from :class:`~qpredund.Controller`
    computes them when one of them is first read (a caller reading only ``qdot`` does not pay
    for them), and until then keeps the step's QP (its arrays are mostly views of the
    problem's). It is a value all the same: equality, ``repr``, ``dataclasses.replace``, pickling
    and copying read (and so compute) every field.
    """

    qdot: FloatArray | None
    status: Status
    method: Method
    solver: Solver | None
    message: str = derived("")
    task_scale: float = 1.0
    ee_residual: float = derived(0.0)
    cost: float = derived(0.0)
    active_bounds: tuple[int, ...] = derived(())
    active_constraints: tuple[str, ...] = derived(())
    solve_time_s: float = 0.0
    cross_check_max_diff: float | None = None
    iterations: int = 0
    acceleration_relaxation: float = 0.0
    shortcut: bool = False

    def __getstate__(self) -> dict[str, Any]:
        """Every field computed (pickle and copy keep values, not the derivation)."""
        return materialised(self)

    @property
    def ok(self) -> bool:
        """True when a ``qdot`` was returned (``ok`` or ``scaled``)."""
        return self.qdot is not None
