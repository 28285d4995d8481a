"""The path clock (issue 11, item 4): scaled steps slow the path down instead of leaving it behind.

``tau_{k+1} = tau_k + s_k dt`` (``s_k`` the answer's task scale, 0 without ``qd``); the run lasts
until ``tau`` reaches the duration, at most ``MAX_DURATION_FACTOR`` times the nominal steps. Rows
report the time-lag error (against ``x_d(t_k)``), the distance from the path's geometry, the run's
duration and the largest command jump.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpredund.errors import InvalidScenario
from qpredund.experiments.compare import format_rows
from qpredund.experiments.rows import row
from qpredund.result import Method, Solver, Status
from qpredund.scenario import parse_scenario
from qpredund.simulation import MAX_DURATION_FACTOR, simulate
from qpredund.trajectory import Trajectory


def slow_arm(qdot_max: float, duration: float = 1.0):
    """The paper's start, the ee 0.2 m right in 1 s (peak 0.375 m/s), joints bounded by ``qdot_max``."""
    return parse_scenario({
        "duration": duration, "dt": 0.01, "tracking_gain": 20.0,
        "robot": {"kind": "planar", "link_lengths": [1.0, 1.0, 1.0]},
        "initial": {"q0_deg": [180.0, -90.0, 0.0]},
        "path": {"waypoints": [[-1.0, 2.0], [-0.8, 2.0]], "times": [0.0, 1.0]},
        "references": {"source": "explicit",
                       "points": {"link1": {"direction": [-1.0, 1.0], "magnitude": 0.05},
                                  "link2": {"direction": [-1.0, 1.0], "magnitude": 0.05}}},
        "limits": {"use_velocity_limits": True, "qdot_max": qdot_max},
    }, default_name="slow")


@pytest.fixture(scope="module")
def scaled_run():
    return simulate(slow_arm(0.05), Method.QP, Solver.OSQP, progress=False)


def test_scaled_steps_advance_the_clock_by_their_scale(scaled_run):
    trace = scaled_run
    scaled = np.array([s is Status.SCALED for s in trace.status])
    assert scaled.sum() >= 10                         # the scene does slow down on some steps
    assert np.all(trace.task_scale[scaled] < 1.0)
    assert np.allclose(np.diff(trace.path_time), trace.task_scale * trace.dt, atol=1e-12)
    assert trace.path_time[0] == 0.0
    assert 1.0 - 1e-9 <= trace.path_time[-1] < 1.0 + trace.dt


def test_a_slowed_path_arrives_later_and_stays_on_the_path(scaled_run):
    trace = scaled_run
    assert trace.path_done
    assert trace.duration > trace.nominal_duration + 0.05        # it took longer ...
    assert trace.duration <= MAX_DURATION_FACTOR * trace.nominal_duration
    assert trace.max_path_distance < 1e-3                         # ... on the path ...
    assert trace.max_ee_error < 1e-3                              # ... tracking the clock's target,
    assert trace.max_time_lag_error > 0.01                        # behind the wall-clock one
    assert trace.ee_error[-1] < 1e-3                              # and it arrives
    assert np.all(np.abs(trace.qdot) <= 0.05 + 1e-9)


def test_an_unscaled_run_is_the_wall_clock_run():
    trace = simulate(slow_arm(1.0), Method.CLOSED_FORM, progress=False)
    assert trace.qdot.shape[0] == trace.nominal_steps == 100 and trace.path_done
    assert np.array_equal(trace.path_time, trace.t)
    assert np.array_equal(trace.time_lag_error, trace.ee_error)
    assert trace.duration == pytest.approx(trace.nominal_duration)


def test_a_stuck_arm_stops_at_the_documented_cap():
    trace = simulate(slow_arm(1e-4), Method.QP, Solver.OSQP, progress=False)
    assert not trace.path_done
    assert trace.qdot.shape[0] == math.ceil(MAX_DURATION_FACTOR * trace.nominal_steps)
    assert trace.path_time[-1] < 1.0
    r = row(trace)
    assert r["path_done"] is False and r["duration_s"] == pytest.approx(3.0)
    assert "3.00!" in format_rows([r])


def test_rows_report_lag_path_distance_time_and_jump(scaled_run):
    r = row(scaled_run)
    assert r["max_time_lag_error_m"] == pytest.approx(scaled_run.max_time_lag_error)
    assert r["max_path_distance_m"] == pytest.approx(scaled_run.max_path_distance)
    assert r["duration_s"] > r["nominal_duration_s"] == pytest.approx(1.0)
    previous = np.vstack([np.zeros((1, 3)), scaled_run.qdot[:-1]])
    assert r["max_qdot_jump"] == pytest.approx(float(np.abs(scaled_run.qdot - previous).max()))
    table = format_rows([r])
    for header in ("lag mm", "off path mm", "time s", "max jump"):
        assert header in table


def test_trace_files_carry_the_clock(scaled_run, tmp_path):
    data = scaled_run.to_dict()
    assert len(data["path_time"]) == len(data["t"]) == len(data["path_distance"])
    header = scaled_run.write_csv(tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["step", "t", "path_time"]


# -- Trajectory.distance ----------------------------------------------------------------------------


def test_distance_is_to_the_nearest_point_of_the_polyline():
    path = Trajectory.through([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], [0.0, 1.0, 2.0])
    assert path.distance([0.5, 0.0]) == 0.0
    assert path.distance([0.5, -0.3]) == pytest.approx(0.3)
    assert path.distance([1.2, 0.5]) == pytest.approx(0.2)         # the second segment
    assert path.distance([-0.3, -0.4]) == pytest.approx(0.5)       # beyond the first waypoint
    assert path.distance([1.0, 1.5]) == pytest.approx(0.5)         # beyond the last
    assert Trajectory.through([[0.0, 0.0, 1.0]]).distance([0.0, 3.0, 1.0]) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="point"):
        path.distance([1.0, 2.0, 3.0])


def test_a_scenario_still_rejects_bad_paths():
    with pytest.raises(InvalidScenario, match="path.times"):
        Trajectory.through([[0.0, 0.0], [1.0, 0.0]], [0.0, 0.0])


# -- the remote loop (simulate_remote) follows the same clock -----------------------------------------


def test_remote_loop_slows_the_path_like_the_local_one(scaled_run):
    from service_fixtures import start_server

    from qpredund.client import Client
    from qpredund.remote import simulate_remote

    with start_server() as server:
        with Client(connect=[server.endpoint], timeout=5.0) as client:
            remote = simulate_remote(client, "planar3", slow_arm(0.05), Method.QP, Solver.OSQP,
                                     client_id="clock-test")
    assert remote.path_done and remote.qdot.shape == scaled_run.qdot.shape
    assert np.allclose(remote.path_time, scaled_run.path_time, atol=1e-6)
    assert remote.max_path_distance < 1e-3 and remote.duration > remote.nominal_duration + 0.05
