"""``qpredund bench --quick``: it runs and writes the JSON with the expected keys and finite numbers.

No timed assertion anywhere: a slow or busy machine gives slow numbers, never a failure here.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from qpredund import Controller
from qpredund.bench.baselines import numpy_eq21_step, qpsolvers_settings, qpsolvers_step
from qpredund.bench.common import Stats, interleaved
from qpredund.bench.sequences import planar_sequence

STEP_METHODS = {"controller/osqp", "controller/proxsuite", "controller/daqp", "controller/closed-form",
                "controller/osqp+problem", "controller/proxsuite+problem",
                "controller/closed-form+problem", "qpsolvers/osqp", "qpsolvers/proxqp",
                "controller/osqp,shortcut=False", "controller/proxsuite,shortcut=False",
                "controller/daqp,shortcut=False", "controller/daqp+stacked",
                "numpy/eq21"}
STAT_KEYS = {"n", "median_us", "p99_us", "max_us", "mean_us", "min_us"}


def _finite_stats(stats: dict) -> None:
    assert set(stats) == STAT_KEYS
    assert stats["n"] >= 1
    for key in STAT_KEYS - {"n"}:
        assert math.isfinite(stats[key]) and stats[key] > 0.0, (key, stats)
    assert stats["min_us"] <= stats["median_us"] <= stats["p99_us"] <= stats["max_us"]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory) -> tuple[dict, Path, str]:
    folder = tmp_path_factory.mktemp("bench")
    out = subprocess.run(
        [sys.executable, "-m", "qpredund", "bench", "--quick", "--json", str(folder / "r.json"),
         "--out", str(folder)], capture_output=True, text=True, timeout=260, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads((folder / "r.json").read_text()), folder, out.stdout


@pytest.mark.timeout(300)
def test_quick_writes_every_section(quick_run) -> None:
    results, folder, stdout = quick_run
    assert results["quick"] is True
    for key in ("machine", "step_time", "pink", "scaling", "round_trip", "memory", "restarts", "harvest",
                "targets"):
        assert key in results, key
    harvest = results["harvest"]
    assert set(harvest["stats"]) == {"qp/daqp", "qp/proxsuite", "lp+qp/osqp"}
    for stats in harvest["stats"].values():
        _finite_stats(stats)
    assert harvest["summary"]["qp/daqp"]["unanswered_steps"] == 0
    assert len(harvest["targets"]) == 4
    machine = results["machine"]
    assert machine["nproc"] >= 1 and machine["cpu_model"]

    steps = results["step_time"]
    assert set(steps["stats"]) == STEP_METHODS
    for stats in steps["stats"].values():
        _finite_stats(stats)
    for name, value in steps["ratios"].items():
        assert math.isfinite(value) and value > 0.0, name
    assert len(steps["targets"]) == 6  # each target without and with Problem construction
    assert all(set(t) == {"what", "ratio", "limit", "met"} for t in steps["targets"])
    assert set(steps["failed_steps"]) == STEP_METHODS
    assert steps["max_relative_difference"]["controller/closed-form vs numpy/eq21"] < 1e-9

    pink = results["pink"]
    if "skipped" not in pink:  # pin-pink is a bench-only dependency
        for stats in pink["stats"].values():
            _finite_stats(stats)
        assert all(math.isfinite(v) for v in pink["ratios"].values())
        assert pink["fairness"]

    scaling = results["scaling"]
    assert [size["dof"] for size in scaling["sizes"]] == [3, 7, 15, 30, 60]
    for size in scaling["sizes"]:
        assert len(size["stats"]) == 9
        for stats in size["stats"].values():
            _finite_stats(stats)

    rt = results["round_trip"]
    assert {"python-client/serve", "python-client/serve-model", "zenoh-get/serve",
            "zenoh-get/echo"} <= set(rt["stats"])
    for stats in rt["stats"].values():
        _finite_stats(stats)
    assert all(math.isfinite(v) and v > 0 for v in rt["ratios"].values())
    assert rt["server"]["exit_code"] == 0 and rt["echo"]["exit_code"] == 0
    for row in rt["throughput"]["rows"]:
        for side in ("serve", "serve-workers", "echo"):
            assert row[side]["requests"] > 0 and math.isfinite(row[side]["requests_per_s"])
            assert row[side]["errors"] == 0

    assert rt["server_workers_only"]["exit_code"] == 0
    handler = rt["handler_in_process"]
    assert set(handler["stats"]) == {"handler", "parse", "problem", "solve", "response",
                                     "model handler", "model step", "qpsolvers/osqp"}
    for stats in handler["stats"].values():
        _finite_stats(stats)
    for side in ("serve", "serve-workers"):
        hol = rt["head_of_line"][side]
        _finite_stats(hol["fast_alone_us"])
        _finite_stats(hol["fast_beside_slow_us"])
        assert hol["slow"]["count"] >= 1 and hol["slow"]["errors"] == 0
    assert any(t["what"].startswith("handler p50") for t in rt["targets"])

    stages = results["stages"]  # where a round trip goes: every stage measured, server and echo
    assert stages["exit_codes"] == {"server": 0, "echo": 0}
    for path, names in (("serve", ("rtt", "in", "hand-over", "handler", "reply", "final")),
                        ("echo", ("rtt", "in", "reply", "final"))):
        assert stages[path]["requests"] == 20
        for name in names:
            assert math.isfinite(stages[path][name]) and stages[path][name] >= 0, (path, name)
    assert all(math.isfinite(v["median_us"]) for v in stages["handler_idle"].values())
    assert results["control"] == {"skipped": "--quick"} or "skipped" in results["control"]

    memory = results["memory"]
    if "skipped" not in memory:
        assert memory["sessions"] == 100 and memory["server_exit_code"] == 0
        for key in ("rss_ready_mib", "rss_after_first_solve_mib", "rss_with_sessions_mib"):
            assert math.isfinite(memory[key]) and memory[key] > 10.0

    restarts = results["restarts"]
    assert set(restarts["peer"]) == {"graceful", "crash", "rolling"}, restarts
    for row in restarts["peer"].values():
        assert row["longest_gap_ms"] is not None and row["longest_gap_ms"] > 0, row
        assert all(run["answered"] > 0 for run in row["runs"]), row

    assert all(math.isfinite(t["ratio"]) for t in results["targets"])
    assert (folder / "scaling.png").stat().st_size > 1000
    assert (folder / "step_time.png").stat().st_size > 1000
    assert "## 1. Step time" in stdout and "## Targets" in stdout


def test_baselines_solve_the_same_problem() -> None:
    """The hand-written peers answer what the Controller answers (the comparison is like for like)."""
    sequence = planar_sequence(7, 8)
    # DAQP, the default: OSQP on the task-scale QP is not held to 1e-5 (tests/test_core.py).
    closed, controller = Controller("closed-form"), Controller("qp", "daqp")
    for problem, raw in zip(sequence.problems, sequence.raw):
        np.testing.assert_allclose(numpy_eq21_step(raw), closed.solve(problem).qdot,
                                   rtol=1e-9, atol=1e-12)
        answer = controller.solve(problem).qdot
        by_hand = qpsolvers_step(raw, "osqp", qpsolvers_settings("osqp"))
        np.testing.assert_allclose(by_hand, answer, rtol=1e-5, atol=1e-6)
        by_hand = qpsolvers_step(raw, "proxsuite", qpsolvers_settings("proxsuite"))
        np.testing.assert_allclose(by_hand, answer, rtol=1e-5, atol=1e-6)


def test_statistics_and_interleaving() -> None:
    stats = Stats.of([3.0, 1.0, 2.0, 100.0])
    assert stats.median_us == 2.5 and stats.max_us == 100.0 and stats.min_us == 1.0
    blocks = list(interleaved(["a", "b"], 10, 3))
    assert [name for name, _ in blocks] == ["a", "b"] * 3
    for name in "ab":
        covered = [k for n, block in blocks if n == name for k in block]
        assert covered == list(range(10))
