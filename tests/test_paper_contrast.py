"""The paper's contrast on ``paper_contrast`` (issue 13): what each method does, as it came out.

The scene (branch placed by the reference-free runs, direction and magnitudes a < b < c < d fixed
before any Eq. (21) run: see the file and tests/test_paper_contrast_design.py) was run once, and
these tests pin the outcome, including where the issue's expectations do NOT hold:

* Figs. 3 and 5 (``J+ Xd_n``, ``J* Xd_n``, no reference) collide. HOLDS (by construction).
* Fig. 4 (Moore-Penrose with the reference term) collides. Holds only at a; at b, c, d it
  clears the branch (46-177 mm): it carries the same reference as Eq. (21), and in this scene the
  reference, not the weighting of the inverse, decides.
* Eq. (21) at the sound magnitude b clears the branch (67 mm) and tracks to 0.14 mm. HOLDS. At a
  (below the speed the design said is needed) it collides, as predicted.
* At d something goes wrong (Fig. 7d). HOLDS as excess joint speed (2.7 rad/s against 1 rad/s),
  NOT as a collision: the design predicted link 2 in the branch at ~1.3-1.75 s from the global
  maximiser of ``u . (p1 + p2)``, but the arm leaves theta0 on the other elbow branch, whose
  local maximiser stays clear (min clearance 176 mm).
* The QP with velocity limits is safe at every magnitude: NOT at a, where no bound binds and the
  QP is Eq. (21) step for step (it collides at the same place). The QP with collision
  constraints is safe at every magnitude (min 20 mm = d_s at a). HOLDS.
"""

from __future__ import annotations

import json

import pytest

from qpredund.cli import main
from qpredund.experiments.compare import compare_sweep, sweep_runs
from qpredund.experiments.rows import ROW_KEYS
from qpredund.result import Method, Solver
from qpredund.scenario import load_scenario
from qpredund.simulation import AGREEMENT_TOLERANCE, TRACKING_TOLERANCE


@pytest.fixture(scope="module")
def rows():
    """Every magnitude x every run of ``compare --sweep``: {(label, method, solver, constraints): row}."""
    scenario = load_scenario("paper_contrast")
    return {(r["variant"], r["method"], r["solver"], r["constraints"]): r
            for r in compare_sweep(scenario, progress=False)}


CF, CFP = "METHOD_CLOSED_FORM", "METHOD_CLOSED_FORM_PARTICULAR"
MP, MPP = "METHOD_MOORE_PENROSE", "METHOD_MOORE_PENROSE_PARTICULAR"
QP = "METHOD_QP"
SOLVERS = ("SOLVER_OSQP", "SOLVER_PROXSUITE")            # the velocity-limited QP rows (compare's)
CONSTRAINED_SOLVERS = ("SOLVER_DAQP", "SOLVER_PROXSUITE", "SOLVER_OSQP")  # the constrained rows
LABELS = "abcd"


def get(rows, label, method, solver="", constraints="none"):
    return rows[(label, method, solver, constraints)]


def test_the_sweep_has_every_run_and_every_step_answered(rows):
    assert len(rows) == len(sweep_runs(load_scenario("paper_contrast"))) == 4 * 9
    for r in rows.values():
        assert r["statuses"] == {"ok": 500}, r
        assert r["path_done"] and r["duration_s"] == pytest.approx(5.0)


@pytest.mark.parametrize("label", LABELS)
def test_figs_3_and_5_collide(rows, label):
    for method in (CFP, MPP):
        r = get(rows, label, method)
        assert r["collided"] and r["min_clearance_m"] < -0.09
        assert r["max_ee_error_m"] <= TRACKING_TOLERANCE


def test_fig4_collides_only_at_the_smallest_magnitude(rows):
    """NON-REPRODUCTION at b, c, d (module docstring)."""
    assert get(rows, "a", MP)["collided"]
    for label in "bcd":
        r = get(rows, label, MP)
        assert not r["collided"] and r["min_clearance_m"] > 0.04


def test_eq21_at_the_sound_magnitude_is_clear_and_tracks(rows):
    r = get(rows, "b", CF)
    assert not r["collided"] and r["min_clearance_m"] > 0.05
    assert r["max_ee_error_m"] <= TRACKING_TOLERANCE
    assert r["trouble"] == []


def test_eq21_at_a_is_too_weak_and_collides_later_than_fig3(rows):
    a = get(rows, "a", CF)
    assert a["collided"]
    assert a["first_contact_t_s"] > get(rows, "a", CFP)["first_contact_t_s"]


def test_the_largest_magnitude_goes_wrong_by_speed_not_by_contact(rows):
    """Fig. 7d: trouble at d, but NOT the collision the design predicted (module docstring)."""
    d = get(rows, "d", CF)
    assert d["exceeds_velocity_limit"] and d["max_abs_qdot"] > 2.0
    assert not d["collided"] and d["min_clearance_m"] > 0.1
    peaks = [get(rows, label, CF)["max_abs_qdot"] for label in LABELS]
    assert peaks == sorted(peaks)


def test_qp_with_velocity_limits_is_eq21_where_no_bound_binds(rows):
    """At a it collides with Eq. (21) (NON-REPRODUCTION of "safe at every magnitude")."""
    for solver in SOLVERS:
        a = get(rows, "a", QP, solver, "velocity")
        assert a["bound_active_steps"] == 0 and a["collided"]
        assert a["max_qdot_diff_vs_closed_form"] <= AGREEMENT_TOLERANCE
        for label in "bcd":
            r = get(rows, label, QP, solver, "velocity")
            assert not r["collided"] and r["trouble"] == [], (label, r["trouble"])
        assert get(rows, "d", QP, solver, "velocity")["max_abs_qdot"] <= 1.0 + 1e-9


@pytest.mark.parametrize("label", LABELS)
def test_qp_with_collision_constraints_is_safe_at_every_magnitude(rows, label):
    for solver in CONSTRAINED_SOLVERS:
        r = get(rows, label, QP, solver, "collision+limits")
        assert not r["collided"] and r["min_clearance_m"] >= 0.019
        assert r["max_ee_error_m"] <= TRACKING_TOLERANCE
        assert r["trouble"] == []


def test_compare_json_gives_papers_rows():
    import io
    from contextlib import redirect_stdout

    out = io.StringIO()
    with redirect_stdout(out):
        assert main(["compare", "--scenario", "paper_contrast", "--json"]) == 0
    data = json.loads(out.getvalue())
    assert [(r["method"], r["solver"]) for r in data] == [
        (CF, ""), (CFP, ""), (MP, ""), (MPP, ""), (QP, "SOLVER_OSQP"), (QP, "SOLVER_PROXSUITE")]
    for r in data:
        assert set(ROW_KEYS) <= set(r)
        assert r["scenario"] == "paper_contrast"
    assert [r["collided"] for r in data] == [False, True, False, True, False, False]


def test_sweep_flag_rejects_a_single_variant():
    import io
    from contextlib import redirect_stderr

    err = io.StringIO()
    with redirect_stderr(err):
        assert main(["compare", "--scenario", "paper_contrast", "--sweep", "--variant", "d"]) == 2
    assert "--sweep" in err.getvalue()


def test_methods_are_the_compare_runs():
    runs = sweep_runs(load_scenario("paper_contrast"))
    assert {(m, s) for _, c, _, m, s in runs if c == "collision+limits"} == {
        (Method.QP, Solver.DAQP), (Method.QP, Solver.PROXSUITE), (Method.QP, Solver.OSQP)}
