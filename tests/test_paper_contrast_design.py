"""The design of ``paper_contrast`` re-checked (issue 13): the branch placed by the reference-free runs.

Steps 1-5 of the file's design procedure, from the particular runs (Figs. 3 and 5) and kinematics
only (tools/design_paper_contrast.py; its grid search is not repeated here, only its result).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from qpredund.result import Method
from qpredund.scenario import load_scenario
from qpredund.simulation import simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import design_paper_contrast as design  # noqa: E402


@pytest.fixture(scope="module")
def contrast():
    return load_scenario("paper_contrast")


@pytest.fixture(scope="module")
def particular(contrast):
    """The Figs. 3 and 5 runs on the scene itself (they ignore the branch; the trace records it)."""
    return {method: simulate(contrast, method, progress=False) for method in design.PARTICULAR_METHODS}


@pytest.fixture(scope="module")
def motion(contrast):
    return design.SelfMotion.along(contrast)


def _centre(scenario) -> np.ndarray:
    return np.asarray(scenario.obstacles[0].center)


def test_the_scene_is_papers_but_for_the_branch_and_the_direction(contrast):
    paper = load_scenario("paper")
    assert np.allclose(contrast.q0, paper.q0)
    assert np.allclose(contrast.path.waypoints, paper.path.waypoints)
    assert np.allclose(contrast.path.times, paper.path.times)
    assert (contrast.dt, contrast.tracking_gain, contrast.duration) == (paper.dt, paper.tracking_gain,
                                                                       paper.duration)
    assert dict(contrast.weights) == dict(paper.weights) and contrast.ee_weight == paper.ee_weight
    assert contrast.obstacles[0].radius == paper.obstacles[0].radius == design.RADIUS
    assert not contrast.obstacles[0].flexible
    magnitudes = list(contrast.sweep_magnitudes)
    assert magnitudes == sorted(magnitudes) and len(set(magnitudes)) == 4


def test_particular_runs_do_not_depend_on_the_branch(contrast, particular):
    """Placement by these runs is fair only if the obstacle plays no part in them."""
    free = design.particular_runs(contrast)
    for method, trace in particular.items():
        assert np.array_equal(trace.q, free[method])


@pytest.mark.parametrize("method", design.PARTICULAR_METHODS, ids=lambda m: m.value)
def test_r1_both_reference_free_runs_cross_the_branch(contrast, particular, method):
    trace = particular[method]
    assert trace.collided and trace.max_ee_error <= 1e-3          # on the path, into the branch
    states = trace.q[::design.SWEEP_STRIDE]
    closest = design.sweep_distance(contrast, states, _centre(contrast)[None])[0]
    assert closest <= design.CROSSED                              # across it, not grazing
    assert {c.segment for c in trace.contacts} == {"link3"}


def test_r2_start_and_path_are_clear(contrast):
    start, path = design.start_and_path_clearance(contrast, _centre(contrast)[None])
    assert start[0] > 1.0
    assert path[0] > 0.2


def test_r3_r4_a_wide_collision_free_passage_exists(contrast, particular, motion):
    assert motion.passage(contrast, _centre(contrast), 0.2) is not None
    assert motion.passage(contrast, _centre(contrast), 0.25) is None    # margin 0.22 m
    # ... and no neighbour on the 2.5 cm grid that also meets R1 has a wider one
    margin = motion.widest_margin(contrast, _centre(contrast))
    neighbours = _centre(contrast) + 0.025 * np.array([(1, 0), (-1, 0), (0, 1), (0, -1)])
    crossed = np.all([design.sweep_distance(contrast, t.q[::design.SWEEP_STRIDE], neighbours)
                      <= design.CROSSED for t in particular.values()], axis=0)
    assert crossed.any()
    for centre in neighbours[crossed]:
        assert motion.widest_margin(contrast, centre) <= margin + 0.01


def test_step3_reference_is_the_safe_direction_for_link3(contrast, particular, motion):
    starts = [design.contact_interval(contrast, t.q, _centre(contrast))[0] for t in particular.values()]
    direction = design.safe_direction(contrast, motion, _centre(contrast), 0.2, (min(starts), 5.0))
    for reference in contrast.explicit.values():
        u = reference.direction / np.linalg.norm(reference.direction)
        assert math.degrees(math.acos(float(np.clip(u @ direction, -1, 1)))) < 5.0


def test_step4_the_attractor_crosses_the_branch_early_only(contrast, motion):
    u = np.asarray(contrast.explicit["link1"].direction)
    values, _ = design.attractor_clearance(motion, _centre(contrast), u)
    blocked = motion.times[values <= 0.0]
    assert blocked.size and blocked.min() >= 1.2 and blocked.max() <= 1.8
    assert values[motion.times >= 2.0].min() > 0.12


def test_step5_magnitudes_bracket_the_needed_speed(contrast, particular, motion):
    speeds = []
    for trace in particular.values():
        first = trace.first_contact.t
        speeds.append(design.needed_speed(contrast, motion, _centre(contrast), trace.q, first)[1])
    a, b, c, d = contrast.sweep_magnitudes
    assert a < max(speeds) < b
    assert b == pytest.approx(math.ceil(2 * max(speeds) / 0.05) * 0.05)
    assert d > float(np.max(contrast.velocity_limit)) * 1.0      # > 1 rad/s at 1 m from a joint
    assert contrast.nominal_magnitude() == b


def test_particular_methods_are_figs_3_and_5():
    assert design.PARTICULAR_METHODS == (Method.CLOSED_FORM_PARTICULAR,
                                         Method.MOORE_PENROSE_PARTICULAR)
