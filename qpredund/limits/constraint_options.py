"""The flat constraint options: one validated value per request or step, built into limits.

:class:`ConstraintOptions` is the Python form of the flat schema that the request's
``Constraints`` message and the scenario's ``[constraints]`` table also carry: every option of
every registered limit (:mod:`qpredund.limits.registry`) plus the per-step ``dt`` and
``qdot_previous``. Construction validates every value once (errors name ``constraints.<field>``
and the value, as :class:`~qpredund.errors.InvalidScenario`; the wire turns them into
:class:`~qpredund.errors.InvalidRequest`) and builds the list of limits (:attr:`limits`) through
the registry; the options are read as attributes (``options.influence_distance``). The names
and defaults are the limits' own (:mod:`qpredund.limits`); a limit registered later adds its
options here without a change to this module.

Sizes that depend on the robot (``qddot_max``, ``qdot_previous``: one value per joint) are checked
when the options meet a robot (:class:`~qpredund.state.StepState`, the acceleration limit).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from ..errors import InvalidScenario
from .base import Limit
from .clearance import ClearanceParameters
from .registry import (
    build_limits,
    joint_values,
    link_radii,
    normalise,
    options as registered_options,
    scenario_option_names,
)

if TYPE_CHECKING:
    from ..geometry.obstacles import Obstacle
    from ..robots.base import Robot
    from ..state import StepState

__all__ = ["ConstraintOptions", "link_radii", "options_from_table"]


class ConstraintOptions:
    """The flat constraint options of a step, and the limits they build (module docstring).

    Keyword arguments are the registered options (``qpredund.limits.options()``; built in:
    ``collision``, ``influence_distance``, ``safety_distance``, ``damper_gain``, ``link_radius``,
    ``link_radii``, ``self_collision``, ``position_limits``, ``position_gain``,
    ``recovery_fraction``, ``qddot_max``, and the step's ``dt`` and ``qdot_previous``); an option
    left out has its limit's default. Immutable; compared by identity.

    Raises:
        InvalidScenario: an unknown option or an invalid value, naming ``constraints.<field>``.
    """

    __slots__ = ("_values", "limits")
    _values: Mapping[str, Any]
    limits: tuple[Limit, ...]

    def __init__(self, **values: Any) -> None:
        normalised = normalise(values)
        object.__setattr__(self, "_values", MappingProxyType(normalised))
        object.__setattr__(self, "limits", build_limits(normalised))

    def __getattr__(self, name: str) -> Any:
        try:
            return object.__getattribute__(self, "_values")[name]
        except KeyError:
            raise AttributeError(f"ConstraintOptions has no option {name!r}") from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"ConstraintOptions is immutable (use .replace({name}=...))")

    def __repr__(self) -> str:
        shown = ", ".join(f"{name}={value!r}" for name, value in self._values.items())
        return f"ConstraintOptions({shown})"

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # pickle and copy: rebuilt (and revalidated) from plain values
        plain = {name: dict(value) if isinstance(value, Mapping) else value
                 for name, value in self._values.items()}
        return _rebuild, (plain,)

    @property
    def values(self) -> Mapping[str, Any]:
        """Every option's value (read-only), in the registry's order."""
        return self._values

    def replace(self, **changes: Any) -> ConstraintOptions:
        """The same options with ``changes`` (validated as at construction)."""
        return ConstraintOptions(**{**self._values, **changes})

    def with_previous(self, qdot: ArrayLike) -> ConstraintOptions:
        """The same options with ``qdot_previous = qdot`` (rad/s): the per-step update of a loop.

        The previous command is step state that no limit's parameters depend on, so the limits
        are kept (only the new value is validated): a few microseconds per step.
        """
        parse = registered_options()["qdot_previous"].parse
        values = dict(self._values)
        values["qdot_previous"] = parse(np.array(qdot, dtype=np.float64))
        updated = object.__new__(ConstraintOptions)
        object.__setattr__(updated, "_values", MappingProxyType(values))
        object.__setattr__(updated, "limits", self.limits)
        return updated

    @property
    def any_enabled(self) -> bool:
        """Whether applying these options can add a row at all."""
        return bool(self.limits)

    @property
    def clearance(self) -> ClearanceParameters:
        """The parameters the collision limits share (:mod:`qpredund.limits.clearance`)."""
        return ClearanceParameters.from_values(self._values)

    def per_joint(self, name: str, dof: int) -> FloatArray | None:
        """``qddot_max`` or ``qdot_previous`` as a (dof,) array (a scalar repeated), or ``None``.

        Raises:
            InvalidScenario: the field has neither 1 nor ``dof`` values.
        """
        return joint_values(self._values[name], name, dof)

    def state(self, robot: Robot, q: ArrayLike, obstacles: Sequence[Obstacle] = ()
              ) -> StepState:
        """The :class:`~qpredund.state.StepState` of ``robot`` at ``q`` with these options' ``dt``
        and ``qdot_previous``."""
        from ..state import step_state

        return step_state(robot, q, dt=self._values["dt"],
                          qdot_previous=self._values["qdot_previous"], obstacles=obstacles)


def _rebuild(values: dict[str, Any]) -> ConstraintOptions:
    return ConstraintOptions(**values)


def options_from_table(table: Mapping[str, Any], where: str, *,
                       also: Sequence[str] = (), refused: Mapping[str, str] | None = None,
                       **fixed: Any) -> ConstraintOptions:
    """The :class:`ConstraintOptions` of a TOML ``[constraints]`` table (the scenario's, the
    server configuration's): the registered options a table may set
    (:func:`~qpredund.limits.registry.scenario_option_names`) and ``also``; ``refused``: option
    -> why this file may not set it; ``fixed``: the values the file gives elsewhere (``dt``, the
    radii of a scenario).

    Raises:
        InvalidScenario: an unknown or refused key (``<where>.<key>``), an invalid value
            (``constraints.<key>``).
    """
    if not isinstance(table, Mapping):
        raise InvalidScenario(f"{where}: expected a table, got {type(table).__name__}")
    refused = refused or {}
    allowed = (set(scenario_option_names()) | set(also)) - set(refused)
    for key in table:
        if key in refused:
            raise InvalidScenario(f"{where}.{key}: {refused[key]}")
        if key not in allowed:
            raise InvalidScenario(f"{where}.{key}: unknown key (known: {', '.join(sorted(allowed))})")
    return ConstraintOptions(**{**table, **fixed})
