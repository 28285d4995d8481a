"""``qpredund compare``: every method on the same scenario, as a table or JSON rows."""

from __future__ import annotations

import argparse

from .options import (
    add_engine_arguments,
    add_scenario_arguments,
    physics_options,
    warn_start_inside_safety,
    warn_unseen_joints,
)

DESCRIPTION = """\
Simulate one scenario with every method: Eq. (21) (closed-form, Fig. 2), its particular part
(closed-form-particular, Fig. 3), the Moore-Penrose variants (Figs. 4-5) and the bounded QP with
OSQP and with ProxSuite. Print one row per run.
--json prints a list of rows with the keys method, solver (proto enum names; solver "" for the
non-QP methods), collided, min_clearance_m, max_ee_error_m, max_abs_qdot,
max_qdot_diff_vs_closed_form (QP rows: the largest per-step |qd - qd21| in rad/s, with Eq. (21)
on the same state; 0 for closed-form itself; null for the other closed forms), mean_step_us, plus
extras (see qpredund.experiments.rows).
--constraints adds the default constraint rows (qpredund.limits) to a scenario without a
[constraints] table; a scenario with constraints is compared as a constraint scene: Eq. (21),
the QP with joint limits only, the QP with collision constraints (DAQP, ProxSuite, OSQP), with rigid
contacts, clearances, impact speeds, tracking, limit violations and solve times (qpredund.experiments.scenes).
--sweep runs every magnitude of the scenario's [sweep] (Figs. 6-7: a < b < c < d) with the six
runs and the QP with the default collision constraints (DAQP, ProxSuite, OSQP); rows add variant and
constraints (qpredund.experiments.compare.compare_sweep).
Every row reports the path metrics: time-lag error against the nominal-time target, distance
from the path, the run's duration (a scaled step slows the path's clock) and the largest
|qd_k - qd_k-1|.
--engine mujoco runs every run in MuJoCo (the extra qpredund[mujoco]; a planar scene is refused)
and adds the physics table: MuJoCo's rigid contacts, smallest distance to a rigid obstacle
against the link model's clearance, impact speeds, joint velocity tracking and torque
saturation (rows: "engine" and "physics").
Exit codes: 0 done, 2 invalid scenario or arguments."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compare", help="every method on one scenario (table or --json)", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_arguments(parser)
    parser.add_argument("--constraints", action="store_true",
                        help="compare as a constraint scene, with the default constraint rows "
                             "when the scenario has no [constraints] table")
    parser.add_argument("--sweep", action="store_true",
                        help="every [sweep] magnitude, with the constrained QP too")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    add_engine_arguments(parser)
    parser.set_defaults(func=run)


def resolve_scenario(args: argparse.Namespace):
    """The scenario of ``--scenario`` with ``--magnitude`` / ``--variant`` (and ``--constraints``)."""
    scenario = _resolve_variant(args)
    if getattr(args, "constraints", False) and scenario.constraints is None:
        from ..experiments.scenes import default_constraints
        scenario = scenario.with_constraints(default_constraints(scenario))
    return scenario


def _resolve_variant(args: argparse.Namespace):
    from ..errors import InvalidScenario
    from ..scenario import load_scenario

    scenario = load_scenario(args.scenario)
    magnitude = getattr(args, "magnitude", None)
    variant = getattr(args, "variant", None)
    if magnitude is not None and variant is not None:
        raise InvalidScenario("--magnitude and --variant: give at most one")
    if variant is not None:
        for label, _, sweep_scenario in scenario.sweep():
            if label == variant:
                return sweep_scenario
        known = ", ".join(scenario.sweep_labels) or "none"
        raise InvalidScenario(f"--variant: unknown label {variant!r} of {scenario.name} (known: {known})")
    if magnitude is not None:
        return scenario.with_reference_magnitude(magnitude)
    return scenario


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from ..errors import InvalidScenario
    from ..experiments.compare import compare, compare_sweep, format_physics_rows, format_rows
    from ..simulation import make_plant

    try:
        scenario = resolve_scenario(args)
        if args.sweep and (args.constraints or args.magnitude is not None or args.variant):
            raise InvalidScenario("--sweep: runs every magnitude; give no --magnitude, --variant "
                                  "or --constraints with it")
        physics = physics_options(args)
        make_plant(scenario, args.engine, physics)   # a scene the engine refuses, before any run
        warn_unseen_joints(scenario, "compare")
        warn_start_inside_safety(scenario, "compare")
        rows = (compare_sweep(scenario, engine=args.engine, physics=physics) if args.sweep
                else compare(scenario, engine=args.engine, physics=physics))
    except InvalidScenario as exc:
        print(f"qpredund compare: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rows, indent=2, allow_nan=False))
    else:
        magnitude = scenario.nominal_magnitude()
        extra = f", reference magnitude {magnitude:g} m/s" if magnitude is not None else ""
        if args.sweep:
            extra = ", reference magnitudes " + ", ".join(
                f"{label} = {value:g}" for label, value in zip(scenario.sweep_labels,
                                                               scenario.sweep_magnitudes)) + " m/s"
        print(f"scenario {scenario.name}: {scenario.steps} steps of {scenario.dt:g} s{extra}")
        print(format_rows(rows))
        physics_table = format_physics_rows(rows)
        if physics_table:
            print()
            print(physics_table)
    return 0
