"""A posture task: keep the joints near a nominal posture, with a small weight.

On a redundant arm the end-effector task leaves joints free; with references only near obstacles
those joints drift over a long run (on a UR5 with a position task the wrist roll, which moves no
control point but a tool tip, wanders by radians). Pink's ``PostureTask`` answers this with a term
of low weight; here it is one more term of cost (3), in joint space::

    k_p |Xd_p - I qd|^2,   Xd_p = g (q_nominal - q)                         [rad/s]

``I`` the dof x dof identity (the "Jacobian" of the joint positions, rad/rad), ``g`` the return
gain (1/s) and ``k_p`` a weight small against the control points' (0.01 by default), so that the
posture only takes what the task and the references leave free. Under ``J_n qd = Xd_n`` it is a
null-space pull towards ``q_nominal``; it also makes ``Sigma1^`` positive definite, so a joint that
no control point sees is no longer singular for Eq. (21) (it is held near its nominal angle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .arrays import FloatArray, as_vector, as_weight
from .errors import InvalidProblem
from .problem import Term

#: The term's name in a Problem (``Term.point``).
POSTURE_POINT = "posture"
#: Default weight ``k_p`` (against ``k_i = 1`` of the control points).
DEFAULT_WEIGHT = 0.01
#: Default return gain ``g``, 1/s.
DEFAULT_GAIN = 1.0


@dataclass(frozen=True)
class Posture:
    """``q_nominal`` (rad), ``weight`` ``k_p >= 0`` and ``gain`` ``g >= 0`` (1/s), validated."""

    q_nominal: FloatArray
    weight: float = DEFAULT_WEIGHT
    gain: float = DEFAULT_GAIN

    if TYPE_CHECKING:  # what the generated __init__ accepts (__post_init__ converts and checks)
        def __init__(self, q_nominal: ArrayLike, weight: float = DEFAULT_WEIGHT,
                     gain: float = DEFAULT_GAIN) -> None: ...

    def __post_init__(self) -> None:
        nominal = as_vector(self.q_nominal, "posture.q_nominal")
        nominal.setflags(write=False)
        gain = float(self.gain)
        if not math.isfinite(gain) or gain < 0.0:
            raise InvalidProblem(f"posture.gain: must be finite and >= 0 (1/s), got {self.gain!r}")
        object.__setattr__(self, "q_nominal", nominal)
        object.__setattr__(self, "weight", as_weight(self.weight, "posture.weight"))
        object.__setattr__(self, "gain", gain)

    def term(self, q: ArrayLike) -> Term:
        """The term ``k_p |g (q_nominal - q) - I qd|^2`` at joint positions ``q`` (rad)."""
        q = as_vector(q, "q", size=self.q_nominal.size)
        return Term(jacobian=np.eye(q.size), velocity=self.gain * (self.q_nominal - q),
                    weight=self.weight, point=POSTURE_POINT)


def posture_term(q: ArrayLike, q_nominal: ArrayLike, *, weight: float = DEFAULT_WEIGHT,
                 gain: float = DEFAULT_GAIN) -> Term:
    """:meth:`Posture.term` in one call."""
    return Posture(np.asarray(q_nominal, dtype=np.float64), weight, gain).term(q)


__all__ = ["DEFAULT_GAIN", "DEFAULT_WEIGHT", "POSTURE_POINT", "Posture", "posture_term"]
