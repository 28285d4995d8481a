"""Figures of a constraint scene (:mod:`qpredund.experiments.scenes`): the arm's sweep and the safety margins.

* ``scene_sweep.png``: one panel per run (Eq. (21), QP with limits, QP with collision constraints):
  the arm's link chain every ``every_s`` seconds (colour = time), the obstacles (rigid capsules and
  spheres brown, flexible ones green and translucent), the desired end-effector path (dashed) and
  the one flown (solid), and every rigid contact (red). Spatial scenes are drawn in 3-D, planar ones
  in the plane.
* ``scene_margins.png``: over time, per run: the smallest clearance to a rigid obstacle, the
  largest approach speed to a flexible obstacle in contact (with its limit) and the tracking error.

Built on :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot state, no display).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..geometry import Capsule, Circle, Sphere
from ..geometry.obstacles import core_points
from ..result import Solver
from ..scenario import Scenario
from ..simulation import Trace
from .scenes import SceneRun, run_scene

_DPI = 130
_RIGID = "#8c564b"
_FLEXIBLE = "#2ca02c"
_CONTACT = "#d62728"
_RUN_COLOURS = ("#1f77b4", "#ff7f0e", "#9467bd", "#17becf")


def _new_figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _chain(scenario: Scenario, q: np.ndarray) -> np.ndarray:
    """Base, joints and end-effector of the arm at ``q``, (k, dim), m."""
    segments = scenario.robot.segments(q)
    return np.array([segments[0][1]] + [end for _, _, end in segments])


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to unit ``axis`` (and to each other)."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def _draw_obstacles_3d(ax, scenario: Scenario) -> None:
    around = np.linspace(0.0, 2.0 * np.pi, 24)
    polar = np.linspace(0.0, np.pi, 12)
    for obstacle in scenario.obstacles:
        colour = _FLEXIBLE if obstacle.flexible else _RIGID
        alpha = 0.25 if obstacle.flexible else 0.55
        if isinstance(obstacle, Sphere):
            c, r = obstacle.center, obstacle.radius
            x = c[0] + r * np.outer(np.cos(around), np.sin(polar))
            y = c[1] + r * np.outer(np.sin(around), np.sin(polar))
            z = c[2] + r * np.outer(np.ones_like(around), np.cos(polar))
            ax.plot_surface(x, y, z, color=colour, alpha=alpha, linewidth=0, shade=True)
        elif isinstance(obstacle, Capsule):
            a, b, r = obstacle.a, obstacle.b, obstacle.radius
            length = float(np.linalg.norm(b - a))
            axis = (b - a) / length if length > 0 else np.array([0.0, 0.0, 1.0])
            u, v = _frame(axis)
            along = np.linspace(0.0, length, 2)
            ring = np.outer(np.cos(around), u) + np.outer(np.sin(around), v)   # (24, 3)
            surface = a[None, None, :] + along[:, None, None] * axis + r * ring[None, :, :]
            ax.plot_surface(surface[..., 0], surface[..., 1], surface[..., 2], color=colour,
                            alpha=alpha, linewidth=0, shade=True)
        ax.text(*core_points(obstacle)[-1],
                f" {obstacle.id}", fontsize=6, color=colour)


def _draw_obstacles_2d(ax, scenario: Scenario) -> None:
    from matplotlib.patches import Circle as Disc

    for obstacle in scenario.obstacles:
        colour = _FLEXIBLE if obstacle.flexible else _RIGID
        if isinstance(obstacle, Circle):
            ax.add_patch(Disc(tuple(obstacle.center), obstacle.radius, facecolor=colour,
                              edgecolor="black", linewidth=0.8, zorder=5,
                              alpha=0.4 if obstacle.flexible else 0.75))
            ax.annotate(obstacle.id, tuple(obstacle.center + [obstacle.radius, obstacle.radius]),
                        fontsize=7, color=colour, zorder=6)
        elif isinstance(obstacle, Capsule):
            ax.plot([obstacle.a[0], obstacle.b[0]], [obstacle.a[1], obstacle.b[1]], color=colour,
                    linewidth=4, solid_capstyle="round")


def _verdict(row_trace: Trace) -> str:
    rigid = [c for c in row_trace.contacts if c.kind == "rigid"]
    clearance = row_trace.min_clearance(rigid_only=True)
    impact = row_trace.max_impact_speed()
    parts = [f"rigid contacts {len(rigid)}",
             f"min rigid clearance {clearance * 1e3:.1f} mm" if np.isfinite(clearance) else "",
             f"max impact {impact:.3f} m/s" if impact is not None else "no flexible contact",
             f"max ee error {row_trace.max_ee_error * 1e3:.1f} mm"]
    return ", ".join(p for p in parts if p)


def sweep_figure(results: Sequence[tuple[SceneRun, Trace]], scenario: Scenario, path: Path, *,
                 every_s: float = 0.3) -> Path:
    """``scene_sweep.png`` (module docstring); one panel per run."""
    from matplotlib import colormaps

    spatial = scenario.robot.workspace_dim == 3
    panels = [(run, trace) for run, trace in results if run.solver is not Solver.PROXSUITE]
    figure = _new_figure(5.2 * len(panels), 5.6)
    cmap = colormaps["viridis"]
    chains_all = []
    for index, (run, trace) in enumerate(panels):
        ax = figure.add_subplot(1, len(panels), index + 1, projection="3d" if spatial else None)
        every = max(1, round(every_s / trace.dt))
        states = list(range(0, trace.q.shape[0], every))
        if states[-1] != trace.q.shape[0] - 1:
            states.append(trace.q.shape[0] - 1)
        for k in states:
            chain = _chain(scenario, trace.q[k])
            chains_all.append(chain)
            colour = cmap(k / max(1, trace.q.shape[0] - 1))
            ax.plot(*chain.T, color=colour, linewidth=1.6, alpha=0.85, marker="o", markersize=1.8)
        (_draw_obstacles_3d if spatial else _draw_obstacles_2d)(ax, scenario)
        ax.plot(*trace.x_desired[:, :scenario.robot.workspace_dim].T, "k--", linewidth=1.0,
                label="desired ee path")
        ax.plot(*trace.x[:, :scenario.robot.workspace_dim].T, color=_RUN_COLOURS[index % 4],
                linewidth=1.6, label="ee flown")
        rigid = [c for c in trace.contacts if c.kind == "rigid"]
        for c in rigid[:: max(1, len(rigid) // 25)]:
            segments = {name: (a, b) for name, a, b in scenario.robot.segments(trace.q[c.step])}
            a, b = segments[c.segment]
            ax.plot(*np.vstack([a, b]).T, color=_CONTACT, linewidth=1.2, alpha=0.8)
        if rigid:
            ax.plot([], [], color=_CONTACT, linewidth=1.2, label="link in rigid contact")
        references = {"obstacles": "obstacle references", "explicit": "explicit references",
                      "none": "no references"}[scenario.reference_source]
        title = {"closed-form": f"Eq. (21), {references}", "qp+limits": "QP, joint limits only",
                 "qp+collision": "QP + collision constraints"}.get(run.name, run.name)
        ax.set_title(f"{title}\n{_verdict(trace)}", fontsize=8,
                     color=_CONTACT if rigid else "black")
        ax.legend(fontsize=6, loc="upper left")
        if spatial:
            ax.view_init(elev=22, azim=-58)
            ax.set_xlabel("x (m)", fontsize=7)
            ax.set_ylabel("y (m)", fontsize=7)
            ax.set_zlabel("z (m)", fontsize=7)
            ax.tick_params(labelsize=6)
        else:
            ax.set_aspect("equal")
            ax.grid(True, linewidth=0.4, alpha=0.5)
    points = np.vstack(chains_all)
    low, high = points.min(axis=0) - 0.1, points.max(axis=0) + 0.1
    if not spatial:
        for ax in figure.axes:
            ax.set_xlim(low[0], high[0])
            ax.set_ylim(low[1], high[1])
    if spatial:
        low[2] = max(0.0, low[2])
        for ax in figure.axes:
            if hasattr(ax, "set_zlim"):
                ax.set_xlim(low[0], high[0])
                ax.set_ylim(low[1], high[1])
                ax.set_zlim(low[2], high[2])
                ax.set_box_aspect(tuple(high - low))   # metres at the same scale on every axis
    figure.suptitle(f"{scenario.name}: the arm's sweep (colour = time, every {every_s:g} s)",
                    fontsize=10)
    figure.savefig(path, dpi=_DPI)
    return path


def margins_figure(results: Sequence[tuple[SceneRun, Trace]], scenario: Scenario,
                   path: Path) -> Path:
    """``scene_margins.png`` (module docstring)."""
    figure = _new_figure(8.5, 8.0)
    ax_clear = figure.add_subplot(3, 1, 1)
    ax_impact = figure.add_subplot(3, 1, 2, sharex=ax_clear)
    ax_error = figure.add_subplot(3, 1, 3, sharex=ax_clear)
    flexible = np.array([o.flexible for o in scenario.obstacles], dtype=bool)
    limits = [o.max_impact_speed for o in scenario.obstacles if o.flexible]
    for index, (run, trace) in enumerate(results):
        label = f"{run.name}" + (f" ({run.solver.value})" if run.solver is not None else "")
        colour = _RUN_COLOURS[index % 4]
        if (~flexible).any():
            ax_clear.plot(trace.t, trace.clearance[:, :, ~flexible].min(axis=(1, 2)) * 1e3,
                          color=colour, linewidth=1.2, label=label)
        if flexible.any() and trace.impact_speed.size:
            speeds = np.nanmax(np.where(np.isfinite(trace.impact_speed[:, flexible]),
                                        trace.impact_speed[:, flexible], -np.inf), axis=1)
            speeds[~np.isfinite(speeds)] = np.nan
            ax_impact.plot(trace.t[:-1], speeds, color=colour, linewidth=1.2, marker=".",
                           markersize=2, label=label)
        ax_error.semilogy(trace.t, np.maximum(trace.ee_error, 1e-9) * 1e3, color=colour,
                          linewidth=1.2, label=label)
    ax_clear.axhline(0.0, color=_CONTACT, linewidth=1.0, label="contact")
    options = scenario.constraints
    if options is not None:
        ax_clear.axhline(options.safety_distance * 1e3, color="black", linestyle=":",
                         linewidth=1.0, label="safety distance d_s")
    for limit in sorted(set(limits)):
        ax_impact.axhline(limit, color="black", linestyle=":", linewidth=1.0,
                          label=f"max impact speed {limit:g} m/s")
    ax_clear.set_ylabel("min rigid clearance (mm)")
    ax_impact.set_ylabel("approach speed in\nflexible contact (m/s)")
    ax_error.set_ylabel("ee error (mm)")
    ax_error.set_xlabel("time (s)")
    if not flexible.any():
        ax_impact.text(0.5, 0.5, "no flexible obstacle", transform=ax_impact.transAxes,
                       ha="center")
    for ax in (ax_clear, ax_impact, ax_error):
        ax.grid(True, linewidth=0.4, alpha=0.5)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, loc="upper right")
    figure.suptitle(f"{scenario.name}: safety margins and tracking", fontsize=10)
    figure.savefig(path, dpi=_DPI)
    return path


def scene_figures(scenario: Scenario, out_dir: str | Path, *,
                  progress: bool | None = None) -> list[Path]:
    """Run the scene (:func:`qpredund.experiments.scenes.run_scene`) and write both figures to ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = run_scene(scenario, progress=progress)
    return [sweep_figure(results, scenario, out / "scene_sweep.png"),
            margins_figure(results, scenario, out / "scene_margins.png")]
