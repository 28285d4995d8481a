"""The ``qpredund`` command line: one module per subcommand in this package.

Each module ``qpredund/cli/<name>.py`` defines ``register(subparsers) -> None``, which adds its
parser and sets ``func`` (a callable taking the parsed ``argparse.Namespace`` and returning the exit
code). Modules are discovered, so adding a subcommand touches no other file; heavy imports belong
inside ``func`` so that ``qpredund --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import Sequence


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="qpredund",
        description="Redundant-arm velocity control with reference joint velocities: "
                    "cost (3) as a bounded QP, Eq. (21) cross-check, served over Zenoh.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # `qpredund solve ... | head` is normal use
        sys.stderr.close()
        return 0
