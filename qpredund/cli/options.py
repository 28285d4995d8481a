"""Options and checks shared by several subcommands (no register(): not a subcommand)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_scenario_arguments(parser: argparse.ArgumentParser, *, variants: bool = True) -> None:
    """``--scenario NAME|FILE`` and, with ``variants``, ``--magnitude`` / ``--variant``."""
    parser.add_argument("--scenario", default="paper", metavar="NAME|FILE",
                        help="a built-in scenario name (default: paper) or a scenario .toml file")
    if variants:
        parser.add_argument("--magnitude", type=float, metavar="M/S",
                            help="set every explicit reference to this magnitude (same directions)")
        parser.add_argument("--variant", metavar="LABEL",
                            help="a [sweep] label of the scenario (paper: a, b, c, d)")


def output_directory(path: str, command: str) -> Path | None:
    """``path`` created (with parents), or ``None`` after telling stderr why it cannot be."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"qpredund {command}: --out: cannot create {str(out)!r} ({exc.strerror or exc})",
              file=sys.stderr)
        return None
    return out


def warn_unseen_joints(scenario, command: str) -> None:
    """Tell stderr when the scenario's terms leave a joint unseen at ``q0`` (Sigma1^ singular: the
    closed forms will answer ``singular``), naming the joints and the fix."""
    import numpy as np

    from ..robots.observability import describe_unseen, unseen_terms_joints

    step = scenario.step_spec(constraints=False).at(scenario.q0,
                                                    np.zeros(scenario.robot.ee_task_size))
    sentence = describe_unseen(unseen_terms_joints(step.equality[0], step.reference_terms,
                                                   scenario.robot.joint_names))
    if sentence:
        print(f"qpredund {command}: warning: {scenario.name}: robot {scenario.robot.name!r}: "
              f"{sentence}", file=sys.stderr)
