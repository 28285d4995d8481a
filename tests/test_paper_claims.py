"""The seed paper's claims, tested on the built-in `paper` scenario (qpredund/scenarios/paper.toml).

The scenario was designed and fixed before any method was run on it (the rationale is in the file).
These tests record what each method does on it, including where a claim does NOT reproduce:

1. Eq. (21) and the QP (both solvers) track the path (ee error <= 1 mm) without touching the
   branch. REPRODUCES.
2. The QP agrees with Eq. (21) step by step (<= 1e-6 rad/s, same state) while no velocity limit
   binds, and differs from it only when one does. REPRODUCES.
3. "The Moore-Penrose runs (Figs. 4-5) collide." DOES NOT REPRODUCE in this scene. Both keep
   clear of the branch (about 0.49 m and 0.22 m). From theta0, links 2-3 are aligned, and the
   minimum-norm motion J* Xd_n already bends the elbow to the branch-free side, so the branch is
   never approached. The scenario was not re-tuned to force a collision. The tests pin what holds:
   no contact, and the paper's ordering that the reference-free minimum-norm motion comes closer
   to the branch than Eq. (21).
4. "A too-large reference magnitude (Fig. 7d) makes trouble." REPRODUCES, with trouble defined
   before any run (:meth:`qpredund.simulation.Trace.trouble`): a contact, an ee error > 1 mm, a
   commanded |qd_j| above the arm's limit, or a step whose status is not ok. At d = 1.5 m/s,
   Eq. (21) commands up to about 2.9 rad/s against the 1 rad/s limit. The *collision* of the
   paper's Fig. 7d does NOT reproduce: no magnitude of the sweep touches the branch. The bounded
   QP with the same d stays within the limits, tracks the path and has no trouble. Fig. 6's "the
   variation increases drastically beyond a certain level" holds: max |qd| grows with the
   magnitude, steeply from c to d.
"""

from __future__ import annotations

import pytest

from qpredund.experiments.compare import RUNS, run_all
from qpredund.result import Method, Solver
from qpredund.scenario import load_scenario
from qpredund.simulation import AGREEMENT_TOLERANCE, TRACKING_TOLERANCE, simulate


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def nominal(paper):
    """Every method on the paper scenario: {(method, solver): trace}."""
    return {(trace.method, trace.solver): trace for trace in run_all(paper, progress=False)}


@pytest.fixture(scope="module")
def sweep(paper):
    """Eq. (21) and the QP (OSQP) for the magnitudes a < b < c < d: {label: (magnitude, cf, qp)}."""
    return {label: (magnitude, simulate(variant, Method.CLOSED_FORM),
                    simulate(variant, Method.QP, Solver.OSQP))
            for label, magnitude, variant in paper.sweep()}


EQ21_AND_QP = [(Method.CLOSED_FORM, None), (Method.QP, Solver.OSQP), (Method.QP, Solver.PROXSUITE)]
MOORE_PENROSE = [(Method.MOORE_PENROSE, None), (Method.MOORE_PENROSE_PARTICULAR, None)]


def test_every_method_ran_every_step_ok(nominal):
    assert set(nominal) == set(RUNS)
    for trace in nominal.values():
        assert trace.all_ok, (trace.label, trace.status_counts())


# -- claim 1 ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("key", EQ21_AND_QP, ids=lambda k: f"{k[0].value}{'+' + k[1].value if k[1] else ''}")
def test_eq21_and_qp_track_the_path_without_touching_the_obstacle(nominal, key):
    trace = nominal[key]
    assert trace.max_ee_error <= TRACKING_TOLERANCE
    assert not trace.collided
    assert trace.min_clearance() > 0.0
    assert trace.trouble() == []


# -- claim 2 ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("solver", [Solver.OSQP, Solver.PROXSUITE])
def test_qp_agrees_with_eq21_step_by_step_while_no_limit_binds(nominal, solver):
    trace = nominal[(Method.QP, solver)]
    unbound = int((~trace.bound_active.astype(bool)).sum())
    assert unbound == trace.qdot.shape[0]  # no limit binds in the nominal run at all
    assert trace.max_qdot_diff_vs_closed_form(unbound_only=True) <= AGREEMENT_TOLERANCE
    # and the two runs are then the same run
    cf = nominal[(Method.CLOSED_FORM, None)]
    assert abs(trace.q - cf.q).max() <= 1e-6


def test_qp_departs_from_eq21_only_where_a_limit_binds(sweep):
    _, closed, bounded = sweep["d"]
    active = bounded.bound_active.astype(bool)
    assert active.any()
    assert bounded.max_qdot_diff_vs_closed_form(unbound_only=True) <= AGREEMENT_TOLERANCE
    assert bounded.qdot_diff_vs_closed_form[active].max() > 0.1
    assert bounded.max_abs_qdot <= 1.0 + 1e-9


# -- claim 3: does not reproduce ----------------------------------------------------------------------


@pytest.mark.parametrize("key", MOORE_PENROSE, ids=lambda k: k[0].value)
def test_moore_penrose_runs_do_not_collide_in_this_scene(nominal, key):
    """NON-REPRODUCTION of the paper's Figs. 4-5 (see the module docstring): no contact."""
    trace = nominal[key]
    assert not trace.collided
    assert trace.min_clearance() > 0.1
    assert trace.max_ee_error <= TRACKING_TOLERANCE  # they do track the path


def test_reference_free_minimum_norm_motion_comes_closest_to_the_branch(nominal):
    """What remains of claim 3: without the reference (Fig. 5) the arm passes nearer the branch."""
    eq21 = nominal[(Method.CLOSED_FORM, None)].min_clearance()
    for key in [(Method.MOORE_PENROSE_PARTICULAR, None), (Method.CLOSED_FORM_PARTICULAR, None)]:
        assert nominal[key].min_clearance() < eq21


# -- claim 4 ----------------------------------------------------------------------------------------


def test_too_large_reference_magnitude_makes_trouble(sweep):
    magnitudes = [sweep[label][0] for label in "abcd"]
    assert magnitudes == sorted(magnitudes)
    _, closed_b, _ = sweep["b"]
    _, closed_d, _ = sweep["d"]
    assert closed_b.trouble() == []
    reasons = closed_d.trouble()
    assert reasons and closed_d.exceeds_velocity_limit
    assert closed_d.max_abs_qdot > 2.0 * float(closed_d.qdot_limit.max())


def test_fig7d_collision_does_not_reproduce(sweep):
    """NON-REPRODUCTION of Fig. 7d's collision: no magnitude of the sweep touches the branch."""
    for label, (_, closed, bounded) in sweep.items():
        assert not closed.collided, label
        assert not bounded.collided, label


def test_the_qp_has_no_trouble_with_the_large_reference(sweep):
    _, _, bounded = sweep["d"]
    assert bounded.trouble() == []
    assert bounded.max_ee_error <= TRACKING_TOLERANCE


def test_fig6_joint_velocities_grow_with_the_reference_magnitude(sweep):
    peaks = [sweep[label][1].max_abs_qdot for label in "abcd"]
    assert peaks == sorted(peaks)
    assert peaks[3] - peaks[2] > peaks[2] - peaks[1] > 0.0
