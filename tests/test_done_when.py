"""Issue 11's "Done when", asserted on the scene rows of a representative subset of the bundled
scenes (``qpredund scenes`` runs all of them with the same check, ``done_when_misses``).

Per QP run: every step answered by the QP; no rigid contact and no impact above its limit (runs
with collision rows); no limit violated, accelerations up to the reported relaxation; without an
acceleration limit no joint jumping between opposite velocity limits; the end within 2 mm of the
path's last point and the hand within 5 mm of the path. With the default solver (DAQP),
ProxSuite and OSQP. A scene that misses a criterion by geometry is an expected failure with its measurement.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from qpredund import Method, Solver
from qpredund.result import DEFAULT_SOLVER
from qpredund.scenario import load_scenario
from qpredund.experiments.scenes import (FINAL_TARGET_TOLERANCE, PATH_DISTANCE_TOLERANCE, bundled_scenes,
                             default_constraints, done_when_misses, run_scene, scene_row,
                             scene_runs, velocity_limit_reversals)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _scene(name: str):
    """A bundled scene by its ``bundled_scenes`` label (``name`` or ``name:variant``)."""
    base, _, variant = name.partition(":")
    scenario = load_scenario(CONFIGS / f"{base}.toml" if (CONFIGS / f"{base}.toml").exists()
                             else base)
    if variant:
        (scenario,) = [s for label, _, s in scenario.sweep() if label == variant]
    if scenario.constraints is None:
        scenario = scenario.with_constraints(default_constraints(scenario))
    return scenario


#: (scene label, which QP runs): "all" = limits only and collision rows (DAQP), collision rows
#: (ProxSuite, OSQP); "collision" = the collision runs (DAQP, ProxSuite, OSQP). The subset covers every kind:
#: the planar paper arm (rows bind: paper_fig7d, paper_contrast at magnitude a), a 7-DoF arm with
#: flexible leaves, impact rows, acceleration limits and scaled steps (harvest_panda), a spatial
#: arm without binding rows (harvest), and the issue's UR5 case (damper binds on a 6-DoF arm).
SUBSET = (
    ("paper_fig7d", "all"),
    ("paper_contrast:a", "collision"),
    ("paper:d", "collision"),
    ("harvest", "collision"),
    ("harvest_panda", "collision"),
    ("ur5_branch_down", "all"),
)


@pytest.fixture(scope="module", params=[name for name, _ in SUBSET])
def scene_rows(request):
    name = request.param
    kind = dict(SUBSET)[name]
    scenario = _scene(name)
    runs = [r for r in scene_runs(scenario) if r.method is Method.QP
            and (kind == "all" or r.constraints == "collision+limits")]
    return name, [(run, trace, scene_row(run, trace)) for run, trace in run_scene(scenario, runs)]


def test_every_criterion_holds_on_every_run(scene_rows):
    name, results = scene_rows
    solvers = {run.solver for run, _, row in results if run.constraints == "collision+limits"}
    assert solvers == {DEFAULT_SOLVER, Solver.PROXSUITE, Solver.OSQP}
    for run, _, row in results:
        assert done_when_misses(row) == [], (name, run.name, run.solver)


def test_the_rows_carry_the_criteria(scene_rows):
    """The criteria are computed from the traces, not assumed: re-derive the ones the rows add."""
    name, results = scene_rows
    for run, trace, row in results:
        target = run.scenario.path.position(run.scenario.duration)
        assert row["final_target_error_m"] == pytest.approx(np.linalg.norm(trace.x[-1] - target))
        assert row["final_target_error_m"] <= FINAL_TARGET_TOLERANCE
        assert row["max_path_distance_m"] <= PATH_DISTANCE_TOLERANCE
        assert row["velocity_limit_reversals"] == velocity_limit_reversals(trace) == 0
        jumps = np.abs(np.diff(np.vstack([np.zeros(trace.qdot.shape[1]), trace.qdot]), axis=0))
        assert row["max_qdot_jump"] == pytest.approx(float(jumps.max()))
        assert row["path_done"] and row["unanswered_steps"] == 0


def test_done_when_misses_names_each_criterion():
    row = {"solver": "SOLVER_DAQP", "unanswered_steps": 3, "constraint_violations": 1,
           "max_acceleration_ratio": None, "velocity_limit_reversals": 4,
           "constraints": "collision+limits", "rigid_contacts": 2, "impacts_over_limit": 5,
           "final_target_error_m": 0.0102, "max_path_distance_m": 0.006}
    misses = done_when_misses(row)
    assert len(misses) == 7
    assert "3 unanswered steps" in misses and "final error 10.20 mm at the target" in misses
    # flips are chattering only without an acceleration limit (with one, the rows bound the jump)
    assert len(done_when_misses({**row, "max_acceleration_ratio": 1.0})) == 6
    assert done_when_misses({**row, "solver": ""}) == []       # the closed forms: not held to it


def test_reversals_count_jumps_between_opposite_limits():
    from qpredund.simulation import Trace

    trace = Trace.__new__(Trace)
    trace.qdot_limit = np.array([1.0, 2.0])
    trace.qdot = np.array([[1.0, 0.0], [-1.0, 1.9], [-0.95, -1.9], [0.5, 0.0]])
    assert velocity_limit_reversals(trace) == 2        # joint 0 at step 1, joint 1 at step 2


def test_every_bundled_scene_is_listed():
    labels = [label for label, _ in bundled_scenes()]
    for name in ("harvest", "harvest_panda", "paper_fig7d", "paper_contrast:a", "paper:d",
                 "ur5_branch", "ur5_forearm_branch", "ur5_branch_down"):
        assert name in labels
    assert all(s.constraints is not None for _, s in bundled_scenes())


def test_a_link_inside_the_safety_distance_no_longer_stops_the_arm():
    """ur5_forearm_branch with the default rows: the forearm dips 0.3 mm inside d_s where the
    self-motion can separate it at only 1.058 of the 1.085 mm/s the damper demands. The demand
    now scales with the task (formulation.demanding_rows): every step is answered (963 were held
    still outside the QP before) and the forearm never touches the branch."""
    scenario = _scene("ur5_forearm_branch")
    runs = [r for r in scene_runs(scenario) if r.constraints == "collision+limits"
            and r.solver is DEFAULT_SOLVER]
    (run, trace), = run_scene(scenario, runs)
    row = scene_row(run, trace)
    assert row["unanswered_steps"] == 0 and row["rigid_contacts"] == 0
    assert row["constraint_violations"] == 0
    assert min(trace.clearance.min(axis=(0, 1))) > 0.0


def test_scenes_cli_checks_the_rows(capsys):
    import json

    from qpredund.cli import main

    assert main(["scenes", "--only", "paper_fig7d", "--json", "--check"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["run"], r["solver"]) for r in rows] == [
        ("qp+limits", "SOLVER_DAQP"), ("qp+collision", "SOLVER_DAQP"),
        ("qp+collision", "SOLVER_PROXSUITE"), ("qp+collision", "SOLVER_OSQP")]
    assert all(r["misses"] == [] and r["scene"] == "paper_fig7d" for r in rows)
    assert main(["scenes", "--only", "nope"]) == 2
    assert "unknown nope" in capsys.readouterr().err


def test_the_issues_ur5_case_with_an_acceleration_limit():
    """The issue's UR5 run "with qddot_max set" hit 20x the limit and then stopped dead: with
    3 rad/s^2 every step is answered, within the limit, nothing relaxed (every solver)."""

    base = _scene("ur5_branch_down")
    scenario = base.with_constraints(base.constraints.replace(qddot_max=3.0))
    runs = [r for r in scene_runs(scenario) if r.constraints == "collision+limits"]
    for run, trace in run_scene(scenario, runs):
        row = scene_row(run, trace)
        assert done_when_misses(row) == [], (run.solver, done_when_misses(row))
        assert row["max_acceleration_ratio"] <= 1.0 + 1e-6
        assert row["acceleration_relaxed_steps"] == 0
