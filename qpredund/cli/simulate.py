"""``qpredund simulate``: one method on one scenario; the trace as CSV and JSON, and its plots."""

from __future__ import annotations

import argparse

from ..result import DEFAULT_SOLVER, Solver
from .options import (
    add_engine_arguments,
    add_scenario_arguments,
    output_directory,
    physics_options,
    warn_start_inside_safety,
    warn_unseen_joints,
)

DESCRIPTION = """\
Simulate a scenario with one method and write to DIR:
  trace.csv    one row per state: t, q, qd, ee position/desired/error, clearance of every link to
               every obstacle, status, solve/step time, bound activity, |qd - qd21| (QP runs)
  trace.json   the summary, every recorded array, the references per step and the scene (robot,
               obstacles, path): what `qpredund view --trace` plays back
  arm.png      stroboscopic arm configurations with the obstacles, the path and the contacts
  timeseries.png  joint velocities, end-effector error and clearances over time
and print the summary (JSON on stdout).
--engine mujoco runs the arm in MuJoCo instead of integrating q += qd dt (the extra
qpredund[mujoco]): the same controller step, the arm's collision shapes and torque limits; the
summary's "physics" and the trace's "physics" hold MuJoCo's contacts per obstacle, impact speeds,
smallest distances, commanded against achieved joint velocity and torque saturation, and a table of
them goes to stderr. A planar (2-D) scene is refused.
Exit codes: 0 done, 2 invalid scenario or arguments."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "simulate", help="simulate one method on a scenario, write trace and plots",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_arguments(parser)
    parser.add_argument("--method", default="closed-form",
                        choices=["closed-form", "closed-form-particular", "moore-penrose",
                                 "moore-penrose-particular", "qp"],
                        help="how qd is computed (default: closed-form, Eq. (21))")
    parser.add_argument("--solver", default=DEFAULT_SOLVER.value, choices=[s.value for s in Solver],
                        help=f"QP solver (method qp only; default {DEFAULT_SOLVER.value})")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    parser.add_argument("--no-plots", action="store_true", help="write the trace only")
    add_engine_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from ..errors import InvalidScenario
    from ..experiments.compare import format_physics_rows
    from ..experiments.rows import row
    from ..servo import Servo
    from ..simulation import make_plant, run_closed_loop
    from .compare import resolve_scenario

    try:
        scenario = resolve_scenario(args)
        plant = make_plant(scenario, args.engine, physics_options(args))
    except InvalidScenario as exc:
        print(f"qpredund simulate: {exc}", file=sys.stderr)
        return 2
    out = output_directory(args.out, "simulate")
    if out is None:
        return 2
    warn_unseen_joints(scenario, "simulate")
    warn_start_inside_safety(scenario, "simulate")
    servo = Servo.from_scenario(scenario, args.method, args.solver if args.method == "qp" else None)
    trace = run_closed_loop(scenario, servo, plant=plant)
    written = [trace.write_csv(out / "trace.csv"), trace.write_json(out / "trace.json")]
    if not args.no_plots:
        from ..experiments.figures import trace_figures
        written += trace_figures(trace, scenario, out)
    print(json.dumps(trace.summary(), indent=2, allow_nan=False))
    if trace.physics is not None:
        print(format_physics_rows([row(trace)]), file=sys.stderr)
    for path in written:
        print(f"wrote {path}", file=sys.stderr)
    return 0
