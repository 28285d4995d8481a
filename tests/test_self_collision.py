"""Self-collision rows: which segment pairs are checked, the row's first-order exactness, a solve."""

from __future__ import annotations

import numpy as np
import pytest

from qpredund import Controller
from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.limits import ConstraintOptions
from qpredund.limits.self_collision import (pair_clearance, self_clearances,
                                            self_collision_pairs, self_collision_rows)
from qpredund.robots import PlanarArm, load_robot
from qpredund.step import build_problem
from qpredund.wire import constraint_options_from_proto, constraints_to_proto

try:
    import example_robot_data
except ImportError:  # the optional extra qpredund[robots] is not installed
    example_robot_data = None
needs_package = pytest.mark.skipif(example_robot_data is None,
                                   reason="needs the extra qpredund[robots] (example-robot-data)")

#: A planar 4-link arm folded so that link 4 comes back under link 1: clearances (radius 0.05 m)
#: link1/link3 0.25 m, link1/link4 0.11 m, link2/link4 0.85 m.
FOLDED = np.array([0.0, 1.9, 1.9, 0.6])


def test_consecutive_and_overlapping_pairs_are_not_checked() -> None:
    arm = PlanarArm([1.0, 1.0, 1.0, 1.0])
    options = ConstraintOptions(self_collision=True, link_radius=0.05)
    names = [name for name, _, _ in arm.segments(np.zeros(4))]
    pairs = {(names[i], names[j]) for i, j in self_collision_pairs(arm, options)}
    assert pairs == {("link1", "link3"), ("link1", "link4"), ("link2", "link4")}
    # at q = 0 (stretched out) link1 and link3 are 1 m apart: with 0.6 m radii they overlap there
    # (as do link2 and link4), so only link1/link4 (2 m apart) is left
    fat = ConstraintOptions(self_collision=True, link_radius=0.6)
    assert {(names[i], names[j]) for i, j in self_collision_pairs(arm, fat)} == {("link1", "link4")}


@needs_package
def test_srdf_disabled_pairs_are_not_checked() -> None:
    panda = load_robot({"kind": "example-robot-data", "model": "panda"})
    assert ("panda_link3", "panda_link6") in panda.disabled_collision_pairs   # SRDF: Never
    options = ConstraintOptions(self_collision=True, link_radius=0.05)
    names = [name for name, _, _ in panda.segments(np.zeros(7))]
    checked = {(names[i], names[j]) for i, j in self_collision_pairs(panda, options)}
    assert ("panda_link3", "panda_link6") not in checked and ("panda_link2", "panda_link7") in checked
    bundled = load_robot({"kind": "panda"})   # no SRDF: only adjacency and the posture filter
    names = [name for name, _, _ in bundled.segments(np.zeros(7))]
    assert ("panda_link3", "panda_link6") in {
        (names[i], names[j]) for i, j in self_collision_pairs(bundled, options)}


@pytest.mark.parametrize("robot_spec, q", [
    ({"kind": "planar", "link_lengths": [1.0, 1.0, 1.0, 1.0]}, FOLDED),
    ({"kind": "panda"}, np.array([0.3, 1.2, 0.2, -2.9, 0.4, 0.6, 0.1])),
])
def test_rows_predict_the_pair_clearance_change(robot_spec, q) -> None:
    robot = load_robot(robot_spec)
    options = ConstraintOptions(self_collision=True, link_radius=0.03, influence_distance=2.0,
                                safety_distance=0.01)
    assert len(checked_pairs(robot, q, options, step=1e-7, tolerance=(1e-12, 0.0), seed=5)) >= 2


def checked_pairs(robot, q: np.ndarray, options: ConstraintOptions, *, step: float,
                  tolerance: tuple[float, float], seed: int) -> list[tuple[int, int]]:
    """Assert that each active self-collision row predicts its pair's clearance change over a
    small random step (to ``abs + rel * |predicted|``); return the pairs checked."""
    pairs = self_collision_pairs(robot, options)
    rows = self_collision_rows(robot, q, pairs, options)
    qd = np.random.default_rng(seed).normal(size=robot.dof)
    before, after = robot.segments(q), robot.segments(q + step * qd)
    checked = []
    for row, (i, j) in enumerate(pairs):
        if not np.isfinite(rows.bound[row]):
            continue
        d0 = pair_clearance(robot, q, before[i], before[j], options, (i, j))[0]
        d1 = pair_clearance(robot, q + step * qd, after[i], after[j], options, (i, j))[0]
        predicted = -(rows.matrix[row] @ qd) * step
        assert d1 - d0 == pytest.approx(predicted, abs=tolerance[0] + tolerance[1] * abs(predicted)), (
            rows.labels[row])
        checked.append((i, j))
    return checked


def test_a_folding_planar_arm_is_held_off_itself() -> None:
    arm = PlanarArm([1.0, 1.0, 1.0, 1.0], qdot_max=5.0)
    options = ConstraintOptions(self_collision=True, position_limits=False, link_radius=0.05,
                                influence_distance=0.5, safety_distance=0.05, damper_gain=0.5)
    d0 = self_clearances(arm, FOLDED, options)["link1/link4"]
    assert 0.05 < d0 < 0.5
    rows = self_collision_rows(arm, FOLDED, self_collision_pairs(arm, options), options)
    index = rows.labels.index("self:link1/link4")
    coefficients, bound = rows.matrix[index], rows.bound[index]
    # a folding motion at twice the damper's allowed approach speed, asked of every point
    folding = 2.0 * bound * coefficients / (coefficients @ coefficients)
    jacobians = arm.point_jacobians(FOLDED)
    references = {point: jacobians[point] @ folding for point in ("link1", "link2", "link3")}
    problem = build_problem(arm, FOLDED, references, {}, arm.ee_jacobian(FOLDED) @ folding)
    free = Controller().solve(problem)
    np.testing.assert_allclose(free.qdot, folding, atol=1e-6)
    held = Controller().solve(build_problem(arm, FOLDED, references, {},
                                            arm.ee_jacobian(FOLDED) @ folding,
                                            constraints=options))
    assert "self:link1/link4" in held.active_constraints
    assert coefficients @ held.qdot == pytest.approx(bound, abs=1e-6)
    assert coefficients @ free.qdot > bound                    # unconstrained, it breaks it


def test_the_flag_round_trips_on_the_wire_and_in_scenarios() -> None:
    options = ConstraintOptions(self_collision=True)
    message = pb.Constraints.FromString(constraints_to_proto(options).SerializeToString())
    assert message.self_collision and constraint_options_from_proto(message).self_collision
    assert not constraint_options_from_proto(pb.Constraints()).self_collision
    with pytest.raises(Exception, match="self_collision"):
        ConstraintOptions(self_collision="yes")
    import tomllib
    from importlib import resources

    from qpredund.scenario import parse_scenario

    data = tomllib.loads(resources.files("qpredund.scenarios").joinpath("harvest_panda.toml")
                         .read_text())
    data["constraints"]["self_collision"] = True
    assert parse_scenario(data).constraints.self_collision


@needs_package
def test_exact_self_collision_rows_predict_the_geometry_clearance_change() -> None:
    """Exact mode: pair clearances between the Panda's collision meshes (coal), filtered by its SRDF
    and at q = 0; each active row predicts the change of its pair's coal clearance."""
    arm = load_robot({"kind": "example-robot-data", "model": "panda", "collision_geometry": "exact"})
    options = ConstraintOptions(self_collision=True, influence_distance=1.0, safety_distance=0.01)
    q = np.array([0.3, 1.2, 0.2, -2.9, 0.4, 0.6, 0.1])
    checked = checked_pairs(arm, q, options, step=1e-6, tolerance=(2e-9, 1e-3), seed=7)
    assert len(checked) >= 2
    segments = arm.segments(q)
    for i, j in checked:   # the geometry's clearance, not the axes'
        exact = pair_clearance(arm, q, segments[i], segments[j], options, (i, j))[0]
        assert exact != pair_clearance(arm, q, segments[i], segments[j], options)[0]
