"""The problem of the seed paper, as values: the terms of cost (3) and the end-effector constraint.

Cost (3) of the paper, for control points ``i = 1 .. n-1`` with Jacobians ``J_i`` (m_i x dof) and
reference velocities ``Xd_i`` (m/s)::

    G(qd) = sum_i k_i |Xd_i - J_i qd|^2                                   (3)

is minimised over the joint velocities ``qd`` (rad/s) subject to the end-effector equality

    J_n qd = Xd_n                                                          (7), (11)

and, beyond the paper, the joint-velocity bounds ``qdot_min <= qd <= qdot_max`` and optional extra
inequality rows ``G_in qd <= h_in`` (collision constraints, position and acceleration limits).

Construction validates everything and raises :class:`~qpredund.errors.InvalidProblem` naming the
field and the value; a constructed :class:`Problem` is immutable (read-only arrays).
"""

from __future__ import annotations

import operator
from collections.abc import Iterable, Sequence
from dataclasses import MISSING, dataclass, field, fields
from functools import partial
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from .arrays import (
    _BOUND_SQUARED,
    MAX_DOF,
    MAX_INEQUALITIES,
    MAX_MAGNITUDE,
    MAX_TASK_ROWS,
    MAX_TERMS,
    FloatArray,
    _certified,
    _frozen,
    _preview,
    as_matrix,
    as_vector,
    as_weight,
)
from .errors import InvalidProblem
from .lazy import derived, materialised


class _Rows(Protocol):
    """Labelled rows as :meth:`Problem.from_step` reads them (:class:`~qpredund.limits.InequalityRows`)."""

    @property
    def matrix(self) -> FloatArray: ...
    @property
    def bound(self) -> FloatArray: ...
    @property
    def labels(self) -> tuple[str, ...]: ...
    @property
    def relaxation(self) -> FloatArray | None: ...
    @property
    def count(self) -> int: ...


class _StepParts(Protocol):
    """What :meth:`Problem.from_step` reads of a :class:`~qpredund.step.Step` (the step layer
    stands above this module)."""

    @property
    def reference_terms(self) -> tuple[Term, ...]: ...
    @property
    def equality(self) -> tuple[FloatArray, FloatArray]: ...
    @property
    def ee_weight(self) -> float: ...
    @property
    def bounded(self) -> bool: ...
    @property
    def limit_rows(self) -> tuple[FloatArray, FloatArray, _Rows]: ...


@dataclass(frozen=True)
class Term:
    """One term ``k_i |Xd_i - J_i qd|^2`` of cost (3).

    Attributes:
        jacobian: ``J_i``, the linear-velocity Jacobian of control point ``i`` (m_i x dof), m/rad.
        velocity: ``Xd_i``, its reference velocity (m_i,), m/s: a safe direction and a limited speed.
        weight: ``k_i >= 0``, dimensionless (relative to the end-effector weight ``k_n``).
        point: the control point's name (informational in raw mode; the model key in model mode).
    """

    jacobian: FloatArray
    velocity: FloatArray
    weight: float = 1.0
    point: str = ""

    if TYPE_CHECKING:  # what the generated __init__ accepts (__post_init__ converts and checks)
        def __init__(self, jacobian: ArrayLike, velocity: ArrayLike, weight: float = 1.0,
                     point: str = "") -> None: ...

    def __post_init__(self) -> None:
        # The common case, in a few vectorised operations; anything it does not certify goes
        # through the per-field checks, the one source of the error messages.
        try:
            jacobian = np.array(self.jacobian, dtype=np.float64)
            velocity = np.array(self.velocity, dtype=np.float64)
            weight = float(self.weight)
        except (TypeError, ValueError):
            jacobian = None
        if (jacobian is not None and jacobian.ndim == 2 and velocity.ndim == 1
                and 0 < jacobian.shape[0] <= MAX_TASK_ROWS and 0 < jacobian.shape[1] <= MAX_DOF
                and velocity.shape[0] == jacobian.shape[0] and 0.0 <= weight <= MAX_MAGNITUDE
                and _certified(jacobian, velocity)):
            jacobian.setflags(write=False)
            velocity.setflags(write=False)
            # (a frozen dataclass's fields are its __dict__: one update instead of four setattrs)
            self.__dict__.update(jacobian=jacobian, velocity=velocity, weight=weight,
                                 point=str(self.point))
            return
        self._check_fields()

    def _check_fields(self) -> None:
        """Validate field by field; raise :class:`InvalidProblem` naming the first bad one."""
        label = f"term {self.point!r}" if self.point else "term"
        jacobian = as_matrix(self.jacobian, f"{label}.jacobian")
        velocity = as_vector(self.velocity, f"{label}.velocity", size=jacobian.shape[0])
        object.__setattr__(self, "jacobian", jacobian)
        object.__setattr__(self, "velocity", velocity)
        object.__setattr__(self, "weight", as_weight(self.weight, f"{label}.weight"))
        object.__setattr__(self, "point", str(self.point))

    @property
    def dof(self) -> int:
        return int(self.jacobian.shape[1])


def _stacked_terms(jacobian: FloatArray, velocity: FloatArray, rows: list[int],
                   weights: list[float], points: list[str]) -> tuple[Term, ...] | None:
    """The :class:`Term` views of a stacked ``jacobian`` / ``velocity`` when every value is
    certified (:func:`_certified`) and every shape and weight fits; ``None`` otherwise."""
    count = len(rows)
    if (jacobian.ndim != 2 or velocity.ndim != 1 or count > MAX_TERMS
            or len(weights) != count or len(points) != count
            or velocity.shape[0] != jacobian.shape[0] or sum(rows) != jacobian.shape[0]
            or not 0 < jacobian.shape[1] <= MAX_DOF
            or not all(0 < r <= MAX_TASK_ROWS for r in rows)
            or not all(0.0 <= w <= MAX_MAGNITUDE for w in weights)  # False for NaN too
            or not _certified(jacobian, velocity)):
        return None
    jacobian.setflags(write=False)
    velocity.setflags(write=False)
    return _term_views(jacobian, velocity, rows, weights, points)["terms"]


def _term_views(jacobian: FloatArray, velocity: FloatArray, rows: list[int],
                weights: list[float], points: list[str]) -> dict[str, tuple[Term, ...]]:
    """``{"terms": ...}``: the :class:`Term` of every block of ``rows`` rows of the (checked,
    read-only) stacked ``jacobian`` / ``velocity``, as views."""
    terms = []
    start = 0
    new = Term.__new__
    for r, weight, point in zip(rows, weights, points):
        term = new(Term)
        # (a frozen dataclass's fields are its __dict__: one update instead of four setattrs)
        term.__dict__.update(jacobian=jacobian[start:start + r],
                             velocity=velocity[start:start + r], weight=float(weight),
                             point=point)
        terms.append(term)
        start += r
    return {"terms": tuple(terms)}


@dataclass(frozen=True)
class Problem:
    """Minimise cost (3) subject to ``J_n qd = Xd_n``, joint-velocity bounds and extra inequalities.

    Attributes:
        terms: the reference terms of cost (3), ``i = 1 .. n-1`` (may be empty).
        ee_jacobian: ``J_n``, the end-effector Jacobian (m x dof).
        ee_velocity: ``Xd_n``, the desired end-effector velocity (m,), m/s (or rad/s rows of a pose).
        qdot_min, qdot_max: joint-velocity bounds (dof,), rad/s; ``None`` = unbounded. ``-inf`` /
            ``+inf`` entries leave a joint unbounded on that side.
        ee_weight: ``k_n >= 0``, the weight of the term the paper adds in Eq. (12) to make
            ``Sigma1^`` invertible; it never changes the constrained optimum.
        inequality_matrix, inequality_bound: extra rows ``G_in qd <= h_in`` (k x dof), (k,), used by
            the QP only (collision dampers, position and acceleration limits).
        inequality_labels: one name per extra row, reported when the row is active.
        inequality_relaxation: ``r >= 0`` (k,), how far each row may widen per unit of the
            controller's acceleration relaxation ``sigma`` (``G qd - r sigma <= h``;
            ``qddot_max dt`` on acceleration rows, 0 on hard rows); ``None``: every row is hard.
    """

    if TYPE_CHECKING:   # a required field (what mypy's dataclass plugin is told)
        terms: tuple[Term, ...]
    else:               # a descriptor (qpredund.lazy): from_buffer's views are made when read
        terms: tuple[Term, ...] = derived()
    ee_jacobian: FloatArray
    ee_velocity: FloatArray
    qdot_min: FloatArray | None = None
    qdot_max: FloatArray | None = None
    ee_weight: float = 1.0
    inequality_matrix: FloatArray | None = None
    inequality_bound: FloatArray | None = None
    inequality_labels: tuple[str, ...] = field(default=())
    inequality_relaxation: FloatArray | None = None
    #: The reference terms stacked once at construction (rows of every ``J_i``, ``Xd_i`` and the
    #: weight ``k_i`` of each row), so that the formulation is two products per step.
    reference_jacobian: FloatArray = field(init=False, repr=False, compare=False)
    reference_velocity: FloatArray = field(init=False, repr=False, compare=False)
    reference_weight: FloatArray = field(init=False, repr=False, compare=False)

    if TYPE_CHECKING:  # what the generated __init__ accepts (__post_init__ converts and checks)
        def __init__(self, terms: Iterable[Term], ee_jacobian: ArrayLike, ee_velocity: ArrayLike,
                     qdot_min: ArrayLike | None = None, qdot_max: ArrayLike | None = None,
                     ee_weight: float = 1.0, inequality_matrix: ArrayLike | None = None,
                     inequality_bound: ArrayLike | None = None, inequality_labels: Sequence[str] = (),
                     inequality_relaxation: ArrayLike | None = None) -> None: ...

    def __post_init__(self) -> None:
        if not self._certify():
            self._check_fields()

    @classmethod
    def from_stacked(cls, jacobian: ArrayLike, velocity: ArrayLike, rows: Sequence[int],
                     weights: Sequence[float], points: Sequence[str], ee_jacobian: ArrayLike,
                     ee_velocity: ArrayLike, qdot_min: ArrayLike | None = None,
                     qdot_max: ArrayLike | None = None, ee_weight: float = 1.0,
                     inequality_matrix: ArrayLike | None = None,
                     inequality_bound: ArrayLike | None = None,
                     inequality_labels: Sequence[str] = ()) -> Problem:
        """The problem whose terms are consecutive row blocks of one stacked ``jacobian``.

        Term ``i`` is rows ``sum(rows[:i]) .. sum(rows[:i+1])`` of ``jacobian`` (``sum(rows) x
        dof``, m/rad) and ``velocity`` (m/s), with weight ``weights[i]`` and name ``points[i]``;
        the other arguments are those of :class:`Problem`. Equal to ``Problem(terms=(Term(...),
        ...), ...)`` built term by term, and validated the same way, but the stacked values are
        checked in one pass and become ``reference_jacobian`` / ``reference_velocity`` as they
        are (the terms are read-only views of them): the cheap way in for many terms.

        Raises:
            InvalidProblem: as the term-by-term construction does (then it is what runs).
        """
        rows, weights, points = list(rows), list(weights), [str(point) for point in points]
        if inequality_matrix is None and inequality_bound is None and not inequality_labels:
            gathered = _in_one_buffer(jacobian, velocity, rows, weights, points, ee_jacobian,
                                      ee_velocity, qdot_min, qdot_max, ee_weight)
            if gathered is not None:
                return gathered
        stacked_jacobian: FloatArray | None
        stacked_velocity: FloatArray | None
        try:
            stacked_jacobian = np.array(jacobian, dtype=np.float64)
            stacked_velocity = np.array(velocity, dtype=np.float64)
            numbers = [float(weight) for weight in weights]
        except (TypeError, ValueError):
            stacked_jacobian = stacked_velocity = None
        if stacked_jacobian is not None and stacked_velocity is not None:
            terms = _stacked_terms(stacked_jacobian, stacked_velocity, rows, numbers, points)
            if terms is not None:
                row_weights: list[float] = []
                for count, weight in zip(rows, numbers):
                    row_weights += [weight] * count
                problem = cls.__new__(cls)
                given = dict(terms=terms, ee_jacobian=ee_jacobian, ee_velocity=ee_velocity,
                              qdot_min=qdot_min, qdot_max=qdot_max, ee_weight=ee_weight,
                              inequality_matrix=inequality_matrix,
                              inequality_bound=inequality_bound,
                              inequality_labels=inequality_labels)
                for name, value in (*_OTHER_FIELDS, *given.items()):
                    object.__setattr__(problem, name, value)
                if problem._certify((stacked_jacobian, stacked_velocity,
                                     np.array(row_weights, dtype=np.float64))):
                    return problem
        # the long way: term by term, raising what the first invalid field is
        if not len(weights) == len(points) == len(rows):
            raise InvalidProblem(f"rows, weights, points: {len(rows)}, {len(weights)} and "
                                 f"{len(points)} values, expected one per term each")
        if any(not isinstance(r, (int, np.integer)) or r < 1 for r in rows):
            raise InvalidProblem(f"rows: expected positive integers, got {_preview(rows)}")
        total = sum(rows)
        stacked_rows: dict[str, Any] = {"jacobian": jacobian, "velocity": velocity}  # any array-like
        for name, value in stacked_rows.items():
            try:
                length = len(value)
            except TypeError:
                raise InvalidProblem(f"{name}: not a stacked matrix or vector") from None
            if length != total:
                raise InvalidProblem(f"{name}: has {length} rows, expected sum(rows) = {total}")
        starts = np.cumsum([0, *rows]).tolist()
        terms = tuple(Term(jacobian=stacked_rows["jacobian"][a:b], velocity=stacked_rows["velocity"][a:b],
                           weight=w, point=p)
                      for a, b, w, p in zip(starts, starts[1:], weights, points))
        return cls(terms=terms, ee_jacobian=ee_jacobian, ee_velocity=ee_velocity,
                   qdot_min=qdot_min, qdot_max=qdot_max, ee_weight=ee_weight,
                   inequality_matrix=inequality_matrix, inequality_bound=inequality_bound,
                   inequality_labels=inequality_labels)

    @classmethod
    def from_buffer(cls, buffer: FloatArray, dof: int, rows: list[int], weights: list[float],
                    points: list[str], task_rows: int, qdot_min: FloatArray | None = None,
                    qdot_max: FloatArray | None = None, ee_weight: float = 1.0
                    ) -> Problem | None:
        """The problem whose numbers are all in one float64 ``buffer``, checked in one pass; or
        ``None`` when it cannot be certified (then build it another way, which names the field).

        ``buffer`` is ``[J (sum(rows) x dof), Xd (sum(rows)), J_n (task_rows x dof), Xd_n
        (task_rows)]``, row-major, as one 1-D array the caller hands over: it is frozen and the
        problem's arrays (``reference_*``, ``ee_*``, each term's) are views of it, no copies.
        ``qdot_min`` / ``qdot_max``: float64 arrays handed over too (frozen, kept). The result
        equals :meth:`from_stacked` with the same numbers; it has no extra rows.
        """
        count, total = len(rows), sum(rows)
        jacobian_end = total * dof
        velocity_end = jacobian_end + total
        ee_end = velocity_end + task_rows * dof
        if not (0 < dof <= MAX_DOF and 0 < task_rows <= MAX_TASK_ROWS and count <= MAX_TERMS
                and len(weights) == count == len(points)
                and type(buffer) is np.ndarray and buffer.dtype == np.float64
                and buffer.shape == (ee_end + task_rows,)
                and (not rows or (min(rows) > 0 and max(rows) <= MAX_TASK_ROWS))  # ints: no NaN
                and all(0.0 <= w <= MAX_MAGNITUDE for w in weights)  # False for NaN too
                and 0.0 <= ee_weight <= MAX_MAGNITUDE and _certified(buffer)):
            return None
        bounds = [b for b in (qdot_min, qdot_max) if b is not None]
        if bounds:
            if (any(type(b) is not np.ndarray or b.dtype != np.float64 or b.shape != (dof,)
                    for b in bounds) or not _certified(*bounds, limit_squared=_BOUND_SQUARED)):
                return None
            if qdot_min is not None and qdot_max is not None and not all(
                    map(operator.le, qdot_min.tolist(), qdot_max.tolist())):
                return None
            for b in bounds:
                b.setflags(write=False)
        buffer.setflags(write=False)   # views taken after this are read-only too
        jacobian = buffer[:jacobian_end].reshape(total, dof)
        velocity = buffer[jacobian_end:velocity_end]
        row_weights: list[float] = []
        for r, weight in zip(rows, weights):
            row_weights += [float(weight)] * r
        reference_weight = np.array(row_weights, dtype=np.float64)
        reference_weight.setflags(write=False)
        problem = cls.__new__(cls)
        problem.__dict__.update(_OTHER_FIELDS)
        problem.__dict__.update(
            ee_jacobian=buffer[velocity_end:ee_end].reshape(task_rows, dof),
            ee_velocity=buffer[ee_end:], qdot_min=qdot_min, qdot_max=qdot_max,
            ee_weight=float(ee_weight), inequality_matrix=None, inequality_bound=None,
            inequality_labels=(), reference_jacobian=jacobian, reference_velocity=velocity,
            reference_weight=reference_weight,
            # the Term views when first read (the formulation reads the stacked rows)
            _derivation=partial(_term_views, jacobian, velocity, rows, weights, points))
        return problem

    @classmethod
    def from_step(cls, step: _StepParts) -> Problem:
        """The raw-mode problem of a model-path :class:`~qpredund.step.Step`: its terms' rows,
        its task, its velocity box (none when it has none) and its limits' rows; ``formulate``
        gives the same QP for both, bit for bit."""
        lower, upper, rows = step.limit_rows
        A, b = step.equality
        bounded = step.bounded
        return cls(terms=step.reference_terms, ee_jacobian=A, ee_velocity=b,
                   qdot_min=lower if bounded else None, qdot_max=upper if bounded else None,
                   ee_weight=step.ee_weight,
                   inequality_matrix=rows.matrix if rows.count else None,
                   inequality_bound=rows.bound if rows.count else None,
                   inequality_labels=rows.labels if rows.count else (),
                   inequality_relaxation=rows.relaxation if rows.count else None)

    def _certify(self, stacked: tuple[FloatArray, FloatArray, FloatArray] | None = None) -> bool:
        """Accept the common case in a few vectorised passes; False leaves every field as given.

        Bounds: all finite within :data:`MAX_BOUND` (an infinite one goes the long way);
        extra rows: finite within :data:`MAX_MAGNITUDE`, bounds finite within ``MAX_BOUND``.
        ``stacked``: the terms' rows already stacked (:meth:`from_stacked`), certified there.
        """
        for name, default in _OTHER_FIELDS:
            if getattr(self, name) is not default:
                return False
        terms = self.terms
        terms = (terms,) if isinstance(terms, Term) else tuple(terms)
        object.__setattr__(self, "terms", terms)  # an iterator is read once, here
        object.__setattr__(self, "inequality_labels", tuple(self.inequality_labels))
        try:
            ee_jacobian = np.array(self.ee_jacobian, dtype=np.float64)
            ee_velocity = np.array(self.ee_velocity, dtype=np.float64)
            ee_weight = float(self.ee_weight)
        except (TypeError, ValueError):
            return False
        if ee_jacobian.ndim != 2 or ee_velocity.ndim != 1 or len(terms) > MAX_TERMS:
            return False
        rows, dof = ee_jacobian.shape
        if not (0 < rows <= MAX_TASK_ROWS and 0 < dof <= MAX_DOF and ee_velocity.shape[0] == rows
                and 0.0 <= ee_weight <= MAX_MAGNITUDE):
            return False
        for term in terms:
            if type(term) is not Term or term.jacobian.shape[1] != dof:
                return False
        if not _certified(ee_jacobian, ee_velocity):
            return False
        lower = upper = None
        if self.qdot_min is not None or self.qdot_max is not None:
            bounds = [np.array(b, dtype=np.float64) for b in (self.qdot_min, self.qdot_max)
                      if b is not None]
            if any(b.shape != (dof,) for b in bounds):
                return False
            if not _certified(*bounds, limit_squared=_BOUND_SQUARED):
                return False
            lower = bounds[0] if self.qdot_min is not None else None
            upper = bounds[-1] if self.qdot_max is not None else None
            # a few finite values: Python compares them faster than a ufunc and a reduction
            if (lower is not None and upper is not None
                    and not all(map(operator.le, lower.tolist(), upper.tolist()))):
                return False
        matrix = bound = None
        labels: tuple[str, ...] = ()
        if self.inequality_matrix is not None or self.inequality_bound is not None:
            if self.inequality_matrix is None or self.inequality_bound is None:
                return False
            matrix = np.array(self.inequality_matrix, dtype=np.float64)
            bound = np.array(self.inequality_bound, dtype=np.float64)
            labels = tuple(map(str, self.inequality_labels))
            if (matrix.ndim != 2 or not 0 < matrix.shape[0] <= MAX_INEQUALITIES
                    or matrix.shape[1] != dof or bound.shape != matrix.shape[:1]
                    or (labels and len(labels) != matrix.shape[0]) or not _certified(matrix)
                    or not _certified(bound, limit_squared=_BOUND_SQUARED)):
                return False
        elif self.inequality_labels:
            return False
        for array in (ee_jacobian, ee_velocity, lower, upper, matrix, bound):
            if array is not None:
                array.setflags(write=False)
        self.__dict__.update(ee_jacobian=ee_jacobian, ee_velocity=ee_velocity,
                             ee_weight=ee_weight, qdot_min=lower, qdot_max=upper,
                             inequality_matrix=matrix, inequality_bound=bound,
                             inequality_labels=labels)
        if stacked is None:
            self._stack_terms(dof)
        else:
            for array in stacked:
                array.setflags(write=False)
            self.__dict__.update(zip(("reference_jacobian", "reference_velocity",
                                      "reference_weight"), stacked))
        return True

    def _check_fields(self) -> None:
        """Validate field by field; raise :class:`InvalidProblem` naming the first bad one."""
        ee_jacobian = as_matrix(self.ee_jacobian, "ee_jacobian")
        dof = int(ee_jacobian.shape[1])
        object.__setattr__(self, "ee_jacobian", ee_jacobian)
        object.__setattr__(self, "ee_velocity",
                           as_vector(self.ee_velocity, "ee_velocity", size=ee_jacobian.shape[0]))
        terms = tuple(self.terms) if not isinstance(self.terms, Term) else (self.terms,)
        if len(terms) > MAX_TERMS:
            raise InvalidProblem(f"terms: {len(terms)} terms exceed the limit of {MAX_TERMS}")
        for index, term in enumerate(terms):
            if not isinstance(term, Term):
                raise InvalidProblem(f"terms[{index}]: expected a Term, got {type(term).__name__}")
            if term.dof != dof:
                raise InvalidProblem(
                    f"terms[{index}].jacobian: has {term.dof} columns, expected {dof} "
                    f"(the columns of ee_jacobian)")
        object.__setattr__(self, "terms", terms)
        self._stack_terms(dof)
        object.__setattr__(self, "ee_weight", as_weight(self.ee_weight, "ee_weight"))
        self._set_bounds(dof)
        self._set_inequalities(dof)

    def _stack_terms(self, dof: int) -> None:
        terms = self.terms
        if not terms:
            jacobian, velocity, weight = np.zeros((0, dof)), np.zeros(0), np.zeros(0)
        elif len(terms) == 1:
            term = terms[0]
            jacobian, velocity = term.jacobian, term.velocity
            weight = np.full(jacobian.shape[0], term.weight)
        else:
            jacobian = np.concatenate([t.jacobian for t in terms])
            velocity = np.concatenate([t.velocity for t in terms])
            weights: list[float] = []
            for t in terms:  # a list, then one array: cheaper than np.repeat for a few terms
                weights += [t.weight] * t.jacobian.shape[0]
            weight = np.array(weights)
        object.__setattr__(self, "reference_jacobian", _frozen(jacobian))
        object.__setattr__(self, "reference_velocity", _frozen(velocity))
        object.__setattr__(self, "reference_weight", _frozen(weight))

    def _set_bounds(self, dof: int) -> None:
        lower = None if self.qdot_min is None else as_vector(
            self.qdot_min, "qdot_min", size=dof, allow="finite or -inf")
        upper = None if self.qdot_max is None else as_vector(
            self.qdot_max, "qdot_max", size=dof, allow="finite or +inf")
        if lower is not None and upper is not None:
            crossed = np.flatnonzero(lower > upper)
            if crossed.size:
                j = int(crossed[0])
                raise InvalidProblem(
                    f"qdot_min[{j}] = {float(lower[j])!r} > qdot_max[{j}] = {float(upper[j])!r}")
        object.__setattr__(self, "qdot_min", lower)
        object.__setattr__(self, "qdot_max", upper)

    def _set_inequalities(self, dof: int) -> None:
        if self.inequality_matrix is None and self.inequality_bound is None:
            if self.inequality_labels:
                raise InvalidProblem("inequality_labels: given without inequality_matrix")
            return
        if self.inequality_matrix is None or self.inequality_bound is None:
            raise InvalidProblem("inequality_matrix and inequality_bound: give both or neither")
        matrix = as_matrix(self.inequality_matrix, "inequality_matrix", cols=dof,
                           max_rows=MAX_INEQUALITIES)
        bound = as_vector(self.inequality_bound, "inequality_bound", size=matrix.shape[0],
                          allow="finite or +inf")
        labels = tuple(str(label) for label in self.inequality_labels)
        if labels and len(labels) != matrix.shape[0]:
            raise InvalidProblem(
                f"inequality_labels: has {len(labels)} names, expected {matrix.shape[0]}")
        object.__setattr__(self, "inequality_matrix", matrix)
        object.__setattr__(self, "inequality_bound", bound)
        object.__setattr__(self, "inequality_labels", labels)
        if self.inequality_relaxation is not None:
            relaxation = as_vector(self.inequality_relaxation, "inequality_relaxation",
                                   size=matrix.shape[0])
            if (relaxation < 0.0).any():
                j = int(np.flatnonzero(relaxation < 0.0)[0])
                raise InvalidProblem(
                    f"inequality_relaxation[{j}]: must be >= 0, got {float(relaxation[j])!r}")
            object.__setattr__(self, "inequality_relaxation", relaxation)

    def __getstate__(self) -> dict[str, Any]:
        """Every field (``terms`` computed): pickle and copy keep values."""
        return materialised(self)

    @property
    def dof(self) -> int:
        """Number of joints (columns of every Jacobian)."""
        return int(self.ee_jacobian.shape[1])

    @property
    def task_size(self) -> int:
        """Rows of the end-effector equality."""
        return int(self.ee_jacobian.shape[0])

    @property
    def has_bounds(self) -> bool:
        return self.qdot_min is not None or self.qdot_max is not None

    @property
    def inequality_count(self) -> int:
        return 0 if self.inequality_matrix is None else int(self.inequality_matrix.shape[0])

    def lower_bounds(self) -> FloatArray:
        """``qdot_min`` with ``-inf`` where there is none."""
        return np.full(self.dof, -np.inf) if self.qdot_min is None else self.qdot_min

    def upper_bounds(self) -> FloatArray:
        """``qdot_max`` with ``+inf`` where there is none."""
        return np.full(self.dof, np.inf) if self.qdot_max is None else self.qdot_max

    def reference_cost(self, qdot: ArrayLike) -> float:
        """Value of cost (3) at ``qdot``: ``sum_i k_i |Xd_i - J_i qd|^2`` over the reference terms."""
        residual = self.reference_velocity - self.reference_jacobian @ np.asarray(qdot, dtype=np.float64)
        return float(self.reference_weight @ (residual * residual))


def _in_one_buffer(jacobian: ArrayLike, velocity: ArrayLike, rows: list[int],
                   weights: list[float], points: list[str], ee_jacobian: ArrayLike,
                   ee_velocity: ArrayLike, qdot_min: ArrayLike | None,
                   qdot_max: ArrayLike | None, ee_weight: float) -> Problem | None:
    """:meth:`Problem.from_stacked` without extra rows: the four arrays copied into one buffer
    (:meth:`Problem.from_buffer`), or ``None`` for anything it cannot certify."""
    try:
        stacked, speeds, task, task_speed = (np.asarray(a, dtype=np.float64) for a in
                                             (jacobian, velocity, ee_jacobian, ee_velocity))
        lower = None if qdot_min is None else np.array(qdot_min, dtype=np.float64)
        upper = None if qdot_max is None else np.array(qdot_max, dtype=np.float64)
        counts = [operator.index(r) for r in rows]
        numbers = [float(w) for w in weights]
        ee_weight = float(ee_weight)
    except (TypeError, ValueError):
        return None
    if not (stacked.ndim == 2 and speeds.ndim == 1 and task.ndim == 2 and task_speed.ndim == 1
            and stacked.shape[1] == task.shape[1] and speeds.shape[0] == stacked.shape[0]
            and task_speed.shape[0] == task.shape[0] and sum(counts) == stacked.shape[0]):
        return None
    buffer = np.concatenate((stacked.ravel(), speeds, task.ravel(), task_speed))
    return Problem.from_buffer(buffer, task.shape[1], counts, numbers, points, task.shape[0],
                               lower, upper, ee_weight)


#: The fields :meth:`Problem._certify` checks; a constructor field added later and not listed
#: here sends a problem that sets it the field-by-field way, so no check is ever skipped.
_CERTIFIED_FIELDS = frozenset({"terms", "ee_jacobian", "ee_velocity", "qdot_min", "qdot_max",
                               "ee_weight", "inequality_matrix", "inequality_bound",
                               "inequality_labels"})
#: ``(name, default)`` of the other constructor fields.
_OTHER_FIELDS: tuple[tuple[str, object], ...] = tuple(
    (f.name, f.default) for f in fields(Problem)
    if f.init and f.name not in _CERTIFIED_FIELDS and f.default is not MISSING)
