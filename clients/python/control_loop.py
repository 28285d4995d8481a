#!/usr/bin/env python3
"""A control loop that drives the paper scenario through a running ``qpredund serve`` (model mode).

    qpredund serve &                                   # planar3 and panda on tcp/127.0.0.1:7447
    python clients/python/control_loop.py              # or: --connect tcp/HOST:PORT --robot NAME
    python clients/python/control_loop.py --spawn      # starts (and stops) a server of its own

At every control step (10 ms in the paper scenario) the loop

1. reads the arm's joint positions ``q`` (here: integrates its own commands);
2. computes the end-effector velocity ``Xd_n = xdot_d + K (x_d - x)`` that tracks the path, and,
   for explicit references (the paper scenario), the reference velocity ``Xd_i`` of each point;
3. sends ``q``, ``Xd_n`` and the references to ``qpredund/robots/<robot>/solve`` (for references
   from obstacles, e.g. ``--scenario harvest_panda`` on a server of that robot, the obstacles and
   ``references.from_obstacles`` instead: the server applies the reference law at ``q``): the
   server computes the Jacobians from its model and solves cost (3) under ``J_n qd = Xd_n`` and the
   joint-velocity bounds;
4. commands the ``qd`` it gets back, and advances the path's clock by ``s dt`` (``s`` the reply's
   ``task_scale``, 0 without a ``qd``): a step slowed to fit the limits slows the path too, so the
   arm arrives later instead of falling behind its target.

It runs the scenario with every method of ``qpredund compare`` (Eq. (21), its particular part,
both Moore-Penrose variants, the QP with OSQP and with ProxSuite) and prints the same table, with
the whole step (round trip included) as the mean step time.
The loop itself is :func:`qpredund.remote.simulate_remote`; :func:`one_step` below shows a
single step written out.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from qpredund import messages as pb
from qpredund.client import Client, ClientError, model_request
from qpredund.experiments.compare import RUNS, compare_table
from qpredund.remote import check_robot, reference_request, simulate_remote
from qpredund.scenario import load_scenario
from qpredund.wire import obstacle_to_proto


def one_step(client: Client, robot: str, scenario, q: np.ndarray, tau: float
             ) -> tuple[np.ndarray, float]:
    """One control step written out: state and path clock ``tau`` (s) in, the joint velocity
    command (rad/s) and the clock's next value out."""
    x = scenario.robot.ee_pose(q)                       # forward kinematics of the client's model
    x_desired, xdot_desired, _ = scenario.path(tau)     # where the gripper should be, and how fast
    ee_velocity = xdot_desired + scenario.tracking_gain * (x_desired - x)
    if scenario.reference_source == "obstacles":        # the server applies the reference law at q
        request = model_request(robot, q, ee_velocity, None, seq=1,
                                qdot_min=scenario.velocity_floor, qdot_max=scenario.velocity_limit)
        request.references.CopyFrom(reference_request(scenario))
        request.obstacles.extend(obstacle_to_proto(o) for o in scenario.obstacles)
    else:                                               # explicit: a direction and a speed per point
        references = scenario.references(q)             # {"link1": Xd_1, "link2": Xd_2}, m/s
        request = model_request(robot, q, ee_velocity, references, scenario.weights, seq=1,
                                qdot_min=scenario.velocity_floor, qdot_max=scenario.velocity_limit)
    response = client.solve(request)                    # raises on an error reply or no reply
    if response.status not in (pb.STATUS_OK, pb.STATUS_SCALED):
        return np.zeros_like(q), tau                    # no command: hold still, the path waits
    # a scaled reply moved the gripper at s times the asked speed: the path's clock does the same
    return np.asarray(response.qdot), tau + response.task_scale * scenario.dt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                        help="server endpoint (default tcp/127.0.0.1:7447)")
    parser.add_argument("--robot", default="planar3", help="served robot (default planar3)")
    parser.add_argument("--scenario", default="paper", help="built-in scenario name or TOML file")
    parser.add_argument("--spawn", action="store_true",
                        help="start a server on a free loopback port for this run, stop it after")
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario)

    server = None
    if args.spawn:
        from qpredund.service.process import start_server
        server = start_server()
        args.connect = [server.endpoint]
    try:
        with Client(connect=args.connect or None, timeout=2.0) as client:
            info = check_robot(client, args.robot, scenario)
            print(f"server robot {info.name!r}: {info.dof} DoF, control points "
                  f"{', '.join(info.control_points)}, |qd| <= {max(info.qdot_max):g} rad/s")
            qdot, _ = one_step(client, args.robot, scenario, np.asarray(scenario.q0), 0.0)
            print(f"first command at theta0: qd = {np.round(qdot, 6).tolist()} rad/s")
            traces = [simulate_remote(client, args.robot, scenario, method, solver,
                                      client_id="control-loop")
                      for method, solver in RUNS]  # the six runs of `qpredund compare`
    except ClientError as exc:
        print(f"control_loop: {exc}", file=sys.stderr)
        return 2
    finally:
        if server is not None:
            server.stop()
    print(f"\n{scenario.name}: {scenario.steps} steps of {scenario.dt * 1e3:g} ms through the server")
    print(compare_table(traces))
    return 0


if __name__ == "__main__":
    sys.exit(main())
