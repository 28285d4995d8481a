"""``qpredund robots``: the arms this install can load by name, and what one model offers."""

from __future__ import annotations

import argparse
from typing import Any

DESCRIPTION = """\
Without NAME: the arm names kind = "example-robot-data" accepts (the extra qpredund[robots]) and
the built-in models. With NAME (one of them, or a scenario file's robot with --scenario): its
joints with their limits and continuous ones, a start posture inside the limits, locked joints,
control points, link segments and every frame with its parent joint (the parents
[[robot.frames]] may name). --json prints the same as JSON.
Exit codes: 0 done, 2 unknown name or invalid scenario."""

#: Built-in models besides the example-robot-data arms: name -> robot table.
BUILTIN: dict[str, dict[str, Any]] = {"panda-bundled": {"kind": "panda"},
           "planar3": {"kind": "planar", "link_lengths": [1.0, 1.0, 1.0]}}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "robots", help="list the arms by name, or describe one (joints, limits, frames)",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name", nargs="?", help="an arm name (see the list without it)")
    parser.add_argument("--scenario", metavar="FILE", help="describe this scenario's robot")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from ..errors import InvalidScenario
    from ..robots import load_robot
    from ..robots.catalog import ARMS
    from ..robots.describe import describe_robot, format_description

    try:
        if args.scenario:
            from ..scenario import load_scenario
            robot = load_scenario(args.scenario).robot
        elif args.name is None:
            names = {"example-robot-data": sorted(ARMS), "built-in": sorted(BUILTIN)}
            if args.json:
                print(json.dumps(names, indent=2))
            else:
                print('kind = "example-robot-data", model = one of: ' + ", ".join(names[
                    "example-robot-data"]))
                print("built-in: " + ", ".join(names["built-in"])
                      + " (planar3: kind = \"planar\"; panda-bundled: kind = \"panda\")")
                print("qpredund robots NAME describes one")
            return 0
        elif args.name in BUILTIN:
            robot = load_robot(BUILTIN[args.name])
        elif args.name in ARMS:
            robot = load_robot({"kind": "example-robot-data", "model": args.name})
        else:
            raise InvalidScenario(f"unknown arm {args.name!r} (known: "
                                  f"{', '.join(sorted(ARMS) + sorted(BUILTIN))})")
    except InvalidScenario as exc:
        print(f"qpredund robots: {exc}", file=sys.stderr)
        return 2
    data = describe_robot(robot)
    print(json.dumps(data, indent=2) if args.json else format_description(data))
    return 0
