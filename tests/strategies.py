"""Hypothesis strategies for random problems of cost (3) (shared by the core tests)."""

from __future__ import annotations

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from qpredund import Problem, Term, solve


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


@st.composite
def one_active_bound(draw, *, dof: int = 3, condition: float = 240.0) -> tuple[Problem, np.ndarray]:
    """``(problem, optimum)``: ``Sigma1^`` with condition number ``condition`` (one reference term
    ``J = diag(sqrt(lambda / 2)) Q'``, ``k_n = 0``), a task of 1 or 2 rows, and bounds of which
    exactly one binds at the optimum: the unbounded optimum (Eq. (21)) beyond it, every other bound
    at +-1e3. ``optimum`` is the exact answer, from the KKT system of that active set (the task
    rows and that bound) solved on its own (numpy), with its multiplier checked ``> 0``.

    The family of issue 28's hidden check (n = 3, condition 240, one bound active), on which
    ProxQP's answer was 2.1e-6 relative off.
    """
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    task = draw(st.integers(1, dof - 1))
    rotation, _ = np.linalg.qr(rng.normal(size=(dof, dof)))
    middle = np.exp(rng.uniform(0.0, np.log(condition), size=dof - 2))
    eigenvalues = float(np.exp(rng.uniform(-2.0, 2.0))) * np.concatenate([[1.0], middle, [condition]])
    jacobian = np.sqrt(eigenvalues / 2.0)[:, None] * rotation.T      # 2 J'J = Q diag(lambda) Q'
    term = Term(jacobian, rng.normal(size=dof), 1.0, "p0")
    ee_jacobian = rng.normal(size=(task, dof))
    ee_velocity = rng.normal(size=task)
    free = Problem([term], ee_jacobian, ee_velocity, ee_weight=0.0)
    unbounded = solve(free, "closed-form").qdot
    joint = draw(st.integers(0, dof - 1))
    cut = 10.0 ** float(rng.uniform(-6.0, 0.0)) * (abs(float(unbounded[joint])) + 0.1)
    lower, upper = np.full(dof, -1e3), np.full(dof, 1e3)
    if draw(st.booleans()):
        upper[joint] = unbounded[joint] - cut
        sign = 1.0
    else:
        lower[joint] = unbounded[joint] + cut
        sign = -1.0
    problem = Problem([term], ee_jacobian, ee_velocity, lower, upper, ee_weight=0.0)
    P = 2.0 * jacobian.T @ jacobian
    q = -2.0 * jacobian.T @ term.velocity
    rows = np.vstack([ee_jacobian, sign * np.eye(dof)[joint]])
    rhs = np.concatenate([ee_velocity, [sign * (upper if sign > 0 else lower)[joint]]])
    kkt = np.block([[P, rows.T], [rows, np.zeros((task + 1, task + 1))]])
    solution = np.linalg.solve(kkt, np.concatenate([-q, rhs]))
    assume(solution[-1] > 1e-9 * max(1.0, float(np.max(np.abs(q)))))   # the bound pushes back
    optimum = solution[:dof]
    assume(np.all(np.abs(optimum) < 1e3 - 1.0))                        # no other bound binds
    return problem, optimum


@st.composite
def singular_problems(draw) -> Problem:
    """Random problems whose Sigma1^ is singular: every Jacobian blind to a random direction ``v``
    (a joint motion that moves no control point, like a flange on the last joint's axis)."""
    base = draw(problems(bounded="wide", min_dof=4))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    v = rng.normal(size=base.dof)
    v /= np.linalg.norm(v)
    blind = np.eye(base.dof) - np.outer(v, v)
    terms = tuple(Term(t.jacobian @ blind, t.velocity, t.weight, t.point) for t in base.terms)
    return Problem(terms, base.ee_jacobian @ blind, base.ee_velocity, base.qdot_min, base.qdot_max)
