"""Benchmark 7: the constrained step of ``harvest_panda``, the one QP against the former LP+QP path.

The scene's constrained run (collision, position and acceleration rows) is simulated once with the
default solver, recording every step's :class:`~qpredund.Problem` (the rows depend on ``q`` and on
the previous command, so the sequence is the closed loop's). Every method then solves the same
sequence in order, one call per step, interleaved in rounds (:func:`~qpredund.bench.stepping.time_methods`):

* ``qp/daqp``, ``qp/proxsuite``: ``Controller.solve`` (the one QP in ``(qd, s[, sigma])``);
* ``lp+qp/osqp``: the former path (:func:`~qpredund.bench.lexicographic.lexicographic_step`: QP,
  then the HiGHS LP for ``s*``, then the QP at ``s*`` or the LP vertex), with OSQP, the former
  default (``formulate`` included, as in ``Controller.solve``).

Reported per method: mean, max and p99 solve time per step, unanswered steps, scaled steps; for
the one QP also how far its ``s`` is from the exact ``s*`` of the LP on the scaled steps (``Δs``),
and the steps whose acceleration limits were relaxed. Targets (issue 11): mean <= 1 ms and
max <= 5 ms per step with DAQP and with ProxSuite.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..controller import Controller
from ..formulation import formulate
from ..problem import Problem
from ..result import DEFAULT_SOLVER, Method, Status
from ..scenario import load_scenario
from ..servo import Servo
from ..solvers import make_solver
from .common import target
from .lexicographic import largest_task_scale, lexicographic_step

#: (method, limit in us) of the issue's targets, for the mean and the max.
MEAN_TARGET_US, MAX_TARGET_US = 1000.0, 5000.0


def harvest_problems(name: str = "harvest_panda", steps: int | None = None) -> list[Problem]:
    """The constrained run's problems, step by step (the closed loop with the default solver):
    :meth:`Problem.from_step` of every step the run's :class:`~qpredund.servo.Servo` solved."""
    scenario = load_scenario(name)
    if steps is not None:
        from dataclasses import replace
        scenario = replace(scenario, duration=min(scenario.duration, steps * scenario.dt))
    if scenario.constraints is None:
        raise ValueError(f"scenario {name!r}: no [constraints] (the constrained step is benchmarked)")
    servo = Servo.from_scenario(scenario, Method.QP, DEFAULT_SOLVER)
    problems: list[Problem] = []
    q = np.array(scenario.q0, dtype=np.float64)
    for _ in range(servo.nominal_steps * 3):
        if servo.done:
            break
        command = servo.step(q)
        assert command.step is not None  # a local servo
        problems.append(Problem.from_step(command.step))
        q = q + command.qdot * servo.dt
    return problems


def step_functions(problems: list[Problem]) -> dict[str, Callable[[int], Any]]:
    """One callable per method: step index -> ``(qdot or None, status, task_scale, sigma)``."""
    controllers = {name: Controller(Method.QP, name) for name in ("daqp", "proxsuite")}
    backend = make_solver("osqp")

    def one_qp(name: str) -> Callable[[int], Any]:
        controller = controllers[name]

        def call(k: int) -> Any:
            r = controller.solve(problems[k])
            return r.qdot, r.status.value, r.task_scale, r.acceleration_relaxation
        return call

    def former(k: int) -> Any:
        answer = lexicographic_step(backend, formulate(problems[k]))
        return answer.qdot, answer.status, answer.task_scale, 0.0

    return {"qp/daqp": one_qp("daqp"), "qp/proxsuite": one_qp("proxsuite"), "lp+qp/osqp": former}


def run(*, steps: int | None = None, rounds: int = 5) -> dict[str, Any]:
    """Benchmark 7; ``steps`` cuts the scene (``--quick``)."""
    from .stepping import time_methods

    problems = harvest_problems(steps=steps)
    functions = step_functions(problems)
    stats, answers = time_methods(functions, len(problems), 0, rounds, "harvest_panda steps")
    summary: dict[str, Any] = {}
    for name, values in answers.items():
        statuses = [v[1] for v in values]
        summary[name] = {
            "unanswered_steps": sum(1 for v in values if v[0] is None),
            "scaled_steps": sum(1 for s in statuses if s in ("scaled", "vertex")),
            "lp_vertex_steps": statuses.count("vertex"),
            "relaxed_steps": sum(1 for v in values if v[3] > 0.0),
            "max_relaxation": max((v[3] for v in values), default=0.0),
        }
    # The one QP's s against the exact s* of the LP, on the steps it scaled.
    exact = {}
    for k, value in enumerate(answers["qp/daqp"]):
        if value[1] == Status.SCALED.value:
            exact[k] = largest_task_scale(formulate(problems[k])).scale
    for name in ("qp/daqp", "qp/proxsuite"):
        gaps = [abs(answers[name][k][2] - s) for k, s in exact.items()
                if s is not None and answers[name][k][0] is not None]
        summary[name]["max_task_scale_gap_vs_lp"] = max(gaps, default=0.0)
    targets = []
    for name in ("qp/daqp", "qp/proxsuite"):
        targets.append(target(stats[name].mean_us / MEAN_TARGET_US, 1.0,
                              f"harvest_panda {name} mean <= 1 ms per step"))
        targets.append(target(stats[name].max_us / MAX_TARGET_US, 1.0,
                              f"harvest_panda {name} max <= 5 ms per step"))
    return {
        "steps": len(problems),
        "rounds": rounds,
        "stats": {name: s.as_dict() for name, s in stats.items()},
        "ratios": {f"{m}/lp+qp/osqp (mean)": stats[m].mean_us / stats["lp+qp/osqp"].mean_us
                   for m in ("qp/daqp", "qp/proxsuite")},
        "summary": summary,
        "targets": targets,
    }
