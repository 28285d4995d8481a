"""Objective terms, one class per module (Pink's tasks): each gives its part of the QP's objective.

* :mod:`.reference`: cost (3), the control points' reference velocities with weights ``k_i``;
* :mod:`.task`: the end-effector task ``J_n qd = Xd_n`` and its ``k_n`` term (Eq. (12));
* :mod:`.regularisation`: the eigenvalue floor (minimum-norm answers on singular arms).
"""

from __future__ import annotations

from .base import CostTerm, Objective
from .reference import GivenReferences, ReferenceTerm, reference_objective, reference_term, stacked_rows
from .regularisation import EIGENVALUE_FLOOR, EigenvalueFloor, floored_hessian
from .task import EndEffectorTask, task_objective

__all__ = ["EIGENVALUE_FLOOR", "CostTerm", "EigenvalueFloor", "EndEffectorTask", "GivenReferences",
           "Objective", "ReferenceTerm", "floored_hessian", "reference_objective", "reference_term",
           "stacked_rows", "task_objective"]
