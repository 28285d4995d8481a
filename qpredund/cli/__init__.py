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
from collections.abc import Sequence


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


#: Longest error line printed (a server's start-up log can be long; its last line says why).
MAX_ERROR_CHARS = 2000


def error_line(command: str, exc: BaseException) -> str:
    """``qpredund <command>: <message>`` on one line, whitespace runs (newlines) folded to one space."""
    message = " ".join(str(exc).split()) or type(exc).__name__
    if len(message) > MAX_ERROR_CHARS:
        message = message[:MAX_ERROR_CHARS // 2] + " ... " + message[-MAX_ERROR_CHARS // 2:]
    return f"qpredund {command}: {message}"


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand. A user error (a bad scenario, config, request or file, an unknown robot,
    a server that does not answer or start: :class:`~qpredund.errors.QpredundError`, ``OSError``)
    is printed as one line on stderr with exit code 2, never a traceback;
    argparse's own usage errors exit with 2 as well."""
    args = build_parser().parse_args(argv)
    from ..errors import QpredundError

    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # `qpredund solve ... | head` is normal use
        sys.stderr.close()
        return 0
    except (QpredundError, OSError) as exc:
        print(error_line(args.command, exc), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"qpredund {args.command}: interrupted", file=sys.stderr)
        return 130
