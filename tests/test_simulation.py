"""The closed-loop simulation, its trace files and contact detection, and the CLI commands
``qpredund simulate`` and ``qpredund compare --json``."""

from __future__ import annotations

import csv
import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest

from qpredund.cli import main
from qpredund.experiments.compare import RUNS, format_rows
from qpredund.experiments.rows import ROW_KEYS, row
from qpredund.result import Method, Status
from qpredund.scenario import parse_scenario
from qpredund.simulation import progress_enabled, simulate


def short_scenario(obstacles=(), **overrides):
    """1 s of the paper's start: the ee moves 0.2 m right; references up-left."""
    data = {
        "duration": 1.0, "dt": 0.01, "tracking_gain": 20.0,
        "robot": {"kind": "planar", "link_lengths": [1.0, 1.0, 1.0]},
        "initial": {"q0_deg": [180.0, -90.0, 0.0]},
        "path": {"waypoints": [[-1.0, 2.0], [-0.8, 2.0]], "times": [0.0, 1.0]},
        "obstacles": list(obstacles),
        "references": {"source": "explicit",
                       "points": {"link1": {"direction": [-1.0, 1.0], "magnitude": 0.2},
                                  "link2": {"direction": [-1.0, 1.0], "magnitude": 0.2}}},
    }
    data.update(overrides)
    return parse_scenario(data, default_name="short")


def run_cli(*argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def test_trace_shapes_and_closed_loop_tracking():
    scenario = short_scenario([{"kind": "circle", "id": "b", "center": [0.35, 1.1], "radius": 0.1}])
    trace = simulate(scenario, "closed-form")
    n = scenario.steps
    assert trace.t.shape == (n + 1,) and trace.q.shape == (n + 1, 3) and trace.qdot.shape == (n, 3)
    assert trace.clearance.shape == (n + 1, 3, 1) and trace.approach_speed.shape == (n, 3, 1)
    assert trace.segment_names == ("link1", "link2", "link3") and trace.obstacle_ids == ("b",)
    np.testing.assert_allclose(trace.q[0], scenario.q0)
    # integration: q_{k+1} = q_k + qd_k dt
    np.testing.assert_allclose(trace.q[1:], trace.q[:-1] + trace.qdot * scenario.dt, atol=1e-14)
    assert trace.max_ee_error < 1e-3
    np.testing.assert_allclose(trace.x[-1], [-0.8, 2.0], atol=1e-3)
    assert all(s is Status.OK for s in trace.status)
    assert np.all(np.isnan(trace.qdot_diff_vs_closed_form))  # not a QP run
    assert trace.max_qdot_diff_vs_closed_form() is None
    assert not trace.collided and trace.trouble() == []


def test_qp_run_records_the_step_by_step_difference_to_eq21():
    trace = simulate(short_scenario(), "qp", "osqp")
    assert trace.solver is not None and trace.solver.value == "osqp"
    assert np.all(np.isfinite(trace.qdot_diff_vs_closed_form))
    assert trace.max_qdot_diff_vs_closed_form() < 1e-6


def test_rigid_contact_is_detected():
    # an obstacle sitting on link 2 at the start: contact at k = 0 already
    trace = simulate(short_scenario([{"kind": "circle", "id": "trunk", "center": [-1.0, 0.5],
                                      "radius": 0.05}]), "closed-form")
    assert trace.collided
    first = trace.first_contact
    assert (first.step, first.segment, first.obstacle, first.kind) == (0, "link2", "trunk", "rigid")
    assert first.clearance < 0 and math.isnan(first.approach_speed)
    assert trace.trouble()[0].startswith("collided (link2 with trunk at t = 0.00 s)")
    assert trace.summary()["first_contact"]["approach_speed_mps"] is None


@pytest.mark.parametrize("limit, collided", [(0.0, True), (100.0, False)])
def test_flexible_contact_counts_only_above_its_impact_speed(limit, collided):
    # leaves just right of link 2's top: the arm bends right into them within the run
    leaves = {"kind": "circle", "id": "leaves", "center": [-0.8, 0.95], "radius": 0.15,
              "flexible": True, "max_impact_speed": limit}
    scenario = short_scenario([leaves], references={"source": "none"})
    trace = simulate(scenario, "moore-penrose-particular")
    assert trace.min_clearance() < 0.0  # it does enter the leaves
    assert trace.collided is collided
    if collided:
        assert all(c.kind == "flexible" and c.approach_speed > limit for c in trace.contacts)


def test_trace_files(tmp_path):
    trace = simulate(short_scenario([{"kind": "circle", "id": "b", "center": [0.35, 1.1],
                                      "radius": 0.1}]), "qp", "proxsuite")
    csv_path = trace.write_csv(tmp_path / "t.csv")
    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == trace.t.size
    assert {"t", "q1", "qd3", "ee_x", "ee_error", "clearance_link2_b", "status",
            "qdot_diff_vs_closed_form", "contact"} <= set(rows[0])
    assert rows[0]["status"] == "ok" and rows[-1]["qd1"] == ""
    assert float(rows[10]["q2"]) == pytest.approx(trace.q[10, 1])
    data = json.loads(trace.write_json(tmp_path / "t.json").read_text())
    assert data["summary"]["method"] == "qp" and data["summary"]["solver"] == "proxsuite"
    assert len(data["qdot"]) == trace.qdot.shape[0]
    assert data["segments"] == ["link1", "link2", "link3"]


def test_progress_bar_only_on_a_terminal(capsys):
    assert progress_enabled(True) is True
    assert progress_enabled(False) is False
    assert progress_enabled(None) is False  # pytest's captured stderr is not a terminal
    simulate(short_scenario(), "closed-form")
    assert capsys.readouterr().err == ""


# -- CLI --------------------------------------------------------------------------------------------


def test_cli_simulate_writes_trace_and_plots(tmp_path):
    out = tmp_path / "run"
    code, stdout, stderr = run_cli("simulate", "--scenario", "paper", "--method", "qp",
                                   "--solver", "proxsuite", "--out", str(out))
    assert code == 0, stderr
    for name in ("trace.csv", "trace.json", "arm.png", "timeseries.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads(stdout)
    assert summary["method"] == "qp" and summary["solver"] == "proxsuite"
    assert summary["steps"] == 500 and summary["collided"] is False
    assert (out / "arm.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_simulate_variant_and_errors(tmp_path):
    code, stdout, _ = run_cli("simulate", "--variant", "d", "--out", str(tmp_path), "--no-plots")
    assert code == 0
    assert json.loads(stdout)["reference_magnitude_mps"] == 1.5
    assert not (tmp_path / "arm.png").exists()
    code, _, stderr = run_cli("simulate", "--variant", "z", "--out", str(tmp_path))
    assert code == 2 and "--variant: unknown label 'z'" in stderr
    code, _, stderr = run_cli("simulate", "--scenario", "nope", "--out", str(tmp_path))
    assert code == 2 and "unknown built-in 'nope'" in stderr


def test_cli_compare_json_rows():
    code, stdout, stderr = run_cli("compare", "--scenario", "paper", "--json")
    assert code == 0, stderr
    rows = json.loads(stdout)
    assert len(rows) == len(RUNS) == 6
    for r in rows:
        assert set(ROW_KEYS) <= set(r)
    assert [(r["method"], r["solver"]) for r in rows] == [
        ("METHOD_CLOSED_FORM", ""), ("METHOD_CLOSED_FORM_PARTICULAR", ""),
        ("METHOD_MOORE_PENROSE", ""), ("METHOD_MOORE_PENROSE_PARTICULAR", ""),
        ("METHOD_QP", "SOLVER_OSQP"), ("METHOD_QP", "SOLVER_PROXSUITE")]
    by = {(r["method"], r["solver"]): r for r in rows}
    assert by[("METHOD_CLOSED_FORM", "")]["max_qdot_diff_vs_closed_form"] == 0.0
    assert by[("METHOD_MOORE_PENROSE", "")]["max_qdot_diff_vs_closed_form"] is None
    assert isinstance(by[("METHOD_QP", "SOLVER_OSQP")]["max_qdot_diff_vs_closed_form"], float)
    for r in rows:
        assert isinstance(r["collided"], bool)
        assert r["mean_step_us"] > 0 and r["max_ee_error_m"] >= 0 and r["max_abs_qdot"] > 0


def test_compare_table_text():
    scenario = short_scenario()
    traces = [simulate(scenario, m, s) for m, s in RUNS[:1] + RUNS[4:5]]
    text = format_rows([row(t) for t in traces])
    lines = text.splitlines()
    assert lines[0].startswith("method") and lines[2].startswith("closed-form")
    assert lines[3].startswith("qp") and "osqp" in lines[3]
    assert row(traces[0])["method"] == "METHOD_CLOSED_FORM" and traces[1].method is Method.QP
