"""``qpredund demo``: the main job on a built-in example (placeholder until the service lands).

Compares Eq. (21) with the bounded QP on the paper's planar 3-link arm at theta0.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("demo", help="closed form vs QP on the paper's arm")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..controller import Controller
    from ..examples import paper_example
    from .table import format_table

    rows = []
    for limit in (None, 0.12, 0.03):
        problem = paper_example(qdot_limit=limit)
        for method, solver in (("closed-form", "osqp"), ("qp", "osqp"), ("qp", "proxsuite")):
            result = Controller(method, solver, cross_check=True).solve(problem)
            rows.append((f"{limit}" if limit else "none", method, solver if method == "qp" else "",
                         result.status.value, result.task_scale,
                         None if result.qdot is None else ", ".join(f"{v:+.5f}" for v in result.qdot),
                         result.cross_check_max_diff))
    print(format_table(("qdot_limit", "method", "solver", "status", "task_scale", "qdot rad/s",
                        "diff vs Eq.(21)"), rows))
    return 0
