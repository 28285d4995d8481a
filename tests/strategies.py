"""Hypothesis strategies for random problems of cost (3) (shared by the core tests)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from qpredund import Problem, Term


@st.composite
def problems(draw, *, bounded: str = "none", min_dof: int = 3, max_dof: int = 8) -> Problem:
    """A random well-conditioned problem.

    ``bounded``: ``"none"``; ``"wide"`` (bounds far from the unbounded optimum, never binding);
    ``"binding"`` (a feasible point inside the bounds, the unbounded optimum outside them);
    ``"tight"`` (bounds that may not admit the full task).
    """
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    dof = draw(st.integers(min_dof, max_dof))
    task = draw(st.integers(1, min(3, dof - 1)))
    terms = tuple(
        Term(rng.normal(size=(rows, dof)), rng.normal(size=rows), float(rng.uniform(0.1, 2.0)),
             f"p{i}")
        for i, rows in enumerate(draw(st.lists(st.integers(2, 3), min_size=1, max_size=3))))
    missing = dof - task - sum(t.jacobian.shape[0] for t in terms)
    if missing > 0:  # enough stacked rows for a positive-definite Sigma1^
        terms += (Term(rng.normal(size=(missing, dof)), rng.normal(size=missing), 1.0, "extra"),)
    ee_jacobian = rng.normal(size=(task, dof))
    if bounded == "binding":
        inside = rng.uniform(-0.5, 0.5, size=dof)
        ee_velocity = ee_jacobian @ inside
        limit = np.full(dof, 1.0)
        # Pull the references far out so that the unbounded optimum leaves the box.
        terms = tuple(Term(t.jacobian, 20.0 * t.velocity, t.weight, t.point) for t in terms)
        return Problem(terms, ee_jacobian, ee_velocity, -limit, limit)
    ee_velocity = rng.normal(size=task)
    if bounded == "none":
        return Problem(terms, ee_jacobian, ee_velocity)
    if bounded == "wide":
        return Problem(terms, ee_jacobian, ee_velocity, np.full(dof, -1e3), np.full(dof, 1e3))
    limit = rng.uniform(0.05, 0.5, size=dof)
    return Problem(terms, ee_jacobian, 5.0 * ee_velocity, -limit, limit)
