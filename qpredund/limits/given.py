"""Rows given as they are: a request's own ``inequality_matrix`` rows ``G qd <= h`` in model mode.

Not built from options (no registry entry): the rows come with the request, already validated
at the edge (:func:`qpredund.wire.inequalities_from_request`), and go before the rows of the
request's constraint options, as labelled (``row<i>`` when unnamed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..arrays import FloatArray
from .base import Limit
from .rows import InequalityRows

if TYPE_CHECKING:
    from ..state import StepState


@dataclass(frozen=True, eq=False)
class GivenRows(Limit):
    """``matrix qd <= bound`` (k x dof, k), one label per row (empty: ``row<i>``)."""

    matrix: FloatArray
    bound: FloatArray
    labels: tuple[str, ...] = ()

    def compute_rows(self, state: StepState) -> InequalityRows:
        labels = self.labels or tuple(f"row{i}" for i in range(self.matrix.shape[0]))
        return InequalityRows(self.matrix, self.bound, labels)
