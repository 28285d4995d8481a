"""The parameters the collision limits share: ``d_i``, ``d_s``, ``xi`` and the links' capsule radii.

The velocity damper of :mod:`.collision` and :mod:`.self_collision` and the ramp of :mod:`.impact`
read the same influence distance ``d_i`` (m), safety distance ``d_s`` (m) and gain ``xi`` (m/s),
and measure clearances from the links as capsules (``link_radius``, per-link ``link_radii``).

Discretisation condition. The velocity damper is a continuous-time law applied once per control
period ``dt``. To first order the clearance then obeys
``d_{k+1} - d_s >= (d_k - d_s) (1 - xi dt / (d_i - d_s))``, which keeps ``d`` above ``d_s`` without
overshoot only while ``xi dt < d_i - d_s``; a larger gain is rejected (``constraints.damper_gain``,
:meth:`ClearanceParameters.check_period`). The influence distance should also exceed the distance
any link point can travel in one period (``v dt``), or an obstacle can be crossed into before its
row appears; that depends on the robot's speed and is the user's to choose.

Options (registry entry ``clearance``, no rows of its own): ``collision`` (the damper and impact
rows on or off), ``influence_distance``, ``safety_distance``, ``damper_gain``, ``link_radius``,
``link_radii``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import InvalidScenario
from .base import Limit
from .registry import LimitEntry, Option, flag, link_radii, number, parse_number


@dataclass(frozen=True)
class ClearanceParameters:
    """``d_i``, ``d_s``, ``xi`` and the capsule radii (module docstring).

    Attributes:
        influence_distance: ``d_i``, m (> 0): obstacles farther from a link segment add no row.
        safety_distance: ``d_s``, m (``0 <= d_s < d_i``): the clearance the damper converges to.
        damper_gain: ``xi``, m/s (> 0): the approach speed the damper allows at ``d = d_i``.
        link_radius: m (>= 0): links are capsules of this radius about their segments.
        link_radii: segment name -> radius, m (>= 0), instead of ``link_radius`` for that link.
    """

    influence_distance: float = 0.15
    safety_distance: float = 0.02
    damper_gain: float = 0.5
    link_radius: float = 0.0
    link_radii: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        influence = parse_number(self.influence_distance, "influence_distance", positive=True)
        safety = parse_number(self.safety_distance, "safety_distance")
        if not safety < influence:
            raise InvalidScenario(
                f"constraints.safety_distance: {safety!r} m must be below influence_distance = "
                f"{influence!r} m")
        set_(self, "influence_distance", influence)
        set_(self, "safety_distance", safety)
        set_(self, "damper_gain", parse_number(self.damper_gain, "damper_gain", positive=True))
        set_(self, "link_radius", parse_number(self.link_radius, "link_radius"))
        set_(self, "link_radii", link_radii(self.link_radii))

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> ClearanceParameters:
        """The parameters of the flat options ``values`` (:mod:`.registry`)."""
        return cls(values["influence_distance"], values["safety_distance"],
                   values["damper_gain"], values["link_radius"], values["link_radii"])

    def check_period(self, dt: float) -> None:
        """``xi dt < d_i - d_s`` (module docstring), raising naming ``constraints.damper_gain``."""
        gain, margin = self.damper_gain, self.influence_distance - self.safety_distance
        if gain * dt >= margin:
            raise InvalidScenario(
                f"constraints.damper_gain: xi dt = {gain!r} * {dt!r} = {gain * dt:.6g} m must be "
                f"below influence_distance - safety_distance = {margin:.6g} m "
                f"(the discrete damper would overshoot)")


@dataclass(frozen=True)
class ClearanceLimit(Limit):
    """The base of the limits that read :class:`ClearanceParameters` (damper, impact, self)."""

    parameters: ClearanceParameters = field(default_factory=ClearanceParameters)

    def check_period(self, dt: float) -> None:
        self.parameters.check_period(dt)


def _build(values: Mapping[str, Any]) -> tuple[()]:
    # The combination is checked even when no collision limit is on (a later step may turn one on).
    parameters = ClearanceParameters.from_values(values)
    if values.get("dt") is not None:
        parameters.check_period(float(values["dt"]))
    return ()


ENTRY = LimitEntry("clearance", (
    Option("collision", "flag", True, flag("collision"),
           "damper rows (rigid) and impact rows (flexible obstacles)"),
    Option("influence_distance", "number", 0.15, number("influence_distance", positive=True),
           "d_i, m: farther obstacles add no row"),
    Option("safety_distance", "number", 0.02, number("safety_distance"), "d_s, m, < d_i"),
    Option("damper_gain", "number", 0.5, number("damper_gain", positive=True),
           "xi, m/s; xi dt < d_i - d_s"),
    Option("link_radius", "number", 0.0, number("link_radius"),
           "m: links as capsules of this radius", scenario_key=False),
    Option("link_radii", "radii", {}, link_radii, "segment -> capsule radius, m",
           scenario_key=False),
), _build, order=0)
