"""Benchmark 6: point-cloud obstacles, nearest-point queries per control step.

The cloud: ``points`` samples (default 1e4) on the surfaces of ``harvest_panda``'s canopy (trunk,
branches, leaves, twig: what a depth camera sees of it), 5 mm radius. The arm: the Panda of that
scene at its start posture and along its path. Timed (medians over the postures):

* ``kdtree``: :class:`qpredund.geometry.PointCloud` (scipy ``cKDTree``, exact nearest ball):
  one link-segment query, one point query (the reference law's control points), the tree's build,
  and a whole control step's geometry: every segment and every control point of the Panda;
* ``octree``: coal's ``OcTree`` (``coal.makeOctree`` at a 1 cm resolution) against a capsule of the
  link's radius: one ``coal.distance`` per segment, its build, and the whole step's segments.

The octree answers for voxels (boxes of the resolution), not balls, so it is not the same geometry;
it is timed as the alternative the issue names. Also ``worst``: the k-d tree with the same number
of points filling the canopy's volume uniformly (every segment's candidate ball is then crowded).
(``--quick``: the start posture and a few near it, instead of the path's.)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

from .common import say


def _median_us(function: Callable[[], Any], rounds: int) -> float:
    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return float(np.median(times) * 1e6)


def canopy_points(count: int, seed: int = 0) -> np.ndarray:
    """``count`` points on the surfaces of harvest_panda's obstacles, (count, 3) m."""
    from ..geometry.obstacles import surface_points
    from ..scenario import load_scenario

    return surface_points(load_scenario("harvest_panda").obstacles, count,
                          np.random.default_rng(seed))


def run(points: int = 10_000, rounds: int = 200, postures: int = 10) -> dict[str, Any]:
    from ..geometry import PointCloud, segment_proximity
    from ..geometry.distance import point_proximity
    from ..scenario import load_scenario

    scenario = load_scenario("harvest_panda")
    robot = scenario.robot
    cloud_points = canopy_points(points)
    build_us = _median_us(lambda: PointCloud(cloud_points, 0.005), max(5, rounds // 20))
    cloud = PointCloud(cloud_points, 0.005, id="canopy")
    radius = scenario.link_radius
    qs = [scenario.q0]
    if postures > 3:   # postures along the path: the local Eq. (21) run's states, every so often
        from ..simulation import simulate

        trace = simulate(scenario, "closed-form", progress=False)
        qs += [trace.q[k] for k in np.linspace(0, trace.q.shape[0] - 1, postures).astype(int)]
    else:              # --quick: near the start posture
        rng = np.random.default_rng(2)
        qs += [scenario.q0 + rng.normal(0.0, 0.2, robot.dof) for _ in range(postures)]
    scenes = [(robot.segments(q), robot.point_positions(q)) for q in qs]

    def step(segments, positions, target) -> None:
        for _, start, end in segments:
            segment_proximity(start, end, target, radius)
        for position in positions.values():
            point_proximity(position, target)

    segment_us = np.median([_median_us(partial(segment_proximity, s[1], s[2], cloud, radius),
                                       rounds) for segments, _ in scenes for s in segments])
    point_us = np.median([_median_us(partial(point_proximity, p, cloud), rounds)
                          for _, positions in scenes for p in positions.values()])
    step_us = np.median([_median_us(partial(step, s, p, cloud), max(10, rounds // 10))
                         for s, p in scenes])
    low, high = cloud_points.min(axis=0), cloud_points.max(axis=0)
    volume = PointCloud(np.random.default_rng(1).uniform(low, high, (points, 3)), 0.005)
    worst_step_us = np.median([_median_us(partial(step, s, p, volume), max(10, rounds // 10))
                               for s, p in scenes])
    segments_per_step = len(scenes[0][0])
    result: dict[str, Any] = {
        "points": points, "postures": len(scenes), "segments_per_step": segments_per_step,
        "control_points_per_step": len(scenes[0][1]),
        "kdtree": {"build_us": build_us, "segment_query_us": float(segment_us),
                   "point_query_us": float(point_us), "step_us": float(step_us),
                   "worst_volume_step_us": float(worst_step_us)},
    }
    say(f"  point cloud of {points} points, k-d tree: build {build_us:.0f} us, segment query "
        f"{segment_us:.1f} us, point query {point_us:.1f} us, whole Panda step "
        f"({segments_per_step} segments + {len(scenes[0][1])} points) {step_us:.0f} us "
        f"(uniform volume: {worst_step_us:.0f} us)")
    try:
        result["octree"] = _octree(cloud_points, scenes, radius, max(5, rounds // 10))
        octree = result["octree"]
        say(f"  coal octree (1 cm): build {octree['build_us']:.0f} us, capsule distance "
            f"{octree['segment_query_us']:.0f} us, whole step's segments {octree['step_us']:.0f} us")
    except ImportError as exc:
        result["octree"] = {"error": f"coal not available: {exc}"}
    return result


def _octree(cloud_points: np.ndarray, scenes, radius: float, rounds: int) -> dict[str, Any]:
    import coal

    resolution = 0.01
    build_us = _median_us(lambda: coal.makeOctree(cloud_points, resolution), max(3, rounds // 5))
    octree = coal.CollisionObject(coal.makeOctree(cloud_points, resolution), coal.Transform3s())
    request = coal.DistanceRequest()
    result = coal.DistanceResult()

    def capsule(start: np.ndarray, end: np.ndarray):
        axis = end - start
        length = float(np.linalg.norm(axis))
        transform = coal.Transform3s()
        transform.setTranslation(0.5 * (start + end))
        if length > 0.0:
            z = np.array([0.0, 0.0, 1.0])
            rotation = coal.Quaternion.FromTwoVectors(z, axis / length)
            transform.setQuatRotation(rotation)
        return coal.CollisionObject(coal.Capsule(max(radius, 1e-6), length), transform)

    def query(start, end) -> float:
        result.clear()
        return coal.distance(capsule(start, end), octree, request, result)

    def query_all(segments) -> list[float]:
        return [query(s[1], s[2]) for s in segments]

    segment_us = np.median([_median_us(partial(query, s[1], s[2]), rounds)
                            for segments, _ in scenes[:3] for s in segments])
    step_us = np.median([_median_us(partial(query_all, segs), max(3, rounds // 5))
                         for segs, _ in scenes[:3]])
    return {"resolution_m": resolution, "build_us": build_us,
            "segment_query_us": float(segment_us), "step_us": float(step_us)}
