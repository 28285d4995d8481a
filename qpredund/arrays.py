"""Validated float arrays: the shapes, sizes and magnitudes every value of qpredund is held to.

The edge of every path (a :class:`~qpredund.Problem`, a robot's ``q``, a wire request, a scenario)
turns user values into read-only float64 arrays here, once, and raises
:class:`~qpredund.errors.InvalidProblem` naming the field and the value when one is malformed:
wrong shape, non-finite, or beyond the magnitude limits below (a larger value is a unit error).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidProblem

#: Largest number of joints accepted; a bigger problem is a request error, not a slow solve.
MAX_DOF = 512
#: Largest number of rows of any one Jacobian (a 6-D pose task is the usual maximum).
MAX_TASK_ROWS = 64
#: Largest number of reference terms in one problem.
MAX_TERMS = 256
#: Largest number of extra inequality rows.
MAX_INEQUALITIES = 4096
#: Largest magnitude of a Jacobian entry (m/rad), a velocity (m/s) or a weight: a larger one is a
#: unit error, and would push cost (3)'s matrices past what the solvers accept (OSQP: 1e30).
MAX_MAGNITUDE = 1e6
#: Largest magnitude of a finite bound (rad/s, or m/s for an extra row); use inf for "no bound".
MAX_BOUND = 1e9

FloatArray = NDArray[np.float64]


def _frozen(array: FloatArray) -> FloatArray:
    array.setflags(write=False)
    return array


#: ``MAX_MAGNITUDE ** 2`` and ``MAX_BOUND ** 2``: the bounds of the one-pass test of :func:`_certified`.
_MAGNITUDE_SQUARED = MAX_MAGNITUDE * MAX_MAGNITUDE
_BOUND_SQUARED = MAX_BOUND * MAX_BOUND


#: Largest array :func:`_certified` sums with one dot product: OpenBLAS runs a longer ``ddot`` on
#: several threads (n > 10000), whose wake-up and spinning cost more than the sum on a loaded
#: machine; a larger array is checked with one ``max`` and one ``min`` instead.
_DOT_MAX_SIZE = 8192


def _certified(*arrays: FloatArray, limit_squared: float = _MAGNITUDE_SQUARED) -> bool:
    """True when every value of the float64 ``arrays`` is finite and below :data:`MAX_MAGNITUDE`.

    One vectorised pass per small array (a BLAS dot product, no temporaries): ``sum x_i^2 < L^2``
    implies ``x_i^2 < L^2`` for every ``i`` (a floating-point sum of non-negative terms never falls below
    one of them: rounding is monotone), and a NaN or an infinity makes the sum NaN or infinite.
    False does not mean invalid (many values just below ``L`` can sum past ``L^2``): the caller
    then runs the per-field checks, which name the field and the value or accept the input. A
    value beyond ``1e154`` overflows the sum (numpy's RuntimeWarning, once per process), and is
    rejected by those checks. C-contiguous inputs are read in place.
    """
    total = 0.0
    try:
        for array in arrays:
            flat = array.ravel()
            if flat.size > _DOT_MAX_SIZE:  # max/min propagate NaN: False for NaN and inf too
                limit = limit_squared ** 0.5
                if not (flat.max() < limit and flat.min() > -limit):
                    return False
                continue
            total += float(np.dot(flat, flat))
    except RuntimeWarning:  # an overflow (|x| > 1e154) where warnings are errors: not certified
        return False
    return total < limit_squared


def _preview(values: ArrayLike, limit: int = 6) -> str:
    flat = np.asarray(values, dtype=object).ravel()
    shown = ", ".join(repr(v) for v in flat[:limit])
    return f"[{shown}{', ...' if flat.size > limit else ''}]"


def as_matrix(value: ArrayLike, field_name: str, *, cols: int | None = None,
              max_rows: int = MAX_TASK_ROWS) -> FloatArray:
    """Return ``value`` as a finite 2-D float64 array, or raise :class:`InvalidProblem`."""
    try:
        matrix = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidProblem(f"{field_name}: not a numeric matrix ({exc})") from None
    if matrix.ndim != 2:
        raise InvalidProblem(f"{field_name}: expected a 2-D matrix, got shape {matrix.shape}")
    rows, n_cols = matrix.shape
    if rows < 1:
        raise InvalidProblem(f"{field_name}: has no rows, shape {matrix.shape}")
    if rows > max_rows:
        raise InvalidProblem(f"{field_name}: {rows} rows exceed the limit of {max_rows}")
    if n_cols < 1:
        raise InvalidProblem(f"{field_name}: has no columns (at least one DoF), shape {matrix.shape}")
    if n_cols > MAX_DOF:
        raise InvalidProblem(f"{field_name}: {n_cols} columns exceed the limit of {MAX_DOF} DoF")
    if cols is not None and n_cols != cols:
        raise InvalidProblem(f"{field_name}: has {n_cols} columns, expected {cols} (the DoF)")
    if _certified(matrix):  # the common case in one pass; the checks below name what is wrong
        return _frozen(matrix)
    if not np.isfinite(matrix).all():
        r, c = np.argwhere(~np.isfinite(matrix))[0]
        raise InvalidProblem(f"{field_name}: non-finite value {float(matrix[r, c])!r} at ({r}, {c})")
    if np.abs(matrix).max() > MAX_MAGNITUDE:
        r, c = np.argwhere(np.abs(matrix) > MAX_MAGNITUDE)[0]
        raise InvalidProblem(f"{field_name}: value {float(matrix[r, c])!r} at ({r}, {c}) exceeds "
                             f"the magnitude limit {MAX_MAGNITUDE:g}")
    return _frozen(matrix)


_ALLOWED = ("finite", "finite or -inf", "finite or +inf")


def as_vector(value: ArrayLike, field_name: str, *, size: int | None = None,
              allow: str = "finite") -> FloatArray:
    """Return ``value`` as a 1-D float64 array of length ``size``, or raise :class:`InvalidProblem`.

    ``allow`` is ``"finite"``, ``"finite or -inf"`` (lower bounds) or ``"finite or +inf"`` (upper
    bounds): an infinite bound means that joint is unbounded on that side.
    """
    try:
        vector = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidProblem(f"{field_name}: not a numeric vector ({exc})") from None
    if vector.ndim != 1:
        raise InvalidProblem(f"{field_name}: expected a 1-D vector, got shape {vector.shape}")
    if size is not None and vector.size != size:
        raise InvalidProblem(f"{field_name}: has {vector.size} values, expected {size}")
    if allow in _ALLOWED and _certified(  # finite and small: valid whatever ``allow`` says
            vector, limit_squared=_MAGNITUDE_SQUARED if allow == "finite" else _BOUND_SQUARED):
        return _frozen(vector)
    if allow == "finite":
        bad = ~np.isfinite(vector)
        limit = MAX_MAGNITUDE
    elif allow == "finite or -inf":
        bad = np.isnan(vector) | (vector == np.inf)
        limit = MAX_BOUND
    elif allow == "finite or +inf":
        bad = np.isnan(vector) | (vector == -np.inf)
        limit = MAX_BOUND
    else:  # pragma: no cover - programming error
        raise ValueError(f"allow: unknown value {allow!r}")
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise InvalidProblem(f"{field_name}[{index}]: invalid value {float(vector[index])!r} "
                             f"({allow} required)")
    huge = np.isfinite(vector) & (np.abs(vector) > limit)
    if huge.any():
        index = int(np.flatnonzero(huge)[0])
        raise InvalidProblem(f"{field_name}[{index}]: value {float(vector[index])!r} exceeds the "
                             f"magnitude limit {limit:g}"
                             + (" (use inf for no bound)" if limit == MAX_BOUND else ""))
    return _frozen(vector)


def as_weight(value: float, field_name: str) -> float:
    """Return ``value`` as a finite float >= 0, or raise :class:`InvalidProblem`."""
    try:
        weight = float(value)
    except (TypeError, ValueError):
        raise InvalidProblem(f"{field_name}: not a number: {value!r}") from None
    if not np.isfinite(weight) or weight < 0.0:
        raise InvalidProblem(f"{field_name}: must be finite and >= 0, got {weight!r}")
    if weight > MAX_MAGNITUDE:
        raise InvalidProblem(f"{field_name}: {weight!r} exceeds the magnitude limit {MAX_MAGNITUDE:g}")
    return weight
