"""Model-path helpers shared by the tests (qpredund.step): a scenario's step with given options.

The scenario's terms and velocity box (not its own ``[constraints]``), then the limits of the
given ``options`` (their ``dt`` and ``qdot_previous``), for the obstacles given.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

from numpy.typing import ArrayLike

from qpredund.geometry.obstacles import Obstacle
from qpredund.limits import ConstraintOptions
from qpredund.problem import Problem
from qpredund.scenario import Scenario
from qpredund.step import Step, StepSpec


def with_options(spec: StepSpec, options: ConstraintOptions) -> StepSpec:
    """``spec`` with the limits of ``options`` after its own (the velocity box) and their ``dt``."""
    return replace(spec, limits=spec.limits + tuple(options.limits), dt=float(options.dt))


def constrained_step(scenario: Scenario, q: ArrayLike, ee_velocity: ArrayLike,
                     options: ConstraintOptions, *, obstacles: Sequence[Obstacle] | None = None,
                     references: Mapping[str, ArrayLike] | None = None) -> Step:
    """The step of ``scenario`` at ``q`` with the limits of ``options`` (module docstring);
    ``obstacles``: the step's (default the scenario's)."""
    spec = with_options(scenario.step_spec(constraints=False, references=references), options)
    if obstacles is not None:
        spec = spec.with_obstacles(obstacles)
    return spec.at(q, ee_velocity, qdot_previous=options.qdot_previous)


def constrained_problem(scenario: Scenario, q: ArrayLike, ee_velocity: ArrayLike,
                        options: ConstraintOptions, *,
                        obstacles: Sequence[Obstacle] | None = None,
                        references: Mapping[str, ArrayLike] | None = None) -> Problem:
    """:meth:`Problem.from_step` of :func:`constrained_step`."""
    return Problem.from_step(constrained_step(scenario, q, ee_velocity, options,
                                              obstacles=obstacles, references=references))
