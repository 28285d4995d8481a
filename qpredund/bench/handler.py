"""The server's request handler in process (no Zenoh), whole and stage by stage.

The payloads are the raw-mode ``SolveRequest`` bytes of the 7-DoF sequence of benchmark 1 (one
``client_id``: the server keeps that session warm, as for a control loop).

* ``handler``: :meth:`~qpredund.service.handlers.RequestHandler.handle`, bytes in, reply bytes
  out: what a queryable thread runs per request. Target: p50 <= :data:`LIMIT_US`.
* the stages, each timed alone on the same payloads (so they add up to about the whole):
  ``parse`` (bytes to message), ``problem`` (message to a validated
  :class:`~qpredund.Problem`, :func:`~qpredund.wire.problem_from_request`), ``solve``
  (``Controller.solve`` with the server's default solver: formulation, the shortcut or the
  solver, answer checks, ``Result`` with its derived fields, which the reply reads),
  ``response`` (``Result`` to reply bytes);
* model mode, the same steps as a robot client sends them (the bundled Panda with the pose task,
  :data:`~qpredund.bench.served.MODEL_CONFIG`: ``q``, five references, bounds):
  ``model handler`` (bytes in, reply bytes out) and ``model step``
  (:func:`~qpredund.service.handlers.model_step`: kinematics at ``q``, the terms, the bounds,
  the rows);
* the baseline, in the same run: ``qpsolvers/osqp``, the hand-written ``qpsolvers.solve_qp`` step
  of benchmark 1 on the same matrices (what a user would write without qpredund, without a
  wire in front of it).
"""

from __future__ import annotations

import gc
from collections.abc import Callable
from typing import Any

from .common import Progress, Stats, ratio, time_call
from .sequences import ControlSequence
from .served import CLIENT_ID, MODEL_CONFIG, MODEL_ROBOT

#: Target of the issue: the in-process handler for a 7-DoF raw request, p50, microseconds.
LIMIT_US = 80.0


def _time(function: Callable[[int], Any], count: int, warmup: int) -> Stats:
    for i in range(warmup):
        function(i)
    gc.collect()
    return Stats.of([time_call(lambda: function(i))[0] for i in range(count)])  # noqa: B023 - called at once


def run(sequence: ControlSequence, payloads: list[bytes], *, count: int, warmup: int
        ) -> dict[str, Any]:
    """The section ``handler_in_process`` of benchmark 4."""
    import tomllib
    import warnings

    from ..client import model_request
    from ..controller import Controller
    from ..service import ServeConfig
    from ..service.config import parse_config
    from ..service.handlers import PoolCache, RequestHandler, ServedRobot, model_step
    from ..wire import parse_request, problem_from_request, response_from_result
    from .baselines import qpsolvers_settings, qpsolvers_step

    config = ServeConfig()
    handler = RequestHandler({e.name: ServedRobot.load(e) for e in config.robots},
                             config.defaults, config.max_sessions)
    pools = PoolCache()
    n = len(payloads)
    requests = [parse_request(p) for p in payloads]
    problems = [problem_from_request(r) for r in requests]
    controller = Controller(config.defaults.method, config.defaults.solver)
    results = [controller.solve(p) for p in problems]
    raws = sequence.raw
    options = qpsolvers_settings("osqp")
    functions: dict[str, Callable[[int], Any]] = {
        "handler": lambda i: handler.handle(payloads[i % n], None, pools),
        "parse": lambda i: parse_request(payloads[i % n]),
        "problem": lambda i: problem_from_request(requests[i % n]),
        # .cost: the Result's derived fields are computed on first read, and the reply reads them
        "solve": lambda i: controller.solve(problems[i % n]).cost,
        "response": lambda i: response_from_result(results[i % n], i).SerializeToString(),
    }
    if sequence.inputs:
        model_config = parse_config(tomllib.loads(MODEL_CONFIG))
        model_handler = RequestHandler({e.name: ServedRobot.load(e) for e in model_config.robots},
                                       model_config.defaults, model_config.max_sessions)
        served = model_handler.robots[MODEL_ROBOT]
        model_payloads = [
            model_request(MODEL_ROBOT, q, ee_velocity, references, sequence.weights,
                          qdot_min=-sequence.bound, qdot_max=sequence.bound,
                          client_id=CLIENT_ID + "-model", seq=k + 1).SerializeToString()
            for k, (q, ee_velocity, references) in enumerate(sequence.inputs[:n])]
        model_requests = [parse_request(p) for p in model_payloads]
        m = len(model_payloads)
        functions["model handler"] = lambda i: model_handler.handle(model_payloads[i % m], served,
                                                                    pools)
        functions["model step"] = lambda i: model_step(model_requests[i % m], served)
    functions["qpsolvers/osqp"] = lambda i: qpsolvers_step(raws[i % len(raws)], "osqp", options)
    stats: dict[str, Stats] = {}
    with warnings.catch_warnings(), Progress(len(functions), "handler in process") as bar:
        warnings.simplefilter("ignore")
        for name, function in functions.items():
            stats[name] = _time(function, count, warmup)
            bar.update()
    handler_p50 = stats["handler"].median_us
    return {
        "stats": {name: s.as_dict() for name, s in stats.items()},
        "stages_p50_us": {name: stats[name].median_us
                          for name in ("parse", "problem", "solve", "response", "model step")
                          if name in stats},
        "solver": config.defaults.solver.value,
        "ratios": {"handler p50 / qpsolvers/osqp p50":
                   ratio(handler_p50, stats["qpsolvers/osqp"].median_us)},
        "targets": [{"what": f"handler p50 <= {LIMIT_US:g} us (7-DoF raw request, in process)",
                     "ratio": handler_p50 / LIMIT_US, "limit": 1.0,
                     "met": bool(handler_p50 <= LIMIT_US), "value_us": handler_p50}],
    }
