"""``qpredund scenes``: every bundled scene's QP runs against issue 11's "Done when"."""

from __future__ import annotations

import argparse

from .options import add_engine_arguments, physics_options

DESCRIPTION = """\
Run the QP runs of every bundled constraint scene (qpredund.experiments.scenes.bundled_scenes: the built-in
scenarios, each [sweep] magnitude, and the scenario files of a checkout's configs/, each with its
[constraints] or the defaults) and check each row against issue 11's "Done when"
(qpredund.experiments.scenes.done_when_misses): every step answered by the QP, no rigid contact, no impact
above its limit, no limit violated (accelerations up to the reported relaxation), no joint
jumping between opposite velocity limits, the end within 2 mm of the path's last point and the
hand within 5 mm of the path. Runs: the QP with limits only (default solver) and with the
collision rows (every solver: DAQP, the default, ProxSuite and OSQP).
--engine mujoco runs them in MuJoCo (the extra qpredund[mujoco]) and holds each run also to what
MuJoCo saw (no rigid contact and no impact over its limit with the collision rows, the joint
velocity tracking within its bound), with the physics table after the main one; a scene MuJoCo
cannot run (a planar arm) gets a line saying why (JSON: "skipped").
Exit codes: 0 done (1 with --check when a criterion is missed), 2 invalid arguments."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "scenes", help="every bundled scene against issue 11's criteria", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", nargs="+", metavar="LABEL",
                        help="scene labels to run (e.g. harvest_panda paper_contrast:a)")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    parser.add_argument("--check", action="store_true", help="exit 1 when a criterion is missed")
    add_engine_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from ..errors import InvalidScenario
    from ..experiments.compare import format_physics_rows
    from ..experiments.scenes import (
        bundled_scenes,
        done_when_misses,
        format_done_when_rows,
        run_scene,
        scene_rows,
        scene_runs,
    )
    from ..result import Method

    scenes = bundled_scenes()
    if args.only:
        known = {label for label, _ in scenes}
        unknown = sorted(set(args.only) - known)
        if unknown:
            print(f"qpredund scenes: --only: unknown {', '.join(unknown)} "
                  f"(known: {', '.join(sorted(known))})", file=sys.stderr)
            return 2
        scenes = [(label, s) for label, s in scenes if label in args.only]
    from ..simulation import make_plant

    physics = physics_options(args)
    rows = []
    skipped = []
    for label, scenario in scenes:
        try:
            make_plant(scenario, args.engine, physics)
        except InvalidScenario as exc:   # a scene this engine cannot run: say why, go on
            skipped.append({"scene": label, "engine": args.engine, "skipped": str(exc)})
            continue
        runs = [r for r in scene_runs(scenario) if r.method is Method.QP]
        for row in scene_rows(run_scene(scenario, runs, engine=args.engine, physics=physics)):
            row.update(scene=label, misses=done_when_misses(row))
            rows.append(row)
    missed = sum(bool(r["misses"]) for r in rows)
    if args.json:
        print(json.dumps(rows + skipped, indent=2, allow_nan=False))
    else:
        if rows:
            print(format_done_when_rows(rows))
        physics_table = format_physics_rows(rows)
        if physics_table:
            print()
            print(physics_table)
        for entry in skipped:
            print(f"{entry['scene']}: not run with --engine {args.engine}: {entry['skipped']}")
        print(f"{len(rows) - missed} of {len(rows)} runs meet every criterion"
              + (f"; {len(skipped)} scenes not run" if skipped else ""))
    return 1 if args.check and missed else 0
