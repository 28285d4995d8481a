#!/usr/bin/env python3
"""The design computations behind ``qpredund/scenarios/paper_contrast.toml`` (issue 13), re-runnable.

    PYTHONPATH=. python tools/design_paper_contrast.py        # about 2 minutes on 2 cores

Everything here uses the paper's arm, theta0, end-effector path, weights and gains (those of
``paper.toml``) and only two controller runs: the reference-free particular solutions of Figs. 3
and 5 (``closed-form-particular`` ``J+ Xd_n`` and ``moore-penrose-particular`` ``J* Xd_n``). Neither
uses the reference velocities or the obstacle, so the method under test (Eq. (21)) plays no part in
the placement. The rest is kinematics of the planar 3-link arm:

1. ``particular_runs``: the two runs, without obstacles.
2. ``place_branch``: a grid of candidate centres (2.5 cm) for a rigid circular branch of radius
   0.1 m (the size of ``paper``'s), kept when
   R1. both runs' links pass over the centre (closest approach <= 1 mm over the states every
       20 ms, every other control step, as the design scan sampled them: the branch is crossed,
       not grazed),
   R2. the start arm and the end-effector path stay clear of it,
   R3. a collision-free motion exists: along the path (101 samples), a chain of clear self-motion
       postures from theta0 whose link-1 angle moves at most 1 rad/s (``passage``),
   then ranked by R4: the widest such passage (the largest clearance margin it keeps), ties
   (within 1 cm) broken by the distance from the start arm and from the path.
3. ``safe_direction``: the reference direction as the paper says, the safe direction away from
   the obstacle for the links that pass it. The runs hit the branch with link 3 (elbow to gripper),
   whose moving end is the end of link 2; in the widest passage that link runs over the branch,
   and the direction is the unit vector from the branch centre to the nearest point of link 3 in
   the passage's middle posture, averaged over the particular runs' contact interval.
4. ``attractor_clearance``: with a constant reference ``Xd_i = m u`` on the ends of links 1 and 2,
   Eq. (21)'s null-space term is a weighted gradient ascent of ``Phi(q) = u . (p_1 + p_2)``; the
   clearance of ``Phi``'s maximiser on the self-motion manifold along the path says where a
   reference strong enough to reach its attractor would take the arm (no Eq. (21) run involved).

The self-motion manifold of the planar 3-link arm (unit links) with the end-effector at ``e`` is
parameterised by link 1's angle ``q1`` (``p_1 = (cos q1, sin q1)``) and the elbow branch: the end
of link 2 lies at ``p_1 + (e - p_1)/2 +- h n`` with ``h = sqrt(1 - |e - p_1|^2 / 4)`` and ``n`` the
unit normal of the chord ``p_1 -> e`` (branch 0: ``+``, left of the chord). The two branches meet
where ``h = 0`` (links 2 and 3 aligned, as at theta0).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from qpredund.result import Method
from qpredund.scenario import Scenario, load_scenario
from qpredund.simulation import simulate

#: The reference-free runs of Figs. 3 and 5 the branch is placed by.
PARTICULAR_METHODS = (Method.CLOSED_FORM_PARTICULAR, Method.MOORE_PENROSE_PARTICULAR)
#: Branch radius, m (the size of paper.toml's branch, fixed first).
RADIUS = 0.1
#: Self-motion samples: link-1 angle bins over a turn, and path samples.
ANGLE_BINS = 720
PATH_SAMPLES = 101
#: Link-1 speed bound of the passage search, rad/s (the arm's velocity limit).
PASSAGE_SPEED = 1.0
#: |e - p_1| within this of 2 (h < 0.05 m) lets a passage switch elbow branch.
JUNCTION_H = 0.05
#: R1: a run crosses a centre when a link passes within this of it, m ...
CROSSED = 1e-3
#: ... at every SWEEP_STRIDE-th state (20 ms; the design scan's sampling, kept so that this
#: script reproduces the file's centre: on every state the scan picks (0.275, 1.625), one cell off).
SWEEP_STRIDE = 2


def particular_runs(scenario: Scenario) -> dict[Method, np.ndarray]:
    """``q`` (N+1, 3) of the Figs. 3 and 5 runs on ``scenario`` with its obstacles removed."""
    free = dataclasses.replace(scenario, obstacles=())
    return {method: simulate(free, method, progress=False).q for method in PARTICULAR_METHODS}


def _segments(scenario: Scenario, qs: np.ndarray) -> np.ndarray:
    """(states * links, 2, 2): every link segment of every state."""
    return np.array([[a, b] for q in qs for _, a, b in scenario.robot.segments(q)])


def _point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (..., ) from ``points`` (..., 2) to segments ``a -> b`` (broadcast), m."""
    ab = b - a
    t = np.clip(np.sum((points - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-15),
                0.0, 1.0)
    return np.linalg.norm(points - a - t[..., None] * ab, axis=-1)


def sweep_distance(scenario: Scenario, qs: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Per centre (G, 2), the closest approach of any link over the run ``qs``, m."""
    segments = _segments(scenario, qs)
    out = np.empty(len(centres))
    for start in range(0, len(centres), 64):
        chunk = centres[start:start + 64, None, :]
        out[start:start + 64] = _point_segment_distance(
            chunk, segments[None, :, 0], segments[None, :, 1]).min(axis=1)
    return out


@dataclass(frozen=True)
class SelfMotion:
    """The self-motion manifold sampled along the path: ``p1`` (B, 2), ``p2`` (S, B, 2 branches, 2)."""

    times: np.ndarray          # (S,) s
    ee: np.ndarray             # (S, 2) m
    angles: np.ndarray         # (B,) rad, link 1
    p1: np.ndarray             # (B, 2)
    p2: np.ndarray             # (S, B, 2, 2)
    valid: np.ndarray          # (S, B) the end-effector is reachable from p1
    junction: np.ndarray       # (S, B) the branches meet (h < JUNCTION_H)

    @classmethod
    def along(cls, scenario: Scenario, samples: int = PATH_SAMPLES,
              bins: int = ANGLE_BINS) -> "SelfMotion":
        times = np.linspace(0.0, scenario.path.end_time, samples)
        ee = np.array([scenario.path.position(t) for t in times])
        angles = np.arange(bins) * (2.0 * math.pi / bins)
        p1 = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        chord = ee[:, None, :] - p1[None]
        length = np.linalg.norm(chord, axis=2)
        h = np.sqrt(np.clip(1.0 - (length / 2.0) ** 2, 0.0, None))
        normal = np.stack([-chord[..., 1], chord[..., 0]], axis=-1) / np.maximum(length, 1e-12)[..., None]
        middle = p1[None] + chord / 2.0
        p2 = np.stack([middle + h[..., None] * normal, middle - h[..., None] * normal], axis=2)
        return cls(times, ee, angles, p1, p2, length <= 2.0 + 1e-12, h < JUNCTION_H)

    def clearance(self, centre: np.ndarray, radius: float = RADIUS) -> np.ndarray:
        """(S, B, 2) clearance of the arm from a circle, m; ``-inf`` where the posture does not exist."""
        link1 = _point_segment_distance(centre, np.zeros(2), self.p1)                   # (B,)
        a = np.broadcast_to(self.p1[None, :, None, :], self.p2.shape)
        e = np.broadcast_to(self.ee[:, None, None, :], self.p2.shape)
        link2 = _point_segment_distance(centre, a, self.p2)
        link3 = _point_segment_distance(centre, self.p2, e)
        value = np.minimum(np.minimum(link2, link3), link1[None, :, None]) - radius
        return np.where(self.valid[..., None], value, -np.inf)

    def passage(self, scenario: Scenario, centre: np.ndarray, margin: float = 0.0, *,
                clearance: np.ndarray | None = None) -> list[np.ndarray] | None:
        """Postures reachable from theta0 with clearance > ``margin`` at every path sample (one
        (B, 2) bool array per sample), link 1 moving at most PASSAGE_SPEED; ``None``: none.
        ``clearance``: :meth:`clearance` of ``centre``, when already computed."""
        clear = (self.clearance(centre) if clearance is None else clearance) > margin
        bins = len(self.angles)
        reach = np.zeros((bins, 2), dtype=bool)
        reach[int(round(scenario.q0[0] / (2.0 * math.pi) * bins)) % bins, :] = True
        reach &= clear[0]
        step = (self.times[1] - self.times[0]) * PASSAGE_SPEED
        width = int(math.ceil(step / (2.0 * math.pi / bins)))
        history = [reach]
        for i in range(1, len(self.times)):
            grown = reach.copy()
            for k in range(1, width + 1):
                grown |= np.roll(reach, k, axis=0) | np.roll(reach, -k, axis=0)
            grown |= (grown & self.junction[i][:, None])[:, ::-1]
            reach = grown & clear[i]
            if not reach.any():
                return None
            history.append(reach)
        return history

    def widest_margin(self, scenario: Scenario, centre: np.ndarray, *, iterations: int = 8) -> float:
        """Largest margin (m, bisection to 2 mm) with a :meth:`passage`; -1 when none exists."""
        clearance = self.clearance(centre)
        if self.passage(scenario, centre, clearance=clearance) is None:
            return -1.0
        low, high = 0.0, 0.5
        for _ in range(iterations):
            middle = 0.5 * (low + high)
            if self.passage(scenario, centre, middle, clearance=clearance):
                low = middle
            else:
                high = middle
        return low


def start_and_path_clearance(scenario: Scenario, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G,) clearances (m) of the start arm and of the end-effector path from circles at ``centres``."""
    start = sweep_distance(scenario, np.asarray(scenario.q0)[None], centres) - RADIUS
    path = scenario.path.sample(401)
    path_distance = np.linalg.norm(centres[:, None, :] - path[None], axis=2).min(axis=1) - RADIUS
    return start, path_distance


def place_branch(scenario: Scenario, runs: dict[Method, np.ndarray], motion: SelfMotion,
                 *, spacing: float = 0.025, verbose: bool = True) -> tuple[np.ndarray, float]:
    """R1-R4 of the module docstring: the chosen centre and its passage margin (m)."""
    xs = np.arange(-1.2, 1.2 + 1e-9, spacing)
    ys = np.arange(-0.2, 2.2 + 1e-9, spacing)
    centres = np.array([(x, y) for x in xs for y in ys])
    crossed = np.all([sweep_distance(scenario, qs[::SWEEP_STRIDE], centres) <= CROSSED
                      for qs in runs.values()], axis=0)
    start, path = start_and_path_clearance(scenario, centres)
    candidates = np.flatnonzero(crossed & (start > 0.0) & (path > 0.0))
    if verbose:
        print(f"R1+R2: {candidates.size} of {len(centres)} grid centres; R3, R4 ...", flush=True)
    margins = np.array([motion.widest_margin(scenario, centres[i]) for i in candidates])
    feasible = margins >= 0.0
    if verbose:
        print(f"R3: {int(feasible.sum())} with a collision-free passage")
    best = float(margins.max())
    near_best = np.flatnonzero(margins >= best - 0.01)
    ranked = sorted(near_best, key=lambda j: -min(start[candidates[j]], path[candidates[j]]))
    if verbose:
        order = np.argsort(-margins)[:8]
        for j in order:
            i = candidates[j]
            print(f"  centre ({centres[i][0]:+.3f}, {centres[i][1]:.3f}): passage margin "
                  f"{margins[j]:.3f} m, start {start[i]:.3f} m, path {path[i]:.3f} m")
    chosen = candidates[ranked[0]]
    return centres[chosen], float(margins[ranked[0]])


def safe_direction(scenario: Scenario, motion: SelfMotion, centre: np.ndarray, margin: float,
                   contact_times: tuple[float, float]) -> np.ndarray:
    """Step 3 of the module docstring: the mean direction from the branch to link 3 in the passage."""
    history = motion.passage(scenario, centre, margin)
    assert history is not None
    directions = []
    for i in np.flatnonzero((motion.times >= contact_times[0]) & (motion.times <= contact_times[1])):
        cells = np.argwhere(history[i])
        angle_bin, branch = cells[len(cells) // 2]
        p2 = motion.p2[i, angle_bin, branch]
        e = motion.ee[i]
        t = np.clip(np.dot(centre - p2, e - p2) / np.dot(e - p2, e - p2), 0.0, 1.0)
        nearest = p2 + t * (e - p2)
        directions.append((nearest - centre) / np.linalg.norm(nearest - centre))
    mean = np.mean(directions, axis=0)
    return mean / np.linalg.norm(mean)


def attractor_clearance(motion: SelfMotion, centre: np.ndarray, direction: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Per path sample: the clearance (m) of the maximiser of ``u . (p1 + p2)`` and its link-1 angle."""
    clearance = motion.clearance(centre)
    phi = (motion.p1 @ direction)[None, :, None] + motion.p2 @ direction
    phi = np.where(motion.valid[..., None], phi, -np.inf)
    flat = phi.reshape(len(motion.times), -1).argmax(axis=1)
    angle_bins, branches = np.unravel_index(flat, phi.shape[1:])
    values = clearance[np.arange(len(motion.times)), angle_bins, branches]
    return values, motion.angles[angle_bins]


def needed_speed(scenario: Scenario, motion: SelfMotion, centre: np.ndarray, qs: np.ndarray,
                 first_contact: float, margin: float = 0.1) -> tuple[float, float]:
    """Step 5: how far (m) the end of link 2 of run ``qs`` is, at its first contact, from the nearest
    passage posture with clearance > ``margin``, and that distance over the time to contact (m/s):
    the average speed a reference must give that point to divert the run in time."""
    history = motion.passage(scenario, centre, margin)
    assert history is not None
    i = int(np.argmin(np.abs(motion.times - first_contact)))
    k = int(round(first_contact / scenario.dt))
    p2_run = scenario.robot.segments(qs[k])[1][2]
    cells = np.argwhere(history[i])
    p2 = motion.p2[i, cells[:, 0], cells[:, 1]]
    gap = float(np.min(np.linalg.norm(p2 - p2_run, axis=1)))
    return gap, gap / first_contact


def contact_interval(scenario: Scenario, qs: np.ndarray, centre: np.ndarray) -> tuple[float, float, set[str]]:
    """First and last time (s) a link of run ``qs`` is within RADIUS of ``centre``, and which links."""
    times, links = [], set()
    for k, q in enumerate(qs):
        for name, a, b in scenario.robot.segments(q):
            if _point_segment_distance(centre, a, b) <= RADIUS:
                times.append(k * scenario.dt)
                links.add(name)
    return (min(times), max(times), links) if times else (math.nan, math.nan, links)


def main() -> None:
    paper = load_scenario("paper")
    runs = particular_runs(paper)
    motion = SelfMotion.along(paper)
    centre, margin = place_branch(paper, runs, motion)
    print(f"chosen centre ({centre[0]:.3f}, {centre[1]:.3f}), passage margin {margin:.3f} m")
    start, path = start_and_path_clearance(paper, centre[None])
    print(f"clearance of the start arm {start[0]:.3f} m, of the end-effector path {path[0]:.3f} m")
    intervals = []
    for method, qs in runs.items():
        first, last, links = contact_interval(paper, qs, centre)
        intervals.append((first, last))
        print(f"{method.value}: in the branch from {first:.2f} s to {last:.2f} s with {sorted(links)}")
    window = (min(i[0] for i in intervals), max(i[1] for i in intervals))
    direction = safe_direction(paper, motion, centre, 0.2, window)
    print(f"safe direction {np.round(direction, 3)} "
          f"({math.degrees(math.atan2(direction[1], direction[0])):.1f} deg)")
    for u in (direction, np.array([0.0, 1.0])):
        values, angles = attractor_clearance(motion, centre, u)
        blocked = motion.times[values <= 0.0]
        span = f"{blocked.min():.2f}-{blocked.max():.2f} s" if blocked.size else "never"
        print(f"u = {np.round(u, 3)}: attractor clearance min {values.min():.3f} m, in the branch {span}")
    for (method, qs), (first, _) in zip(runs.items(), intervals):
        gap, speed = needed_speed(paper, motion, centre, qs, first)
        print(f"{method.value}: link 2's end {gap:.3f} m from the passage (margin 0.1 m) at "
              f"{first:.2f} s: {speed:.3f} m/s on average")


if __name__ == "__main__":
    main()
