"""Which constraints the QP gets, and their parameters (one frozen value per request or step).

Every field is validated at construction and an invalid one raises
:class:`~qpredund.errors.InvalidScenario` naming ``constraints.<field>`` and the value (the wire
turns it into :class:`~qpredund.errors.InvalidRequest`). Sizes that depend on the robot
(``qddot_max``, ``qdot_previous``: one value per joint) are checked when the options are applied.

Discretisation condition. The velocity damper is a continuous-time law applied once per control
period ``dt``. To first order the clearance then obeys
``d_{k+1} - d_s >= (d_k - d_s) (1 - xi dt / (d_i - d_s))``, which keeps ``d`` above ``d_s`` without
overshoot only while ``xi dt < d_i - d_s``; a larger gain is rejected (``constraints.damper_gain``).
The influence distance should also exceed the distance any link point can travel in one period
(``v dt``), or an obstacle can be crossed into before its row appears; that depends on the robot's
speed and is the user's to choose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidScenario
from ..problem import FloatArray


def _number(value: object, name: str, *, minimum: float = 0.0, positive: bool = False,
            maximum: float | None = None) -> float:
    if isinstance(value, bool):
        raise InvalidScenario(f"constraints.{name}: expected a number, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidScenario(f"constraints.{name}: not a number: {value!r}") from None
    if not math.isfinite(number) or number < minimum or (positive and number <= 0.0):
        raise InvalidScenario(
            f"constraints.{name}: must be finite and {'> 0' if positive else f'>= {minimum:g}'}, "
            f"got {value!r}")
    if maximum is not None and number > maximum:
        raise InvalidScenario(f"constraints.{name}: must be <= {maximum:g}, got {value!r}")
    return number


def _flag(value: object, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidScenario(f"constraints.{name}: expected true or false, got {value!r}")
    return bool(value)


def _per_joint(value: ArrayLike, name: str, *, positive: bool) -> FloatArray:
    try:
        array = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidScenario(f"constraints.{name}: not a number or numeric list ({exc})") from None
    if array.size < 1:
        raise InvalidScenario(f"constraints.{name}: empty")
    if positive:
        bad = np.flatnonzero(np.isnan(array) | ~(array > 0.0))
        what = "> 0 (+inf for no limit)"
    else:
        bad = np.flatnonzero(~np.isfinite(array))
        what = "finite"
    if bad.size:
        j = int(bad[0])
        raise InvalidScenario(f"constraints.{name}[{j}]: must be {what}, got {float(array[j])!r}")
    array.setflags(write=False)
    return array


def link_radii(value: Any) -> Mapping[str, float]:
    """Per-link capsule radii, segment name -> m (finite, >= 0), read-only (raises InvalidScenario)."""
    if not isinstance(value, Mapping):
        raise InvalidScenario(f"constraints.link_radii: expected a table of link = radius (m), got {value!r}")
    radii = {}
    for name, radius in value.items():
        if not isinstance(name, str) or not name:
            raise InvalidScenario(f"constraints.link_radii: a link name must be a non-empty string, "
                                  f"got {name!r}")
        radii[name] = _number(radius, f"link_radii.{name}")
    return MappingProxyType(radii)


@dataclass(frozen=True, eq=False)
class ConstraintOptions:
    """The constraint set of :func:`~qpredund.constraints.apply_constraints`.

    Attributes:
        collision: add the rows of :mod:`.collision` (rigid obstacles: velocity damper) and
            :mod:`.impact` (flexible obstacles: impact-speed limit).
        influence_distance: ``d_i``, m (> 0): obstacles farther from a link segment add no row.
        safety_distance: ``d_s``, m (``0 <= d_s < d_i``): the clearance the damper converges to.
        damper_gain: ``xi``, m/s (> 0): the approach speed the damper allows at ``d = d_i``.
        link_radius: m (>= 0): links are capsules of this radius about their segments.
        link_radii: segment name -> radius, m (>= 0): that link's capsule radius instead of
            ``link_radius`` (names are checked against the robot's segments where rows are built).
        self_collision: add the rows of :mod:`.self_collision` (pairs of the arm's own segments,
            capsules of the radii above, with ``d_i``, ``d_s``, ``xi``).
        position_limits: add the rows of :mod:`.position_limits` (needs the robot's ``q_min``,
            ``q_max``).
        position_gain: ``g`` in (0, 1]: the fraction of the remaining range a joint may cover in
            one step.
        recovery_fraction: ``rho`` in [0, 1]: the largest recovery speed of a joint outside its
            limits, as a fraction of its velocity bound (0: only "no further out").
        dt: the control period, s (> 0), over which positions and accelerations are integrated.
        qddot_max: acceleration limit, rad/s^2 (a scalar for every joint or one per joint; ``+inf``
            for none on a joint); ``None`` = no acceleration rows (:mod:`.acceleration`).
        qdot_previous: the previous command, rad/s (one per joint); ``None`` = at rest (zeros).
    """

    collision: bool = True
    influence_distance: float = 0.15
    safety_distance: float = 0.02
    damper_gain: float = 0.5
    link_radius: float = 0.0
    link_radii: Mapping[str, float] = field(default_factory=dict)
    self_collision: bool = False
    position_limits: bool = True
    position_gain: float = 0.5
    recovery_fraction: float = 0.5
    dt: float = 0.01
    qddot_max: FloatArray | float | None = None
    qdot_previous: FloatArray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "collision", _flag(self.collision, "collision"))
        set_(self, "position_limits", _flag(self.position_limits, "position_limits"))
        set_(self, "self_collision", _flag(self.self_collision, "self_collision"))
        influence = _number(self.influence_distance, "influence_distance", positive=True)
        safety = _number(self.safety_distance, "safety_distance")
        if not safety < influence:
            raise InvalidScenario(
                f"constraints.safety_distance: {safety!r} m must be below influence_distance = "
                f"{influence!r} m")
        gain = _number(self.damper_gain, "damper_gain", positive=True)
        dt = _number(self.dt, "dt", positive=True)
        if gain * dt >= influence - safety:
            raise InvalidScenario(
                f"constraints.damper_gain: xi dt = {gain!r} * {dt!r} = {gain * dt:.6g} m must be "
                f"below influence_distance - safety_distance = {influence - safety:.6g} m "
                f"(the discrete damper would overshoot)")
        set_(self, "influence_distance", influence)
        set_(self, "safety_distance", safety)
        set_(self, "damper_gain", gain)
        set_(self, "dt", dt)
        set_(self, "link_radius", _number(self.link_radius, "link_radius"))
        set_(self, "link_radii", link_radii(self.link_radii))
        set_(self, "position_gain", _number(self.position_gain, "position_gain", positive=True,
                                            maximum=1.0))
        set_(self, "recovery_fraction", _number(self.recovery_fraction, "recovery_fraction",
                                                maximum=1.0))
        if self.qddot_max is not None:
            set_(self, "qddot_max", _per_joint(self.qddot_max, "qddot_max", positive=True))
        if self.qdot_previous is not None:
            set_(self, "qdot_previous", _per_joint(self.qdot_previous, "qdot_previous",
                                                   positive=False))

    @property
    def any_enabled(self) -> bool:
        """Whether applying these options can add a row at all."""
        return (self.collision or self.self_collision or self.position_limits
                or self.qddot_max is not None)

    def with_previous(self, qdot: ArrayLike) -> ConstraintOptions:
        """The same options with ``qdot_previous = qdot`` (rad/s): the per-step update of a loop."""
        return replace(self, qdot_previous=np.array(qdot, dtype=np.float64))

    def per_joint(self, name: str, dof: int) -> FloatArray | None:
        """``qddot_max`` or ``qdot_previous`` as a (dof,) array (a scalar repeated), or ``None``.

        Raises:
            InvalidScenario: the field has neither 1 nor ``dof`` values.
        """
        value = getattr(self, name)
        if value is None:
            return None
        if value.size == 1:
            return np.full(dof, float(value[0]))
        if value.size != dof:
            raise InvalidScenario(
                f"constraints.{name}: has {value.size} values, expected 1 or {dof} (one per joint)")
        return value
