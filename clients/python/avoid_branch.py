#!/usr/bin/env python3
"""A UR5 lowers its tool past a rigid branch under its forearm, kept off it by the server's
collision rows (model mode, obstacles and constraints in every request).

    python clients/python/avoid_branch.py --spawn      # starts `qpredund serve --config
                                                       #   configs/serve_ur5.toml`, stops it after
    qpredund serve --config configs/serve_ur5.toml &   # or against a running server:
    python clients/python/avoid_branch.py --connect tcp/127.0.0.1:7447

The scene is ``configs/ur5_branch.toml``: the tool goes down 13 cm in 3 s; the branch (a capsule of
1.5 cm radius) runs 9 cm under the forearm, and the links count as capsules of 4 cm radius. At each
10 ms step the client sends ``q``, the end-effector velocity that tracks the path, the branch and
``constraints = {collision, position limits, link radius, dt}`` with the previous command as
``qdot_previous``; the server builds the velocity-damper rows ``n' J_p qd >= -xi (d - d_s)/(d_i - d_s)``
at ``q`` from its own model and solves the QP. The client's model (the same URDF) only measures
the tool's position for tracking and the clearance for the report.

The same loop runs twice, without and with the constraints, and prints the closest approach of each
link to the branch: without them the forearm goes into it; with them it stays at the safety
distance d_s = 2 cm, and since the goal cannot be reached from there without touching the branch,
the server scales the end-effector speed down (status ``scaled``) and the tool stops short of it.
Exit code 0 when the constrained run never touches the branch.
Only public modules are used: ``qpredund.client``, ``qpredund.messages``, ``qpredund.scenario``,
``qpredund.geometry``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from qpredund import messages
from qpredund.client import Client, ClientError, model_request
from qpredund.geometry import clearances
from qpredund.scenario import load_scenario

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def run(client: Client, robot: str, scenario, constrained: bool
        ) -> tuple[float, str, int, int, float]:
    """The closed loop; returns (smallest clearance m, the segment it was on, unanswered steps,
    steps with the end-effector speed scaled down, the final distance to the goal m)."""
    model = scenario.robot                              # the client's copy of the kinematics
    q = np.array(scenario.q0)
    previous = np.zeros(model.dof)
    closest, where, unanswered, scaled = np.inf, "", 0, 0
    constraints = {"collision": True, "position_limits": True, "dt": scenario.dt,
                   "link_radius": scenario.link_radius} if constrained else None
    for k in range(scenario.steps):
        t = k * scenario.dt
        x_desired, xdot_desired, _ = scenario.path(t)
        ee_velocity = xdot_desired + scenario.tracking_gain * (x_desired - model.ee_pose(q))
        request = model_request(
            robot, q, ee_velocity, scenario.references(q), scenario.weights,
            obstacles=scenario.obstacles if constrained else (), constraints=constraints,
            qdot_previous=previous if constrained else None, client_id=f"branch-{constrained}",
            seq=k + 1)
        response = client.solve(request)
        if response.status in (messages.STATUS_OK, messages.STATUS_SCALED):
            qdot = np.asarray(response.qdot)
            scaled += response.status == messages.STATUS_SCALED
        else:                                           # no command: hold still this cycle
            qdot, unanswered = np.zeros(model.dof), unanswered + 1
        previous = qdot
        q = q + qdot * scenario.dt
        for c in clearances(model, q, scenario.obstacles, scenario.link_radius):
            if c.distance < closest:
                closest, where = c.distance, c.segment
    goal = scenario.path(scenario.duration)[0]
    return closest, where, unanswered, scaled, float(np.linalg.norm(goal - model.ee_pose(q)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    parser.add_argument("--robot", default="ur5", help="served robot (default ur5)")
    parser.add_argument("--scenario", default=str(CONFIGS / "ur5_branch.toml"))
    parser.add_argument("--spawn", action="store_true",
                        help="start a server with configs/serve_ur5.toml on a free port")
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario)
    server = None
    if args.spawn:
        from qpredund.service.process import start_server
        server = start_server(config=CONFIGS / "serve_ur5.toml")
        args.connect = [server.endpoint]
    try:
        with Client(connect=args.connect or None, timeout=2.0) as client:
            results = {constrained: run(client, args.robot, scenario, constrained)
                       for constrained in (False, True)}
    except ClientError as exc:
        print(f"avoid_branch: {exc}", file=sys.stderr)
        return 2
    finally:
        if server is not None:
            server.stop()
    for constrained, (closest, where, unanswered, scaled, short) in results.items():
        label = "with the collision rows" if constrained else "without constraints"
        verdict = "TOUCHES the branch" if closest <= 0.0 else "clear of the branch"
        print(f"{label:24s} closest approach {closest * 1e3:6.1f} mm ({where}): {verdict}; tool "
              f"{short * 1e3:.1f} mm from its goal at the end; {scaled} steps scaled, "
              f"{unanswered} without a command")
    return 0 if results[True][0] > 0.0 else 1


if __name__ == "__main__":
    sys.exit(main())
