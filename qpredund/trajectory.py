"""End-effector paths: waypoints joined by straight segments, each run with a quintic time law.

Segment ``j`` goes from waypoint ``w_j`` at time ``t_j`` to ``w_{j+1}`` at ``t_{j+1}``, rest to rest::

    x_d(t)  = w_j + sigma(s) (w_{j+1} - w_j),        s = (t - t_j) / T_j,  T_j = t_{j+1} - t_j
    sigma(s) = 10 s^3 - 15 s^4 + 6 s^5                 (quintic: sigma' = sigma'' = 0 at s = 0, 1)

so the desired velocity and acceleration are zero at every waypoint (the paper's "zero initial and
final velocities"), and continuous everywhere. Before ``t_0`` the path holds ``w_0``, after the last
time it holds the last waypoint. Positions in m, times in s.

Waypoint times default to segment durations proportional to segment length over ``[0, duration]``
(zero-length segments, i.e. a pause at a waypoint, then get no time: give ``times`` for pauses).
Invalid input raises :class:`~qpredund.errors.InvalidScenario` naming ``path.waypoints`` or
``path.times``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .arrays import FloatArray
from .errors import InvalidScenario

#: The time laws offered (only the quintic one: zero velocity and acceleration at the waypoints).
TIME_LAWS = ("quintic",)


def quintic(s: float) -> tuple[float, float, float]:
    """``(sigma, dsigma/ds, d2sigma/ds2)`` of the quintic rest-to-rest law, ``s`` clipped to [0, 1]."""
    s = min(1.0, max(0.0, float(s)))
    s2 = s * s
    return (s2 * s * (10.0 - 15.0 * s + 6.0 * s2),
            30.0 * s2 * (1.0 - s) ** 2,
            60.0 * s * (1.0 - s) * (1.0 - 2.0 * s))


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A piecewise-straight path through ``waypoints`` (K, m) reached at ``times`` (K,), s."""

    waypoints: FloatArray
    times: FloatArray

    def __post_init__(self) -> None:
        try:
            points = np.array(self.waypoints, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidScenario(f"path.waypoints: not a numeric list of points ({exc})") from None
        if points.ndim != 2 or points.shape[0] < 1 or points.shape[1] < 1:
            raise InvalidScenario(
                f"path.waypoints: expected a non-empty list of points, got shape {points.shape}")
        if not np.isfinite(points).all():
            raise InvalidScenario("path.waypoints: non-finite coordinate")
        try:
            times = np.array(self.times, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise InvalidScenario(f"path.times: not a numeric list ({exc})") from None
        if times.size != points.shape[0]:
            raise InvalidScenario(
                f"path.times: has {times.size} values, expected {points.shape[0]} (one per waypoint)")
        if not np.isfinite(times).all():
            raise InvalidScenario("path.times: non-finite time")
        if times[0] < 0.0:
            raise InvalidScenario(f"path.times[0]: must be >= 0 s, got {times[0]!r}")
        steps = np.diff(times)
        bad = np.flatnonzero(steps <= 0.0)
        if bad.size:
            j = int(bad[0]) + 1
            raise InvalidScenario(
                f"path.times[{j}]: {times[j]!r} s is not after path.times[{j - 1}] = {times[j - 1]!r} s")
        points.setflags(write=False)
        times.setflags(write=False)
        object.__setattr__(self, "waypoints", points)
        object.__setattr__(self, "times", times)

    @classmethod
    def through(cls, waypoints: ArrayLike, times: ArrayLike | None = None, *,
                duration: float | None = None) -> Trajectory:
        """The path through ``waypoints``; ``times`` default to lengths spread over ``duration``."""
        if times is not None:
            return cls(np.asarray(waypoints, dtype=np.float64), np.asarray(times, dtype=np.float64))
        try:
            points = np.array(waypoints, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidScenario(f"path.waypoints: not a numeric list of points ({exc})") from None
        if points.ndim != 2 or points.shape[0] < 1:
            raise InvalidScenario(
                f"path.waypoints: expected a non-empty list of points, got shape {points.shape}")
        if points.shape[0] == 1:
            return cls(points, np.zeros(1))
        if duration is None or not np.isfinite(duration) or duration <= 0.0:
            raise InvalidScenario(f"path.times: not given, and duration {duration!r} s cannot spread them")
        lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
        total = float(lengths.sum())
        if not total > 0.0:
            raise InvalidScenario("path.waypoints: all waypoints coincide (give path.times for a pause)")
        if np.any(lengths == 0.0):
            raise InvalidScenario(
                "path.waypoints: repeated waypoint without path.times (give times for a pause)")
        return cls(points, np.concatenate([[0.0], np.cumsum(lengths) / total * duration]))

    @property
    def dim(self) -> int:
        """Coordinates per point."""
        return int(self.waypoints.shape[1])

    @property
    def end_time(self) -> float:
        """Time of the last waypoint, s."""
        return float(self.times[-1])

    def __call__(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(x_d, xdot_d, xddot_d)`` at time ``t`` (s): m, m/s, m/s^2."""
        points, times = self.waypoints, self.times
        zero = np.zeros(self.dim)
        if points.shape[0] == 1 or t <= times[0]:
            return points[0].copy(), zero, zero.copy()
        if t >= times[-1]:
            return points[-1].copy(), zero, zero.copy()
        j = int(np.searchsorted(times, t, side="right")) - 1
        span = float(times[j + 1] - times[j])
        delta = points[j + 1] - points[j]
        sigma, dsigma, ddsigma = quintic((t - times[j]) / span)
        return points[j] + sigma * delta, (dsigma / span) * delta, (ddsigma / span ** 2) * delta

    def position(self, t: float) -> FloatArray:
        """``x_d(t)``, m."""
        return self(t)[0]

    def velocity(self, t: float) -> FloatArray:
        """``xdot_d(t)``, m/s."""
        return self(t)[1]

    def distance(self, point: ArrayLike) -> float:
        """Distance (m) from ``point`` to the path's geometry: the nearest point of the polyline
        through the waypoints, whatever the time (a lagging arm on the path is at distance 0)."""
        x = np.asarray(point, dtype=np.float64).reshape(-1)
        if x.shape != (self.dim,):
            raise ValueError(f"point: expected {self.dim} coordinates, got shape {x.shape}")
        points = self.waypoints
        if points.shape[0] == 1:
            return float(np.linalg.norm(x - points[0]))
        a, b = points[:-1], points[1:]
        ab = b - a
        lengths = np.einsum("ij,ij->i", ab, ab)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(lengths > 0.0, np.einsum("ij,ij->i", x - a, ab) / lengths, 0.0)
        nearest = a + np.clip(s, 0.0, 1.0)[:, None] * ab
        return float(np.min(np.linalg.norm(nearest - x, axis=1)))

    def sample(self, count: int = 200) -> FloatArray:
        """``count`` points of the path at evenly spaced times (for plotting), (count, dim)."""
        if self.waypoints.shape[0] == 1:
            return np.repeat(self.waypoints, count, axis=0)
        return np.array([self.position(t) for t in np.linspace(self.times[0], self.times[-1], count)])
