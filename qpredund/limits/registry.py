"""The one registry that turns flat constraint options into a list of limits.

The scenario's ``[constraints]`` table, the request's ``Constraints`` message and the Python
:class:`~qpredund.limits.ConstraintOptions` are all the same flat mapping ``name -> value``
(``collision``, ``influence_distance``, ``qddot_max``, ...). Each limit module declares the options
it reads and a factory (:class:`LimitEntry`) that builds its :class:`~qpredund.limits.base.Limit`
objects from the validated mapping; :func:`build_limits` runs every registered entry in order. So
adding a limit is its own module (the class, its options, its entry) plus its schema entry (a
``Constraints`` field of the same name for the wire; the TOML key is the option's name).

Option values are validated once, here, by the option's own parser, which raises
:class:`~qpredund.errors.InvalidScenario` naming ``constraints.<field>`` and the value (the wire
turns it into :class:`~qpredund.errors.InvalidRequest`).

The registry is process-wide configuration, filled when :mod:`qpredund.limits` is imported (the
built-in limits) and by :func:`register` (an application's own limit); it is not changed on the
hot path.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from ..errors import InvalidScenario
from .base import Limit

#: The kinds of option values, and so how the wire and TOML carry them: ``flag`` (bool),
#: ``number`` (float), ``per_joint`` (one float or one per joint; ``None`` = unset),
#: ``radii`` (a table of segment name -> radius, m).
KINDS = ("flag", "number", "per_joint", "radii")


@dataclass(frozen=True)
class Option:
    """One flat constraint option: its name (the TOML key and the ``Constraints`` field), its
    kind (:data:`KINDS`), its default and its parser (which validates and raises naming it).

    ``scenario_key``: ``False`` for an option the scenario sets from its own top-level keys
    (``dt``, the link radii) rather than from ``[constraints]``.
    """

    name: str
    kind: str
    default: Any
    parse: Callable[[Any], Any]
    doc: str = ""
    scenario_key: bool = True


@dataclass(frozen=True)
class LimitEntry:
    """A registered limit: the options it owns, and the factory that builds its limits.

    ``build(values)`` gets every option's validated value (all entries' options, defaults
    filled) and returns the limits it adds, in row order (``()`` when it is off); it raises
    :class:`~qpredund.errors.InvalidScenario` for a combination of values that cannot work.
    ``order`` places the entry's rows among the others (lower first; ties by name).
    """

    name: str
    options: tuple[Option, ...]
    build: Callable[[Mapping[str, Any]], tuple[Limit, ...]]
    order: float = 100.0


_ENTRIES: dict[str, LimitEntry] = {}


def register(entry: LimitEntry) -> LimitEntry:
    """Add ``entry`` (a limit and its options) to the registry; returns it.

    Raises:
        ValueError: an entry of that name, or an option another entry already owns.
    """
    if entry.name in _ENTRIES:
        raise ValueError(f"limit entry {entry.name!r} is already registered")
    taken = {option.name for other in _ENTRIES.values() for option in other.options}
    for option in entry.options:
        if option.kind not in KINDS:
            raise ValueError(f"option {option.name!r}: unknown kind {option.kind!r}")
        if option.name in taken:
            raise ValueError(f"option {option.name!r} is already registered")
    _ENTRIES[entry.name] = entry
    return entry


def unregister(name: str) -> None:
    """Remove the entry ``name`` (for tests that register a limit of their own)."""
    _ENTRIES.pop(name, None)


def entries() -> tuple[LimitEntry, ...]:
    """The registered entries in row order."""
    return tuple(sorted(_ENTRIES.values(), key=lambda entry: (entry.order, entry.name)))


def options() -> dict[str, Option]:
    """Every registered option by name, in row order of their entries."""
    return {option.name: option for entry in entries() for option in entry.options}


def scenario_option_names() -> tuple[str, ...]:
    """The options a TOML ``[constraints]`` table may set (those with ``scenario_key``)."""
    return tuple(name for name, option in options().items() if option.scenario_key)


def normalise(values: Mapping[str, Any]) -> dict[str, Any]:
    """Every option's validated value: ``values``' (parsed) or the default.

    Raises:
        InvalidScenario: an unknown name, or a value its option's parser rejects.
    """
    known = options()
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise InvalidScenario(f"constraints.{unknown[0]}: unknown option "
                              f"(known: {', '.join(sorted(known))})")
    return {name: option.parse(values[name]) if name in values else option.default
            for name, option in known.items()}


def build_limits(values: Mapping[str, Any]) -> tuple[Limit, ...]:
    """The limits of the normalised ``values`` (:func:`normalise`), every entry in row order,
    each checked against the control period ``values["dt"]`` (:meth:`Limit.check_period`)."""
    built: list[Limit] = []
    for entry in entries():
        built.extend(entry.build(values))
    dt = values.get("dt")
    if dt is not None:
        for limit in built:
            limit.check_period(float(dt))
    return tuple(built)


# -- parsers: validate one option's value, raising InvalidScenario naming constraints.<name> ----

def number(name: str, *, minimum: float = 0.0, positive: bool = False,
           maximum: float | None = None) -> Callable[[Any], float]:
    """A parser of a finite number ``>= minimum`` (``> 0`` when ``positive``), ``<= maximum``."""
    def parse(value: Any) -> float:
        return parse_number(value, name, minimum=minimum, positive=positive, maximum=maximum)
    return parse


def parse_number(value: object, name: str, *, minimum: float = 0.0, positive: bool = False,
                 maximum: float | None = None) -> float:
    if isinstance(value, bool):
        raise InvalidScenario(f"constraints.{name}: expected a number, got {value!r}")
    try:
        result = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidScenario(f"constraints.{name}: not a number: {value!r}") from None
    if not math.isfinite(result) or result < minimum or (positive and result <= 0.0):
        raise InvalidScenario(
            f"constraints.{name}: must be finite and {'> 0' if positive else f'>= {minimum:g}'}, "
            f"got {value!r}")
    if maximum is not None and result > maximum:
        raise InvalidScenario(f"constraints.{name}: must be <= {maximum:g}, got {value!r}")
    return result


def flag(name: str) -> Callable[[Any], bool]:
    """A parser of ``true`` / ``false``."""
    def parse(value: Any) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise InvalidScenario(f"constraints.{name}: expected true or false, got {value!r}")
        return bool(value)
    return parse


def per_joint(name: str, *, positive: bool) -> Callable[[Any], FloatArray | None]:
    """A parser of one number or one per joint (read-only array; ``None`` stays unset).

    ``positive``: each ``> 0`` (``+inf`` for none on a joint); otherwise each finite.
    """
    def parse(value: Any) -> FloatArray | None:
        return None if value is None else parse_per_joint(value, name, positive=positive)
    return parse


def parse_per_joint(value: ArrayLike, name: str, *, positive: bool) -> FloatArray:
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


def joint_values(value: FloatArray | None, name: str, dof: int) -> FloatArray | None:
    """A per-joint option as a (dof,) array (a single value repeated), or ``None``.

    Raises:
        InvalidScenario: neither 1 nor ``dof`` values.
    """
    if value is None:
        return None
    if value.size == 1:
        return np.full(dof, float(value[0]))
    if value.size != dof:
        raise InvalidScenario(
            f"constraints.{name}: has {value.size} values, expected 1 or {dof} (one per joint)")
    return value


def link_radii(value: Any) -> Mapping[str, float]:
    """Per-link capsule radii, segment name -> m (finite, >= 0), read-only (raises InvalidScenario)."""
    if not isinstance(value, Mapping):
        raise InvalidScenario(
            f"constraints.link_radii: expected a table of link = radius (m), got {value!r}")
    radii = {}
    for name, radius in value.items():
        if not isinstance(name, str) or not name:
            raise InvalidScenario(
                f"constraints.link_radii: a link name must be a non-empty string, got {name!r}")
        radii[name] = parse_number(radius, f"link_radii.{name}")
    return MappingProxyType(radii)


def _no_limits(values: Mapping[str, Any]) -> tuple[Limit, ...]:
    return ()


#: The per-step values that travel with the options (``Constraints.dt``, ``.qdot_previous``):
#: they go to the :class:`~qpredund.state.StepState`, not to a limit.
STEP_ENTRY = LimitEntry("step", (
    Option("dt", "number", 0.01, number("dt", positive=True), "s: the control period",
           scenario_key=False),
    Option("qdot_previous", "per_joint", None, per_joint("qdot_previous", positive=False),
           "rad/s: the previous command; unset: at rest", scenario_key=False),
), _no_limits, order=-1)
