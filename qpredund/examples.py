"""Built-in example problems (the planar 3-link arm of the paper, without the robots package)."""

from __future__ import annotations

import math

import numpy as np

from .arrays import FloatArray
from .problem import Problem, Term

#: The paper's starting configuration (Simulation section): theta0 = (pi, -pi/2, 0), rad.
PAPER_THETA0 = (math.pi, -math.pi / 2, 0.0)


def planar_point_jacobian(link_lengths: tuple[float, ...], q: FloatArray, link: int) -> FloatArray:
    """Linear-velocity Jacobian (2 x dof), m/rad, of the end of link ``link`` (1-based) of a planar arm.

    ``x_k = sum_{j<=k} l_j cos(q_1 + ... + q_j)``; column ``c <= k`` is ``(-(y_k - y_{c-1}), x_k - x_{c-1})``.
    """
    angles = np.cumsum(q)
    joints = np.vstack([[0.0, 0.0], np.cumsum(
        np.column_stack([np.cos(angles), np.sin(angles)]) * np.asarray(link_lengths)[:, None], axis=0)])
    end = joints[link]
    jacobian = np.zeros((2, len(q)))
    for c in range(link):
        offset = end - joints[c]
        jacobian[:, c] = (-offset[1], offset[0])
    return jacobian


def paper_example(ee_velocity: tuple[float, float] = (0.1, 0.0),
                  reference: tuple[float, float] = (-0.02, 0.0),
                  qdot_limit: float | None = None) -> Problem:
    """The planar 3-link arm with unit links at ``theta0``: links 1-2 pulled along ``reference``
    (m/s), the end-effector asked for ``ee_velocity`` (m/s)."""
    lengths = (1.0, 1.0, 1.0)
    q = np.array(PAPER_THETA0)
    terms = tuple(Term(planar_point_jacobian(lengths, q, k), reference, 1.0, f"link{k}")
                  for k in (1, 2))
    bounds = None if qdot_limit is None else np.full(3, qdot_limit)
    return Problem(terms, planar_point_jacobian(lengths, q, 3), ee_velocity,
                   qdot_min=None if bounds is None else -bounds, qdot_max=bounds)
