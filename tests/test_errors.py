"""One error tree (issue 24, item 3): every exception class of the package is a ``QpredundError``,
and the wire status of an error reply is decided by the exception's type, in one table."""

from __future__ import annotations

import ast
import builtins
from pathlib import Path

import pytest

from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.errors import InvalidProblem, InvalidRequest, InvalidScenario, QpredundError, StaleWorld
from qpredund.service.config import ConfigError
from qpredund.wire import ERROR_TO_PROTO, error_response, error_status

PACKAGE = Path(__file__).resolve().parents[1] / "qpredund"

#: Exception classes outside the tree, with the reason (none: an entry needs its reason).
KNOWN_OUTSIDE: dict[str, str] = {}


def _base_names(node: ast.ClassDef) -> list[str]:
    names = []
    for base in node.bases:
        if isinstance(base, ast.Name):
            names.append(base.id)
        elif isinstance(base, ast.Attribute):
            names.append(base.attr)
    return names


def exception_classes(files: dict[str, str]) -> dict[str, tuple[str, list[str]]]:
    """Every class of ``files`` (path -> source) that is an exception: a builtin exception, a base
    named ``...Error``/``...Exception`` from elsewhere, or a class found so: name -> (path, bases)."""
    classes = {node.name: (path, _base_names(node))
               for path, source in files.items()
               for node in ast.walk(ast.parse(source)) if isinstance(node, ast.ClassDef)}

    def foreign_exception(name: str) -> bool:
        value = getattr(builtins, name, None)
        if isinstance(value, type):
            return issubclass(value, BaseException)
        return name not in classes and name.endswith(("Error", "Exception"))

    found: dict[str, tuple[str, list[str]]] = {}
    grew = True
    while grew:
        grew = False
        for name, (path, bases) in classes.items():
            if name not in found and any(b in found or foreign_exception(b) for b in bases):
                found[name] = (path, bases)
                grew = True
    return found


def outside_the_tree(found: dict[str, tuple[str, list[str]]]) -> dict[str, str]:
    """The classes of :func:`exception_classes` with no ``QpredundError`` (or, for a warning,
    ``QpredundWarning``) among their ancestors."""
    def in_tree(name: str, seen: frozenset[str] = frozenset()) -> bool:
        # warnings are a tree of their own (QpredundWarning): told, never raised as errors
        if name in ("QpredundError", "QpredundWarning"):
            return True
        if name not in found or name in seen:
            return False
        return any(in_tree(b, seen | {name}) for b in found[name][1])
    return {name: path for name, (path, _) in found.items() if not in_tree(name)}


def _sources() -> dict[str, str]:
    root = PACKAGE.parent
    return {str(p.relative_to(root)): p.read_text() for p in sorted(PACKAGE.rglob("*.py"))
            if "_generated" not in p.parts}


def test_every_exception_class_is_a_qpredund_error() -> None:
    outside = outside_the_tree(exception_classes(_sources()))
    assert outside == KNOWN_OUTSIDE, (
        "every exception class derives from qpredund.errors.QpredundError "
        f"(outside the tree: {outside})")


def test_the_tree_check_finds_an_exception_outside_it() -> None:
    files = {"a.py": "class QpredundError(Exception): ...\n"
                     "class Good(QpredundError, ValueError): ...\n"
                     "class Deeper(Good): ...\n"
                     "class Stray(RuntimeError): ...\n"
                     "class AlsoStray(Stray): ...\n"
                     "class Foreign(LinAlgError): ...\n"
                     "class NotAnError: ...\n"}
    found = exception_classes(files)
    assert set(found) == {"QpredundError", "Good", "Deeper", "Stray", "AlsoStray", "Foreign"}
    assert outside_the_tree(found) == {"Stray": "a.py", "AlsoStray": "a.py", "Foreign": "a.py"}


class _NarrowRequestError(InvalidRequest):
    """A kind the table does not list: it takes its base's status."""


@pytest.mark.parametrize("exc", [
    InvalidProblem("q: has 2 values, expected 3"),
    InvalidRequest("payload: empty"),
    InvalidScenario("robot.kind: unknown"),
    StaleWorld("canopy", 1000.25, 3, 0.7, 0.5, "<prefix>/worlds/canopy/obstacles"),
    _NarrowRequestError("robot: unknown robot 'x'"),
])
def test_a_request_error_is_an_invalid_request_reply_with_its_message(exc: QpredundError) -> None:
    response = error_response(exc, seq=7)
    assert response.status == pb.STATUS_INVALID_REQUEST == error_status(exc)
    assert response.message == str(exc) and response.seq == 7


def test_any_other_exception_is_an_internal_error() -> None:
    for exc in (RuntimeError("boom"), ConfigError("defaults.method: unknown")):
        assert error_status(exc) is None
        response = error_response(exc)
        assert response.status == pb.STATUS_SOLVER_FAILED
        assert response.message == f"internal error: {type(exc).__name__}: {exc}"


def test_the_table_lists_error_types_only() -> None:
    assert all(issubclass(kind, QpredundError) for kind in ERROR_TO_PROTO)


def test_a_stale_world_names_the_world_its_age_and_where_to_publish() -> None:
    exc = StaleWorld("canopy", 1000.25, 3, 0.7, 0.5, "<prefix>/worlds/canopy/obstacles")
    assert (exc.name, exc.stamp, exc.seq, exc.age, exc.max_age) == ("canopy", 1000.25, 3, 0.7, 0.5)
    assert str(exc) == ("world: 'canopy' is stale: received 0.700 s ago > max_age 0.5 s (stamp "
                        "1000.250000, seq 3); publish a fresh World on "
                        "<prefix>/worlds/canopy/obstacles")
