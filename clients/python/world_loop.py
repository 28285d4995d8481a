#!/usr/bin/env python3
"""Perception and control as two loops over Zenoh: a world model and a control loop that names it.

    python clients/python/world_loop.py --spawn               # the canopy as capsules and spheres
    python clients/python/world_loop.py --spawn --cloud 5000  # the canopy as point clouds

A perception thread publishes ``harvest_panda``'s canopy as the world ``canopy`` at ``--rate`` Hz
(a fresh stamp each time): as its obstacles, or with ``--cloud N`` as N points sampled on their
surfaces, one cloud per kind (branches rigid, leaves flexible at 0.05 m/s, the twig at 0.02 m/s),
as a depth camera with a segmenter would send them. The control loop runs the scene through the
server (:func:`qpredund.remote.simulate_remote` with ``world="canopy"``): each request
carries ``q``, the end-effector velocity, ``references.from_obstacles`` and the constraints, and
names the world instead of carrying obstacles. It prints the run's table and the gap to the same
run simulated locally on the same obstacles.

``--spawn`` starts a server of the scene's robot (``[worlds] max_age = 0.5 s``) and stops it after;
otherwise ``--connect`` a server that serves ``harvest_panda`` and keeps worlds in frame ``base``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np

from qpredund.client import Client, ClientError
from qpredund.experiments.compare import compare_table
from qpredund.geometry import Capsule, PointCloud
from qpredund.geometry.obstacles import surface_points
from qpredund.remote import serve_config_text, simulate_remote
from qpredund.scenario import load_scenario
from qpredund.service.world import WorldOptions
from qpredund.simulation import simulate

ROBOT = "harvest_panda"


def as_clouds(obstacles, points: int, seed: int = 0) -> tuple[PointCloud, ...]:
    """The obstacles as point clouds, one per kind: rigid branches, and flexible ones by impact
    speed (what a segmenter labels), ``points`` in all, 1 cm radius."""
    rng = np.random.default_rng(seed)
    groups: dict[tuple[str, bool, float], list] = {}
    for obstacle in obstacles:
        label = "branch" if isinstance(obstacle, Capsule) else (
            "leaf" if obstacle.max_impact_speed >= 0.05 else "twig")
        groups.setdefault((label, obstacle.flexible, obstacle.max_impact_speed), []).append(obstacle)
    share = points // len(groups)
    return tuple(PointCloud(surface_points(members, share, rng), 0.01, id=label, label=label,
                            flexible=flexible, max_impact_speed=speed)
                 for (label, flexible, speed), members in groups.items())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    parser.add_argument("--spawn", action="store_true", help="start (and stop) a server")
    parser.add_argument("--cloud", type=int, default=0, metavar="N",
                        help="publish the canopy as N points (default: its obstacles)")
    parser.add_argument("--duration", type=float, default=3.0, help="s of the scene (default 3)")
    parser.add_argument("--rate", type=float, default=10.0, help="perception rate, Hz")
    args = parser.parse_args(argv)
    scene = load_scenario("harvest_panda")
    obstacles = as_clouds(scene.obstacles, args.cloud) if args.cloud else scene.obstacles
    scene = replace(scene, duration=args.duration, obstacles=obstacles)

    server = None
    if args.spawn:
        from qpredund.service.process import start_server

        config = Path(tempfile.mkdtemp(prefix="qpredund-world-")) / "serve.toml"
        config.write_text(serve_config_text({ROBOT: scene},
                                            worlds=WorldOptions(max_age=0.5, frame="base")))
        server = start_server(config=config)
        args.connect = [server.endpoint]
    stop = threading.Event()
    try:
        with Client(connect=args.connect or None, timeout=5.0) as client:
            publisher = client.world_publisher("canopy", frame="base")
            stamps: list[float] = []

            def perceive() -> None:
                while not stop.is_set():
                    stamps.append(publisher.publish(obstacles).stamp)
                    stop.wait(1.0 / args.rate)
            thread = threading.Thread(target=perceive, daemon=True)
            thread.start()
            for _ in range(200):                     # wait (at most 10 s) for a server to hold it
                if client.world_servers("canopy"):
                    break
                stop.wait(0.05)
            trace = simulate_remote(client, ROBOT, scene, "qp", "daqp", client_id="world-loop",
                                    world="canopy")
            stop.set()
            thread.join(5.0)
            publisher.close()
    except ClientError as exc:
        print(f"world_loop: {exc}", file=sys.stderr)
        return 2
    finally:
        stop.set()
        if server is not None:
            server.stop()
    kind = f"{sum(o.size for o in obstacles)} points in {len(obstacles)} clouds" if args.cloud \
        else f"{len(obstacles)} obstacles"
    print(f"{scene.name}, {scene.steps} steps; world 'canopy' ({kind}) published "
          f"{len(stamps)} times at {args.rate:g} Hz")
    print(compare_table([trace]))
    local = simulate(scene, "qp", "daqp", progress=False)
    print(f"max |q| gap to the local run on the same obstacles: "
          f"{float(np.max(np.abs(local.q - trace.q))):.1e} rad")
    return 0


if __name__ == "__main__":
    sys.exit(main())
