"""Hard constraints for the QP of cost (3): the flat options and their rows in a Problem.

The limits themselves are objects, one class per module, in :mod:`qpredund.limits` (the modules
named below re-export them, so existing imports keep working); this package keeps
:class:`ConstraintOptions` (the flat options of the wire and the TOML, built into a list of limits
by :mod:`qpredund.limits.registry`) and :func:`apply_constraints` (the limits' rows appended to a
:class:`~qpredund.Problem`).

The paper keeps links away from obstacles only *softly*, through reference velocities (and its
Fig. 7d shows that failing when a reference is badly chosen). As a QP, cost (3) can carry
constraints ``G qd <= h`` that hold whatever the references say. One module per constraint, each
with its math:

* :mod:`.collision` (:class:`~qpredund.limits.DamperLimit`): rigid obstacles, the velocity damper
  ``n^T J_p qd >= -xi (d - d_s) / (d_i - d_s)`` for each link segment within ``d_i``;
* :mod:`.impact`: flexible obstacles, the paper's "velocity limitation at the time of collision",
  ``-n^T J_p qd <= v_impact``;
* :mod:`.position_limits`: ``q_min <= q + qd dt <= q_max`` as velocity bounds (with recovery from a
  start outside the limits), intersected with the velocity limits;
* :mod:`.acceleration`: ``|qd - qd_prev| <= qddot_max dt``, relaxed where it conflicts with the
  hard limits.

:class:`ConstraintOptions` says which are on and with which parameters;
:func:`apply_constraints` adds their labelled rows to a :class:`~qpredund.Problem`
(:mod:`.assembly`), and :class:`~qpredund.Controller` reports the binding ones by label in
``Result.active_constraints``. The closed forms (Eq. (21) and variants) ignore the rows.
"""

from __future__ import annotations

from .acceleration import acceleration_velocity_interval
from .assembly import apply_constraints, build_constrained_problem, constraint_rows
from .collision import approach_speeds, damper_rows
from .impact import impact_rows
from .options import ConstraintOptions
from .position_limits import position_velocity_interval
from .rows import InequalityRows, joint_bound_rows

__all__ = ["ConstraintOptions", "InequalityRows", "acceleration_velocity_interval", "approach_speeds",
           "apply_constraints", "build_constrained_problem", "constraint_rows", "damper_rows",
           "impact_rows", "joint_bound_rows", "position_velocity_interval"]
