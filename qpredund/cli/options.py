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


def add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    """``--engine kinematic|mujoco`` and the MuJoCo engine's ``--flexible`` and ``--physics-dt``."""
    parser.add_argument("--engine", default="kinematic", choices=["kinematic", "mujoco"],
                        help="the plant: exact integration q += qd dt (default), or MuJoCo's "
                             "physics with the arm's collision shapes and torque limits (the "
                             "extra qpredund[mujoco])")
    parser.add_argument("--flexible", default=None, choices=["sensor", "soft"],
                        help="--engine mujoco: flexible obstacles as sensed contacts without "
                             "force (default sensor) or as soft contacts")
    parser.add_argument("--physics-dt", type=float, default=None, metavar="S",
                        help="--engine mujoco: the physics step, s (default 0.001; it must divide "
                             "the scene's dt)")


def physics_options(args: argparse.Namespace):
    """The MuJoCo options of ``--flexible`` / ``--physics-dt`` (``None``: the kinematic engine);
    raises InvalidScenario when they are given without ``--engine mujoco``."""
    from ..errors import InvalidScenario

    given = {key: value for key, value in (("flexible", args.flexible),
                                           ("physics_dt", args.physics_dt)) if value is not None}
    if args.engine != "mujoco":
        if given:
            raise InvalidScenario(f"--{next(iter(given)).replace('_', '-')}: only with "
                                  f"--engine mujoco")
        return None
    from ..sim.mujoco_engine import MujocoOptions
    return MujocoOptions(**given)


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


def warn_start_inside_safety(scenario, command: str) -> None:
    """Tell stderr when a link starts closer to a rigid obstacle than the safety distance ``d_s``
    of the scenario's (or the default) collision rows: the damper rows then demand separation
    before the task may progress, and a run can stall near a task scale of 0."""
    from ..geometry import clearances
    from ..limits import ConstraintOptions

    options = scenario.constraints if scenario.constraints is not None else ConstraintOptions()
    if not scenario.obstacles:
        return
    found = clearances(scenario.robot, scenario.q0, scenario.obstacles, scenario.link_radius,
                       scenario.link_radii)
    safety = float(options.safety_distance)
    inside = sorted((c.distance, c.segment, c.obstacle_id) for c in found
                    if not c.obstacle.flexible and c.distance < safety)
    for distance, segment, obstacle in inside:
        print(f"qpredund {command}: warning: {scenario.name}: link {segment} starts "
              f"{distance * 1e3:.1f} mm from {obstacle}, inside the safety distance "
              f"{safety * 1e3:.0f} mm: the collision rows push it out first and the task may "
              f"stall (start further away, or lower constraints.safety_distance)", file=sys.stderr)

