"""Objective terms, one class per module (Pink's tasks): each gives rows of cost (3).

* :mod:`.reference`: explicit reference velocities of the control points with weights ``k_i``
  (:class:`ReferenceTerm`), and terms with given Jacobians (:class:`GivenReferences`);
* :mod:`.law`: the reference law at the step's obstacles, at the control points
  (:class:`LawReferences`) and along the links (:class:`LinkReferences`);
* :mod:`.posture`: the posture term (:class:`PostureTerm`);
* :mod:`.task`: the end-effector task ``J_n qd = Xd_n`` and its ``k_n`` term (Eq. (12));
* :mod:`.regularisation`: the eigenvalue floor (minimum-norm answers on singular arms).
"""

from __future__ import annotations

from .base import CostTerm
from .reference import GivenReferences, ReferenceTerm, reference_term, stacked_rows
from .regularisation import EIGENVALUE_FLOOR, EigenvalueFloor
from .task import EndEffectorTask

__all__ = ["EIGENVALUE_FLOOR", "CostTerm", "EigenvalueFloor", "EndEffectorTask", "GivenReferences",
           "ReferenceTerm", "reference_term", "stacked_rows"]
