"""Benchmark 3: step time against the number of joints, every method, planar arms of 3 to 60 links.

For each size the sequence is :func:`~qpredund.bench.sequences.planar_sequence` (a reference on every
link end but the last, the tip on a circle, bounds that sometimes bind), and every method runs it as
in benchmark 1: warm-up, then each step timed once, methods interleaved per round.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from ..controller import Controller
from .baselines import numpy_eq21_step, qpsolvers_settings, qpsolvers_step
from .common import say
from .sequences import ControlSequence, planar_sequence
from .stepping import time_methods

DOFS = (3, 7, 15, 30, 60)
#: The Controller methods (method, solver) timed at every size.
CONTROLLER_METHODS = (("qp", "osqp"), ("qp", "proxsuite"), ("closed-form", None),
                      ("closed-form-particular", None), ("moore-penrose", None),
                      ("moore-penrose-particular", None))


def functions_for(sequence: ControlSequence) -> dict[str, Callable[[int], Any]]:
    problems, raws = sequence.problems, sequence.raw
    functions: dict[str, Callable[[int], Any]] = {}
    for method, solver in CONTROLLER_METHODS:
        controller = Controller(method, solver or "osqp")
        name = f"controller/{method}" + (f"/{solver}" if solver else "")
        functions[name] = (lambda c: (lambda k: c.solve(problems[k]).qdot))(controller)
    osqp_options = qpsolvers_settings("osqp")
    proxqp_options = qpsolvers_settings("proxsuite")
    functions["qpsolvers/osqp"] = lambda k: qpsolvers_step(raws[k], "osqp", osqp_options)
    functions["qpsolvers/proxqp"] = lambda k: qpsolvers_step(raws[k], "proxsuite", proxqp_options)
    functions["numpy/eq21"] = lambda k: numpy_eq21_step(raws[k])
    return functions


def run(*, steps: int, warmup: int, rounds: int, dofs: Sequence[int] = DOFS) -> dict[str, Any]:
    """Benchmark 3; returns the JSON section (``sizes``: one entry per DoF)."""
    sizes = []
    for dof in dofs:
        say(f"scaling: {dof} DoF")
        sequence = planar_sequence(dof, steps)
        stats, answers = time_methods(functions_for(sequence), steps, warmup, rounds,
                                      f"scaling {dof} DoF")
        failures = {name: sum(1 for x in values[warmup:] if x is None)
                    for name, values in answers.items()}
        sizes.append({"dof": dof, "sequence": sequence.describe(),
                      "stats": {name: s.as_dict() for name, s in stats.items()},
                      "failed_steps": failures})
    return {"dofs": list(dofs), "warmup_steps": warmup, "timed_steps": steps - warmup,
            "sizes": sizes}


def plot(section: dict[str, Any], path: str) -> None:
    """Step time against DoF, log-log, one line per method: median (left) and p99 (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    sizes = section["sizes"]
    dofs = [size["dof"] for size in sizes]
    names = list(sizes[0]["stats"])
    figure, axes = plt.subplots(1, 2, figsize=(11.0, 5.0), dpi=120, sharey=True)
    for axis, statistic, title in ((axes[0], "median_us", "median"), (axes[1], "p99_us", "p99")):
        for name in names:
            values = [size["stats"][name][statistic] for size in sizes]
            style = "-" if name.startswith("controller/") else "--"
            axis.plot(dofs, values, style, marker="o", markersize=4, label=name)
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.xaxis.set_minor_formatter(NullFormatter())
        axis.set_xticks(dofs)
        axis.set_xticklabels([str(d) for d in dofs])
        axis.set_xlabel("degrees of freedom (planar arm, a reference on every link)")
        axis.set_title(f"{title} step time")
        axis.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("step time per control step, µs")
    axes[0].legend(fontsize=7, title="solid: Controller.solve; dashed: by hand", title_fontsize=7)
    figure.suptitle("qpredund bench: step time against DoF")
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
