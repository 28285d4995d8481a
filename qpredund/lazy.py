"""Frozen-dataclass fields computed on first read (the controller's ``Result``, the problem's QP).

A field declared ``name: T = derived(default)`` is an ordinary dataclass field: ``__init__`` sets
it, equality, ``repr`` and ``dataclasses.replace`` read it. An instance built without
``__init__`` (``cls.__new__`` and its ``__dict__`` filled, as the hot path does) may instead carry
``_derivation`` (:data:`Derivation`): the first read of a derived field calls it, stores every
field it returns and drops it (with whatever it held). Deterministic: two threads reading at once
compute the same values, and either's store is the other's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import MISSING, fields
from typing import Any, Generic, TypeVar, cast

T = TypeVar("T")
#: The derived fields of one instance, ``name -> value``, computed when first asked for.
Derivation = Callable[[], dict[str, Any]]


class _Derived(Generic[T]):
    """The descriptor of a derived field (non-data: once the value is in the instance
    ``__dict__``, it is an ordinary attribute and this is never called for it again)."""

    def __init__(self, default: T) -> None:
        self.default = default

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, instance: object, owner: type | None = None) -> T:
        if instance is None:
            # the dataclass reads the field's default here; AttributeError: no default
            if self.default is MISSING:
                raise AttributeError(self.name)
            return self.default
        state = instance.__dict__
        derivation = state.get("_derivation")
        if derivation is not None:
            state.update(derivation())
            state.pop("_derivation", None)
        try:
            return cast(T, state[self.name])
        except KeyError:
            raise AttributeError(self.name) from None


def derived(default: Any = MISSING) -> Any:
    """The default of a derived field (:class:`_Derived`); without ``default`` the field stays
    required in ``__init__``."""
    return _Derived(default)


def materialised(instance: object) -> dict[str, Any]:
    """Every dataclass field of ``instance`` by name, derived ones computed (``__getstate__`` of
    a class with derived fields: pickle and copy keep values, not the derivation)."""
    return {f.name: getattr(instance, f.name) for f in fields(cast(Any, instance))}
