"""Joint acceleration limits as joint-velocity bounds around the previous command.

With the previous command ``qd_prev_j`` (rad/s), the acceleration limit ``a_j`` (rad/s^2) and the
control period ``dt`` (s), a command may change by at most ``a_j dt`` per step::

    qd_prev_j - a_j dt  <=  qd_j  <=  qd_prev_j + a_j dt                               [rad/s]

**Conflicts.** This interval is intersected with the position/velocity interval ``[lo, hi]`` of
:mod:`.position_limits` (itself inside the velocity bounds). They can be disjoint: a joint moving
fast towards its position limit whose allowed speed shrinks faster than ``a_j dt`` per step, a
start outside the limits whose recovery speed is more than ``a_j dt`` away from the previous
command, a velocity bound lowered under a moving arm. Then **position and velocity limits win and
the acceleration limit is relaxed to the nearest feasible interval**: element-wise

    acc_lo = clip(qd_prev_j - a_j dt, lo, hi),    acc_hi = clip(qd_prev_j + a_j dt, lo, hi)

which is the acceleration interval itself when it overlaps ``[lo, hi]`` (their intersection) and
otherwise the end point of ``[lo, hi]`` nearest to it (the joint then brakes or accelerates as hard
as the hard limits demand). Why this way round: exceeding a velocity bound or a position limit
breaks the actuator or the arm; exceeding an acceleration limit for one step only costs a jerk.
``acc_lo <= acc_hi`` always (clipping is monotone), so this rule alone never makes a QP
infeasible.
"""

from __future__ import annotations

import numpy as np

from ..problem import FloatArray


def acceleration_velocity_interval(qdot_previous: FloatArray, qddot_max: FloatArray, dt: float,
                                   lower: FloatArray, upper: FloatArray
                                   ) -> tuple[FloatArray, FloatArray]:
    """``(acc_lo, acc_hi)`` (dof,), rad/s: the acceleration bounds relaxed into ``[lower, upper]``."""
    with np.errstate(invalid="ignore"):
        step = qddot_max * dt                      # +inf where there is no limit
    acc_lo = np.clip(qdot_previous - step, lower, upper)
    acc_hi = np.clip(qdot_previous + step, lower, upper)
    return acc_lo, acc_hi
