"""Benchmark 1: the step time in process on the 7-DoF control loop, against the hand-written peers.

Each method runs the same sequence (:func:`~qpredund.bench.sequences.panda_sequence`) in order,
one call per step: a warm-up of the first steps, then every remaining step timed once. The timed
steps are cut into rounds and the methods take turns per round (interleaved), so a slow moment of the
machine does not land on one method only.

Methods:

* ``controller/osqp``, ``controller/proxsuite``, ``controller/daqp``, ``controller/closed-form``: one warm
  ``Controller`` each, ``Controller.solve(problem)`` on a prebuilt :class:`~qpredund.Problem`
  (what the targets are about). The ``+problem`` variants also build the ``Problem`` from the
  arrays inside the timed call (validation included), the whole cost to a user;
  ``controller/daqp+stacked`` builds it with :meth:`~qpredund.Problem.from_stacked` from the
  terms' rows stacked in the timed call (the cheaper way in).
* ``controller/<solver>,shortcut=False``: the same with ``Controller(..., shortcut=False)``, so
  that the solver is called on every step; the default Controller answers a step on which no bound
  or row is active with Eq. (21) and no solver call (:mod:`qpredund.controller`), so these rows are
  what the solver backends themselves cost.
* ``qpsolvers/osqp``, ``qpsolvers/proxqp``: cost (3) written out with numpy and
  ``qpsolvers.solve_qp`` with equivalent tolerances (:mod:`~qpredund.bench.baselines`).
* ``numpy/eq21``: Eq. (21) typed in from the paper with ``np.linalg.inv``.

Targets: OSQP <= 0.1x and ProxSuite <= 0.4x of the hand-written ``solve_qp`` (same solver), the
closed form <= 0.6x of the numpy transcription; ratios of medians.
"""

from __future__ import annotations

import gc
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from ..controller import Controller, relative_difference
from ..problem import Problem, Term
from .baselines import numpy_eq21_step, qpsolvers_settings, qpsolvers_step
from .common import Progress, Stats, interleaved, ratio, target, time_call
from .sequences import ControlSequence, Raw

#: (method, baseline, limit) of the issue's targets.
TARGETS = (("controller/osqp", "qpsolvers/osqp", 0.1),
           ("controller/proxsuite", "qpsolvers/proxqp", 0.4),
           ("controller/closed-form", "numpy/eq21", 0.6))


def problem_from_raw(raw: Raw) -> Problem:
    """What a user writes each step to hand the arrays to qpredund."""
    terms = tuple(Term(jacobian=J, velocity=xd, weight=k)
                  for J, xd, k in zip(raw.jacobians, raw.velocities, raw.weights))
    return Problem(terms=terms, ee_jacobian=raw.ee_jacobian, ee_velocity=raw.ee_velocity,
                   qdot_min=raw.lb, qdot_max=raw.ub, ee_weight=raw.ee_weight)


def stacked_problem_from_raw(raw: Raw) -> Problem:
    """The same problem through :meth:`Problem.from_stacked` (the terms' rows stacked by the
    caller each step: the cheaper way in)."""
    return Problem.from_stacked(np.vstack(raw.jacobians), np.concatenate(raw.velocities),
                                [j.shape[0] for j in raw.jacobians], raw.weights,
                                [""] * len(raw.jacobians), raw.ee_jacobian, raw.ee_velocity,
                                qdot_min=raw.lb, qdot_max=raw.ub, ee_weight=raw.ee_weight)


def step_functions(sequence: ControlSequence) -> dict[str, Callable[[int], Any]]:
    """One callable per method: step index -> joint velocity (or ``None`` on failure)."""
    problems, raws = sequence.problems, sequence.raw
    controllers = {name: Controller(*spec) for name, spec in (
        ("osqp", ("qp", "osqp")), ("proxsuite", ("qp", "proxsuite")), ("daqp", ("qp", "daqp")),
        ("closed-form", ("closed-form",)),
        ("osqp+problem", ("qp", "osqp")), ("proxsuite+problem", ("qp", "proxsuite")),
        ("closed-form+problem", ("closed-form",)), ("daqp+stacked", ("qp", "daqp")))}
    controllers.update({f"{name},shortcut=False": Controller("qp", name, shortcut=False)
                        for name in ("osqp", "proxsuite", "daqp")})
    osqp_options = qpsolvers_settings("osqp")
    proxqp_options = qpsolvers_settings("proxsuite")

    def controller(name: str) -> Callable[[int], Any]:
        c = controllers[name]
        return lambda k: c.solve(problems[k]).qdot

    def controller_with_problem(name: str) -> Callable[[int], Any]:
        c = controllers[name]
        return lambda k: c.solve(problem_from_raw(raws[k])).qdot

    return {
        "controller/osqp": controller("osqp"),
        "controller/proxsuite": controller("proxsuite"),
        "controller/daqp": controller("daqp"),
        "controller/closed-form": controller("closed-form"),
        **{f"controller/{name},shortcut=False": controller(f"{name},shortcut=False")
           for name in ("osqp", "proxsuite", "daqp")},
        "controller/osqp+problem": controller_with_problem("osqp+problem"),
        "controller/proxsuite+problem": controller_with_problem("proxsuite+problem"),
        "controller/closed-form+problem": controller_with_problem("closed-form+problem"),
        "controller/daqp+stacked": lambda k: controllers["daqp+stacked"].solve(
            stacked_problem_from_raw(raws[k])).qdot,
        "qpsolvers/osqp": lambda k: qpsolvers_step(raws[k], "osqp", osqp_options),
        "qpsolvers/proxqp": lambda k: qpsolvers_step(raws[k], "proxsuite", proxqp_options),
        "numpy/eq21": lambda k: numpy_eq21_step(raws[k]),
    }


def time_methods(functions: dict[str, Callable[[int], Any]], steps: int, warmup: int,
                 rounds: int, label: str) -> tuple[dict[str, Stats], dict[str, list]]:
    """Warm up on steps ``0 .. warmup-1``, then time every later step once per method, interleaved."""
    names = list(functions)
    samples: dict[str, list[float]] = {name: [] for name in names}
    answers: dict[str, list] = {name: [None] * steps for name in names}
    timed = steps - warmup
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # qpsolvers/OSQP chatter must not be timed
        with Progress(len(names) * steps, label) as bar:
            for name in names:
                for k in range(warmup):
                    answers[name][k] = functions[name](k)
                bar.update(warmup)
            for name, block in interleaved(names, timed, rounds):
                gc.collect()
                function = functions[name]
                for offset in block:
                    k = warmup + offset
                    elapsed, answers[name][k] = time_call(lambda: function(k))  # noqa: B023 - called at once
                    samples[name].append(elapsed)
                bar.update(len(block))
    return {name: Stats.of(values) for name, values in samples.items()}, answers


def max_difference(a: list, b: list) -> float | None:
    """Largest ``relative_difference`` between two methods' answers over the steps both solved."""
    worst = None
    for x, y in zip(a, b):
        if x is None or y is None:
            continue
        d = relative_difference(np.asarray(x), np.asarray(y))
        worst = d if worst is None else max(worst, d)
    return worst


def run(sequence: ControlSequence, *, warmup: int, rounds: int) -> dict[str, Any]:
    """Benchmark 1 on ``sequence``; returns the JSON section."""
    functions = step_functions(sequence)
    stats, answers = time_methods(functions, len(sequence), warmup, rounds, "step time")
    ratios = {f"{m}/{b}": ratio(stats[m].median_us, stats[b].median_us) for m, b, _ in TARGETS}
    ratios.update({f"{m}+problem/{b}": ratio(stats[m + "+problem"].median_us, stats[b].median_us)
                   for m, b, _ in TARGETS})
    ratios.update({f"p99 {m}/{b}": ratio(stats[m].p99_us, stats[b].p99_us) for m, b, _ in TARGETS})
    targets = [target(ratios[f"{m}/{b}"], limit, f"{m} <= {limit}x {b} (median)")
               for m, b, limit in TARGETS]
    # the Python API as a user calls it: the Problem built from the arrays, then solved
    targets += [target(ratios[f"{m}+problem/{b}"], limit, f"{m}+problem <= {limit}x {b} (median)")
                for m, b, limit in TARGETS]
    failures = {name: sum(1 for x in answers[name][warmup:] if x is None) for name in answers}
    agreement = {
        "controller/osqp vs qpsolvers/osqp": max_difference(answers["controller/osqp"],
                                                            answers["qpsolvers/osqp"]),
        "controller/proxsuite vs qpsolvers/proxqp": max_difference(answers["controller/proxsuite"],
                                                                   answers["qpsolvers/proxqp"]),
        "controller/osqp vs controller/proxsuite": max_difference(answers["controller/osqp"],
                                                                  answers["controller/proxsuite"]),
        "controller/closed-form vs numpy/eq21": max_difference(answers["controller/closed-form"],
                                                               answers["numpy/eq21"]),
        **{f"controller/{name} vs controller/{name},shortcut=False": max_difference(
            answers[f"controller/{name}"], answers[f"controller/{name},shortcut=False"])
           for name in ("osqp", "proxsuite", "daqp")},
    }
    return {
        "sequence": sequence.describe(),
        "warmup_steps": warmup,
        "timed_steps": len(sequence) - warmup,
        "rounds": rounds,
        "stats": {name: s.as_dict() for name, s in stats.items()},
        "ratios": ratios,
        "targets": targets,
        "failed_steps": failures,
        "max_relative_difference": agreement,
        "baseline_settings": {"qpsolvers/osqp": _printable(qpsolvers_settings("osqp")),
                              "qpsolvers/proxqp": _printable(qpsolvers_settings("proxsuite"))},
    }


def _printable(options: dict[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in options.items() if key not in ("verbose", "raise_error")}
