"""The import layers of ``qpredund/`` (issue 24, item 3): no circle between files, no import upward.

Read from the source with :mod:`ast`; nothing is imported. Every import counts, the strict choice:
at module level, inside functions (a lazy import, kept so that ``qpredund --help`` stays fast, is a
dependency all the same) and under ``if TYPE_CHECKING:`` (an annotation depends on what it names).
``from a.b import c`` is an arrow to the module ``a.b.c`` when that is a file of the package, else
to ``a.b``; the parent packages that Python initialises on the way are not arrows (else every file
would depend on its package's ``__init__.py`` and, through it, on its siblings). Imports made by
``importlib`` at run time (the discovery of subcommands in ``cli/__init__.py``) are not read.

:data:`LAYERS` is the order, bottom first. A file may import its own group and the layers below
it, never a layer above, nor a sibling group of its own layer (siblings stand side by side: the
service and the experiments know nothing of each other). A pattern is a path below ``qpredund/``:
``"name.py"`` one file, ``"name/"`` a folder and everything in it; the longest pattern that matches
a file places it, and every file must be placed. The known violations of today are listed with
their reason in :data:`KNOWN_UPWARD` and :data:`KNOWN_CIRCLES`; an entry that no longer occurs
fails the test too, so the lists only shrink.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "qpredund"

#: Bottom first; each layer maps a group's name to its patterns. Siblings (two groups of one layer)
#: may not import each other.
LAYERS: tuple[dict[str, tuple[str, ...]], ...] = (
    {"base": ("errors.py", "lazy.py", "arrays.py", "messages.py", "_generated/")},
    # the kinematic models and the obstacles they are measured against
    {"kinematics": ("geometry/", "robots/", "trajectory.py")},
    # what one solve is asked and answers; the numeric kernel (kkt.py) and the dense QP (qp.py)
    # under both Eq. (21) and the solvers
    {"problem": ("problem.py", "result.py", "posture.py", "examples.py", "kkt.py", "qp.py")},
    # one step's state, the cost terms and the limits built on it, and the one builder of a step
    {"step": ("state.py", "terms/", "limits/", "references.py", "reachability.py", "step.py")},
    {"formulation": ("formulation.py", "solvers/")},
    {"controller": ("controller.py", "closed_form.py")},
    # the request path and the loop side, side by side: the step API over the controller (built
    # from a scenario), the closed loop and its plants (sim/: MuJoCo); "__init__.py": the
    # package's face (Controller, formulate, Problem, and the Servo loaded when first named)
    {"request": ("wire.py", "dispatch.py"),
     "loop": ("scenario.py", "servo.py", "simulation.py", "sim/", "__init__.py")},
    {"experiments": ("experiments/",), "service": ("service/",)},
    # the client speaks the service's keys, Zenoh configuration and world messages (service/keys.py,
    # config.py, world.py), so it stands above the service, which never imports it
    {"client": ("client.py", "remote.py"), "viewer": ("viewer/",)},
    {"bench": ("bench/",)},
    {"cli": ("cli/", "__main__.py")},
)

#: Imports that run upward (importer, imported) today, with the reason (none since the one model
#: path: an entry added here needs its reason).
KNOWN_UPWARD: dict[tuple[str, str], str] = {}

#: Circles of files today, with the reason (none).
KNOWN_CIRCLES: dict[frozenset[str], str] = {}


def _module_files(package: Path) -> dict[str, str]:
    """Dotted module name (``qpredund.geometry.obstacles``) -> file below ``package``."""
    files = {}
    for path in sorted(package.rglob("*.py")):
        relative = path.relative_to(package)
        parts = [package.name, *relative.with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        files[".".join(parts)] = relative.as_posix()
    return files


def _imported_names(tree: ast.AST, module: str, is_package: bool) -> Iterable[tuple[str, str]]:
    """``(module, name)`` of every import in ``tree``, relative ones resolved (``name`` is ``""``
    for ``import a.b``)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, ""
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                yield target, alias.name


def import_graph(package: Path) -> dict[str, set[str]]:
    """File -> the files of the package it imports (module docstring), paths below ``package``."""
    files = _module_files(package)

    def owner(name: str) -> str | None:  # the file of a module, or of its nearest enclosing one
        while name and name not in files:
            name = name.rpartition(".")[0]
        return files.get(name)

    graph: dict[str, set[str]] = {}
    for module, path in files.items():
        tree = ast.parse((package / path).read_text(), filename=path)
        arrows = set()
        for target, name in _imported_names(tree, module, path.endswith("__init__.py")):
            if target.split(".")[0] != package.name:
                continue
            found = files.get(f"{target}.{name}") if name else None
            found = found or owner(target)
            if found is not None and found != path:
                arrows.add(found)
        graph[path] = arrows
    return graph


def circles(graph: Mapping[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one file (Tarjan, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next((c for c in children if c in graph), None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(frozenset(component))
    return found


def placement(path: str, layers: Sequence[Mapping[str, Sequence[str]]]) -> tuple[int, str] | None:
    """``(layer index, group)`` of the longest pattern that matches ``path``, or ``None``."""
    best: tuple[int, int, str] | None = None
    for level, groups in enumerate(layers):
        for group, patterns in groups.items():
            for pattern in patterns:
                matches = path.startswith(pattern) if pattern.endswith("/") else path == pattern
                if matches and (best is None or len(pattern) > best[0]):
                    best = (len(pattern), level, group)
    return None if best is None else (best[1], best[2])


def upward_imports(graph: Mapping[str, set[str]], layers: Sequence[Mapping[str, Sequence[str]]]
                   ) -> dict[tuple[str, str], str]:
    """Every arrow to a higher layer or to a sibling group: ``(importer, imported) -> why``."""
    found = {}
    for importer, imported in ((a, b) for a in graph for b in graph[a]):
        here, there = placement(importer, layers), placement(imported, layers)
        if here is None or there is None:
            continue
        if there[0] > here[0]:
            found[(importer, imported)] = f"{here[1]} (layer {here[0]}) imports {there[1]} " \
                                          f"(layer {there[0]})"
        elif there[0] == here[0] and there[1] != here[1]:
            found[(importer, imported)] = f"{here[1]} imports its sibling {there[1]}"
    return found


def test_every_file_has_a_layer() -> None:
    unplaced = sorted(p for p in import_graph(PACKAGE) if placement(p, LAYERS) is None)
    assert not unplaced, f"place these files in LAYERS: {unplaced}"


def test_no_circle_between_files() -> None:
    found = set(circles(import_graph(PACKAGE)))
    new = [sorted(c) for c in found - set(KNOWN_CIRCLES)]
    gone = [sorted(c) for c in set(KNOWN_CIRCLES) - found]
    assert not new, f"files that import each other in a circle: {new}"
    assert not gone, f"no longer a circle: remove it from KNOWN_CIRCLES: {gone}"


def test_no_import_upward() -> None:
    found = upward_imports(import_graph(PACKAGE), LAYERS)
    new = {arrow: why for arrow, why in found.items() if arrow not in KNOWN_UPWARD}
    gone = sorted(set(KNOWN_UPWARD) - set(found))
    assert not new, f"imports from a higher layer or a sibling group: {new}"
    assert not gone, f"no longer upward: remove it from KNOWN_UPWARD: {gone}"


# -- the detectors on small synthetic trees: they find what they must --------------------------


def _write(root: Path, files: Mapping[str, str]) -> Path:
    package = root / "pkg"
    for path, source in files.items():
        (package / path).parent.mkdir(parents=True, exist_ok=True)
        (package / path).write_text(source)
    return package


def test_the_graph_counts_every_kind_of_import(tmp_path: Path) -> None:
    package = _write(tmp_path, {
        "__init__.py": "from .low import Thing\n",
        "low.py": "import numpy\nThing = 1\n",
        "mid.py": "from . import low\nimport pkg.sub.leaf\n",
        "lazy.py": "def f():\n    from .sub import leaf\n    return leaf\n",
        "typed.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .mid import low\n",
        "sub/__init__.py": "",
        "sub/leaf.py": "from ..low import Thing\nfrom .. import lazy\n",
    })
    assert import_graph(package) == {
        "__init__.py": {"low.py"}, "low.py": set(), "mid.py": {"low.py", "sub/leaf.py"},
        "lazy.py": {"sub/leaf.py"}, "typed.py": {"mid.py"}, "sub/__init__.py": set(),
        "sub/leaf.py": {"low.py", "lazy.py"}}


def test_the_detectors_find_a_new_circle_and_an_upward_import() -> None:
    graph = {"a.py": {"b.py"}, "b.py": {"c/x.py"}, "c/x.py": {"a.py"}, "c/y.py": {"c/x.py"},
             "d.py": {"a.py"}, "e.py": {"d.py"}}
    assert circles(graph) == [frozenset({"a.py", "b.py", "c/x.py"})]
    assert circles({"a.py": {"b.py"}, "b.py": set()}) == []
    layers = ({"low": ("a.py", "b.py")}, {"mid": ("c/",), "side": ("e.py",)},
              {"top": ("d.py", "c/x.py")})
    assert placement("c/y.py", layers) == (1, "mid")
    assert placement("c/x.py", layers) == (2, "top")  # the longer pattern wins
    assert placement("f.py", layers) is None
    assert set(upward_imports(graph, layers)) == {("b.py", "c/x.py"), ("c/y.py", "c/x.py"),
                                                  ("e.py", "d.py")}
    assert upward_imports({"e.py": {"c/y.py"}, "c/y.py": set()}, layers) == {
        ("e.py", "c/y.py"): "side imports its sibling mid"}
