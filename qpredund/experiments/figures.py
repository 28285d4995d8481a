"""The paper's figures again (Figs. 2-7), and the plots of one simulated run; PNG via matplotlib Agg.

* :func:`paper_figures`: simulates the scenario (default ``paper``) and writes

  - ``fig2_closed_form.png``, ``fig3_closed_form_particular.png``, ``fig4_moore_penrose.png``,
    ``fig5_moore_penrose_particular.png``: stroboscopic arm configurations (colour = time) with
    the obstacles, the end-effector path, the reference direction, the closest approach and every
    contact (red), one method each, as the paper's Figs. 2-5;
  - ``fig6_joint_velocities.png`` (Eq. (21)) and ``fig6b_joint_velocities_qp.png`` (the bounded
    QP): joint velocities over time for the four reference magnitudes a < b < c < d of the
    scenario's ``[sweep]``, with the velocity limits (paper Fig. 6);
  - ``fig7_reference_magnitudes.png`` (Eq. (21)) and ``fig7b_reference_magnitudes_qp.png``:
    configurations for the four magnitudes (paper Fig. 7); ``fig7c_reference_magnitudes_qp_constrained.png``:
    the same with the QP and the default collision constraints
    (:func:`qpredund.experiments.scenes.default_constraints`; beyond the paper).

* :func:`trace_figures`: ``arm.png`` and ``timeseries.png`` of one :class:`Trace`
  (``qpredund simulate``).

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot state, no
display needed). Planar scenes are drawn as they are; spatial ones in their x-z projection.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidScenario
from ..geometry import Capsule, Circle, Sphere, clearances
from ..geometry.obstacles import core_points
from ..result import Method, Solver
from ..scenario import Scenario
from ..simulation import Trace, progress_enabled, simulate

#: Paper figure number, file stem and caption formula of each closed form of Figs. 2-5.
METHOD_FIGURES: tuple[tuple[Method, str, str, str], ...] = (
    (Method.CLOSED_FORM, "fig2_closed_form", "Fig. 2",
     r"Eq. (21): $\dot\theta = J^+\dot X + (I - J^+J)\,\hat\Sigma_1^{-1}\hat\Sigma_2$"),
    (Method.CLOSED_FORM_PARTICULAR, "fig3_closed_form_particular", "Fig. 3",
     r"$\dot\theta = J^+\dot X$  (weighted particular part; no reference)"),
    (Method.MOORE_PENROSE, "fig4_moore_penrose", "Fig. 4",
     r"$\dot\theta = J^*\dot X + (I - J^*J)\,\hat\Sigma_1^{-1}\Sigma_2$  (Moore-Penrose)"),
    (Method.MOORE_PENROSE_PARTICULAR, "fig5_moore_penrose_particular", "Fig. 5",
     r"$\dot\theta = J^*\dot X$  (Moore-Penrose; no reference)"),
)

_USES_REFERENCES = {Method.CLOSED_FORM, Method.MOORE_PENROSE, Method.QP}
_SWEEP_COLOURS = ("#1b9e77", "#7570b3", "#e6ab02", "#d95f02", "#e7298a", "#66a61e")
_CONTACT = "#d62728"
_DPI = 130


def _new_figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure, path: Path) -> Path:
    figure.savefig(path, dpi=_DPI)
    return path


# -- geometry helpers -------------------------------------------------------------------------------


def _axes_of(dim: int) -> tuple[int, int]:
    """Coordinates drawn: (x, y) planar, (x, z) spatial."""
    return (0, 1) if dim == 2 else (0, 2)


def _chain(scenario: Scenario, q: np.ndarray) -> np.ndarray:
    """Points base -> joints -> end-effector of the arm at ``q`` (drawn coordinates), (k, 2)."""
    segments = scenario.robot.segments(q)
    i, j = _axes_of(scenario.robot.workspace_dim)
    points = [segments[0][1]] + [end for _, _, end in segments]
    return np.array([[p[i], p[j]] for p in points])


def _draw_obstacles(ax, scenario: Scenario, *, label: bool = True) -> None:
    from matplotlib.patches import Circle as CirclePatch

    i, j = _axes_of(scenario.robot.workspace_dim)
    rigid_done = flexible_done = False
    for obstacle in scenario.obstacles:
        if obstacle.flexible:
            style = dict(facecolor="#74c476", edgecolor="#238b45", alpha=0.45, linestyle="--",
                         hatch="..", linewidth=1.2)
            name = f"flexible obstacle (<= {obstacle.max_impact_speed:g} m/s)"
            show = label and not flexible_done
            flexible_done = flexible_done or show
        else:
            style = dict(facecolor="#8c6d31", edgecolor="#3d2b0f", alpha=0.85, linewidth=1.2)
            name = "rigid obstacle"
            show = label and not rigid_done
            rigid_done = rigid_done or show
        if isinstance(obstacle, (Circle, Sphere)):
            centre = (obstacle.center[i], obstacle.center[j])
            ax.add_patch(CirclePatch(centre, obstacle.radius, label=name if show else None,
                                     zorder=2, **style))
            ax.annotate(obstacle.id, (centre[0] + obstacle.radius, centre[1]), xytext=(3, 0),
                        textcoords="offset points", ha="left", va="center", fontsize=7,
                        color="#3d2b0f" if not obstacle.flexible else "#00441b", zorder=6)
        elif isinstance(obstacle, Capsule):
            a, b = obstacle.a, obstacle.b
            ends = np.array([[a[i], a[j]], [b[i], b[j]]])
            for end in ends:
                ax.add_patch(CirclePatch(tuple(end), obstacle.radius, zorder=2, **style))
            direction = ends[1] - ends[0]
            if np.linalg.norm(direction) > 0:
                normal = np.array([-direction[1], direction[0]]) / np.linalg.norm(direction)
                quad = np.array([ends[0] + obstacle.radius * normal, ends[1] + obstacle.radius * normal,
                                 ends[1] - obstacle.radius * normal, ends[0] - obstacle.radius * normal])
                from matplotlib.patches import Polygon
                ax.add_patch(Polygon(quad, closed=True, zorder=2, label=name if show else None,
                                     **style))
            ax.annotate(obstacle.id, tuple(ends[1]), xytext=(obstacle.radius * 0 + 6, 0),
                        textcoords="offset points", ha="left", va="center", fontsize=7,
                        color="#3d2b0f" if not obstacle.flexible else "#00441b", zorder=6)


def scene_bounds(traces: Sequence[Trace], scenario: Scenario,
                 margin: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` drawn coordinates covering every arm of ``traces``, the path and obstacles."""
    chains = [_chain(scenario, q) for trace in traces for q in trace.q[:: max(1, len(trace.q) // 60)]]
    chains += [_chain(scenario, trace.q[-1]) for trace in traces]
    return _bounds(chains, scenario, margin)


def _limits(ax, chains: Sequence[np.ndarray], scenario: Scenario, margin: float = 0.25,
            bounds: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    low, high = _bounds(chains, scenario, margin) if bounds is None else bounds
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal", adjustable="box")


def _bounds(chains: Sequence[np.ndarray], scenario: Scenario,
            margin: float) -> tuple[np.ndarray, np.ndarray]:
    i, j = _axes_of(scenario.robot.workspace_dim)
    points = [np.vstack(chains)] if chains else []
    points.append(scenario.path.waypoints[:, [i, j]] if scenario.path.dim > max(i, j)
                  else scenario.path.waypoints[:, :2])
    for obstacle in scenario.obstacles:
        for core in core_points(obstacle):
            centre = np.array([core[i], core[j]])
            points.append(np.array([centre - obstacle.radius, centre + obstacle.radius]))
    cloud = np.vstack(points)
    return cloud.min(axis=0) - margin, cloud.max(axis=0) + margin


def _contact_point(scenario: Scenario, q: np.ndarray, segment: str, obstacle_id: str) -> np.ndarray:
    for clearance in clearances(scenario.robot, q, scenario.obstacles, scenario.link_radius,
                                scenario.link_radii):
        if clearance.segment == segment and clearance.obstacle.id == obstacle_id:
            return clearance.proximity.point_on_link
    return np.zeros(scenario.robot.workspace_dim)  # pragma: no cover - names come from the trace


# -- the stroboscopic arm plot ----------------------------------------------------------------------


def draw_strobe(ax, trace: Trace, scenario: Scenario, *, every_s: float = 0.25,
                colorbar_figure=None, legend: bool = True, show_reference: bool = True,
                bounds: tuple[np.ndarray, np.ndarray] | None = None) -> Any:
    """Arm configurations every ``every_s`` seconds (colour = time), obstacles, path and contacts."""
    from matplotlib import cm, colors

    i, j = _axes_of(scenario.robot.workspace_dim)
    steps = trace.q.shape[0] - 1
    stride = max(1, round(every_s / trace.dt))
    indices = list(range(0, steps + 1, stride))
    if indices[-1] != steps:
        indices.append(steps)
    norm = colors.Normalize(vmin=0.0, vmax=float(trace.t[-1]))
    cmap = cm.viridis
    chains = [_chain(scenario, trace.q[k]) for k in indices]

    _draw_obstacles(ax, scenario)
    path = scenario.path.sample(200)
    ax.plot(path[:, i if path.shape[1] > j else 0], path[:, j if path.shape[1] > j else 1],
            color="black", linestyle="--", linewidth=1.2, label="end-effector path", zorder=3)
    for k, chain in zip(indices, chains):
        colour = cmap(norm(trace.t[k]))
        ax.plot(chain[:, 0], chain[:, 1], color=colour, linewidth=1.1, alpha=0.8, zorder=4)
        ax.plot(chain[1:-1, 0], chain[1:-1, 1], "o", color=colour, markersize=2.2, zorder=4)
    ax.plot(chains[0][:, 0], chains[0][:, 1], color="#444444", linewidth=2.6, zorder=5,
            label="start (t = 0)", solid_capstyle="round")
    ax.plot(chains[-1][:, 0], chains[-1][:, 1], color="#fde725", linewidth=2.6, zorder=5,
            label=f"end (t = {trace.t[-1]:g} s)", solid_capstyle="round",
            path_effects=_outline())
    ax.plot([chains[0][0, 0]], [chains[0][0, 1]], marker="^", color="black", markersize=9,
            zorder=6, linestyle="none")
    # end-effector trace actually flown
    ax.plot(trace.x[:, i if trace.x.shape[1] > j else 0], trace.x[:, j if trace.x.shape[1] > j else 1],
            color="#e377c2", linewidth=0.9, alpha=0.9, zorder=3)

    # closest approach
    if trace.obstacle_ids:
        k, s, o = (int(v) for v in np.unravel_index(int(np.argmin(trace.clearance)), trace.clearance.shape))
        point = _contact_point(scenario, trace.q[k], trace.segment_names[s], trace.obstacle_ids[o])
        value = float(trace.clearance[k, s, o])
        if not trace.collided:
            ax.plot([point[i]], [point[j]], marker="o", markerfacecolor="none", markeredgecolor="#17becf",
                    markersize=9, markeredgewidth=1.8, zorder=7, linestyle="none",
                    label=f"closest approach: {value:.2f} m ({trace.segment_names[s]}, "
                          f"t = {trace.t[k]:.2f} s)")

    # contacts: the arm in red at each contact state (thinned), an X at the contact point
    if trace.contacts:
        contact_steps = sorted({c.step for c in trace.contacts})
        shown = contact_steps[:: max(1, len(contact_steps) // 12)]
        for n, k in enumerate(shown):
            chain = _chain(scenario, trace.q[k])
            ax.plot(chain[:, 0], chain[:, 1], color=_CONTACT, linewidth=1.6, alpha=0.9, zorder=6,
                    label="arm in contact" if n == 0 else None)
        first = trace.contacts[0]
        for n, contact in enumerate(c for c in trace.contacts if c.step in set(shown)):
            point = _contact_point(scenario, trace.q[contact.step], contact.segment, contact.obstacle)
            ax.plot([point[i]], [point[j]], marker="X", color=_CONTACT, markersize=10,
                    markeredgecolor="white", markeredgewidth=0.8, zorder=8, linestyle="none",
                    label=(f"contact: {first.segment} / {first.obstacle} from t = {first.t:.2f} s"
                           if n == 0 else None))

    if show_reference and scenario.reference_source == "explicit" and trace.method in _USES_REFERENCES:
        _reference_arrow(ax, scenario)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.set_xlabel("x (m)" if i == 0 else "")
    ax.set_ylabel("y (m)" if j == 1 else "z (m)")
    _limits(ax, chains, scenario, bounds=bounds)
    mappable = cm.ScalarMappable(norm=norm, cmap=cmap)
    if colorbar_figure is not None:
        colorbar_figure.colorbar(mappable, ax=ax, fraction=0.04, pad=0.02, label="time (s)")
    if legend:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=7,
                  framealpha=0.9)
    return mappable


def _outline():
    from matplotlib import patheffects

    return [patheffects.Stroke(linewidth=4.0, foreground="#333333"), patheffects.Normal()]


def _reference_arrow(ax, scenario: Scenario) -> None:
    """An arrow in the upper right corner showing the (common) reference direction."""
    directions = [r.direction / np.linalg.norm(r.direction) for r in scenario.explicit.values()
                  if r.magnitude > 0 and np.linalg.norm(r.direction) > 0]
    if not directions:
        return
    i, j = _axes_of(scenario.robot.workspace_dim)
    direction = directions[0]
    d = np.array([direction[i], direction[j]]) if direction.size > j else direction[:2]
    if np.linalg.norm(d) == 0:
        return
    d = d / np.linalg.norm(d)
    start = np.array([0.88, 0.86]) - 0.05 * d
    ax.annotate("", xy=tuple(start + 0.1 * d), xytext=tuple(start), xycoords="axes fraction",
                arrowprops=dict(arrowstyle="-|>", color="#1f77b4", linewidth=2.0), zorder=9)
    points = ", ".join(scenario.explicit)
    magnitude = scenario.nominal_magnitude()
    text = f"reference ({points})" + (f"\n{magnitude:g} m/s" if magnitude is not None else "")
    ax.text(0.88, 0.80, text, transform=ax.transAxes, ha="center", va="top", fontsize=7,
            color="#1f77b4", zorder=9)


def _verdict(trace: Trace, two_lines: bool = True) -> str:
    """What happened, in one or two lines."""
    parts = []
    if trace.collided:
        contact = trace.contacts[0]
        parts.append(f"COLLIDES ({contact.segment}, t = {contact.t:.2f} s)")
    else:
        parts.append("no contact")
    if trace.obstacle_ids:
        parts.append(f"min clearance {trace.min_clearance():.2f} m")
    first = " · ".join(parts)
    second = (f"max ee error {trace.max_ee_error * 1e3:.2f} mm · max |qd| {trace.max_abs_qdot:.2f} rad/s"
              + (" (ABOVE LIMIT)" if trace.exceeds_velocity_limit else ""))
    return f"{first}\n{second}" if two_lines else f"{first} · {second}"


# -- the paper's figures ----------------------------------------------------------------------------


def method_figure(trace: Trace, scenario: Scenario, number: str, formula: str, path: Path,
                  bounds: tuple[np.ndarray, np.ndarray] | None = None) -> Path:
    """One of Figs. 2-5: the stroboscopic plot of one method."""
    figure = _new_figure(7.2, 7.4)
    ax = figure.add_subplot(1, 1, 1)
    draw_strobe(ax, trace, scenario, colorbar_figure=figure, bounds=bounds)
    ax.set_title(f"{number} - {formula}\n{_verdict(trace)}", fontsize=9,
                 color=_CONTACT if trace.collided else "black")
    return _save(figure, path)


def joint_velocity_figure(traces: Sequence[tuple[str, float, Trace]], scenario: Scenario,
                          title: str, path: Path) -> Path:
    """Fig. 6: one panel per joint, one curve per reference magnitude, with the velocity limits."""
    dof = scenario.robot.dof
    figure = _new_figure(8.0, 1.0 + 2.0 * dof)
    axes = [figure.add_subplot(dof, 1, j + 1) for j in range(dof)]
    limit_hi = scenario.velocity_limit
    limit_lo = scenario.velocity_floor
    for j, ax in enumerate(axes):
        for n, (label, magnitude, trace) in enumerate(traces):
            colour = _SWEEP_COLOURS[n % len(_SWEEP_COLOURS)]
            flag = " - above limit" if np.any(np.abs(trace.qdot[:, j]) > limit_hi[j] + 1e-12) else ""
            ax.plot(trace.t[:-1], trace.qdot[:, j], color=colour, linewidth=1.3,
                    label=f"({label}) {magnitude:g} m/s" + (flag if j == 0 else ""))
        ax.axhline(limit_hi[j], color="black", linestyle=":", linewidth=1.0,
                   label="velocity limit" if j == 0 else None)
        ax.axhline(limit_lo[j], color="black", linestyle=":", linewidth=1.0)
        top = max(float(np.max(np.abs(t.qdot[:, j]))) for _, _, t in traces)
        span = max(top, float(limit_hi[j])) * 1.15
        ax.axhspan(limit_hi[j], span, color=_CONTACT, alpha=0.07, linewidth=0)
        ax.axhspan(-span, limit_lo[j], color=_CONTACT, alpha=0.07, linewidth=0)
        ax.set_ylim(-span, span)
        ax.set_ylabel(f"$\\dot\\theta_{j + 1}$ (rad/s)")
        ax.grid(True, linewidth=0.4, alpha=0.5)
        ax.set_title(f"({'abcdefghij'[j]}) joint {j + 1}", fontsize=9, loc="left")
    axes[-1].set_xlabel("time (s)")
    axes[0].legend(fontsize=7, ncol=3, loc="upper right", framealpha=0.9)
    figure.suptitle(title, fontsize=10)
    return _save(figure, path)


def magnitude_figure(traces: Sequence[tuple[str, float, Trace]], scenario: Scenario, title: str,
                     path: Path) -> Path:
    """Fig. 7: stroboscopic configurations, one panel per reference magnitude."""
    count = len(traces)
    cols = 2 if count > 1 else 1
    rows = (count + cols - 1) // cols
    figure = _new_figure(5.6 * cols + 0.8, 5.2 * rows + 1.2)
    bounds = scene_bounds([trace for _, _, trace in traces], scenario)
    axes = []
    mappable = None
    for n, (label, magnitude, trace) in enumerate(traces):
        ax = figure.add_subplot(rows, cols, n + 1)
        axes.append(ax)
        mappable = draw_strobe(ax, trace, scenario.with_reference_magnitude(magnitude),
                               legend=False, bounds=bounds)
        trouble = trace.trouble()
        verdict = ("TROUBLE: " + "; ".join(trouble)) if trouble else "no trouble"
        summary = _verdict(trace)
        ax.set_title(f"({label}) reference magnitude {magnitude:g} m/s\n{summary}\n{verdict}",
                     fontsize=8, color=_CONTACT if trouble else "black")
    if mappable is not None:
        figure.colorbar(mappable, ax=axes, fraction=0.03, pad=0.02, label="time (s)")
    handles: dict[str, Any] = {}
    for ax in axes:
        for handle, text in zip(*ax.get_legend_handles_labels()):
            key = text.split(":")[0]
            handles.setdefault(key, handle)
    figure.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=4,
                  fontsize=8)
    figure.suptitle(title, fontsize=10)
    return _save(figure, path)


def paper_figures(scenario: Scenario, out_dir: str | Path, *, progress: bool | None = None) -> list[Path]:
    """Simulate ``scenario`` and write Figs. 2-7 (file names in the module docstring)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not scenario.sweep_magnitudes:
        raise InvalidScenario(f"{scenario.name}: Figs. 6-7 need a [sweep] of reference magnitudes")
    jobs: list[tuple[str, Any]] = [(f"method {m.value}", (scenario, m, None)) for m, *_ in METHOD_FIGURES]
    sweep = scenario.sweep()
    from .scenes import default_constraints

    for label, _, variant in sweep:
        jobs.append((f"sweep {label} closed-form", (variant, Method.CLOSED_FORM, None)))
        jobs.append((f"sweep {label} qp", (variant, Method.QP, Solver.OSQP)))
        constrained = variant.with_constraints(default_constraints(variant))
        jobs.append((f"sweep {label} qp-constrained", (constrained, Method.QP, Solver.OSQP)))
    iterator: Any = jobs
    bar = None
    if progress_enabled(progress):
        from tqdm import tqdm
        bar = tqdm(jobs, desc="figures", unit="run", leave=False, file=sys.stderr)
        iterator = bar
    traces: dict[str, Trace] = {}
    try:
        for name, (run_scenario, method, solver) in iterator:
            traces[name] = simulate(run_scenario, method, solver, progress=False)
    finally:
        if bar is not None:
            bar.close()
    written = []
    bounds = scene_bounds([traces[f"method {m.value}"] for m, *_ in METHOD_FIGURES], scenario)
    for method, stem, number, formula in METHOD_FIGURES:
        written.append(method_figure(traces[f"method {method.value}"], scenario, number, formula,
                                     out / f"{stem}.png", bounds=bounds))
    closed = [(label, magnitude, traces[f"sweep {label} closed-form"]) for label, magnitude, _ in sweep]
    bounded = [(label, magnitude, traces[f"sweep {label} qp"]) for label, magnitude, _ in sweep]
    labels = " < ".join(label for label, _, _ in sweep)
    written.append(joint_velocity_figure(
        closed, scenario, f"Fig. 6 - joint velocities with Eq. (21) for reference magnitudes {labels} "
        f"(same direction)\ndotted: the arm's velocity limit, which Eq. (21) ignores",
        out / "fig6_joint_velocities.png"))
    written.append(joint_velocity_figure(
        bounded, scenario, "Fig. 6b - the same with the bounded QP (OSQP): the limits are respected",
        out / "fig6b_joint_velocities_qp.png"))
    written.append(magnitude_figure(
        closed, scenario, f"Fig. 7 - Eq. (21) for reference magnitudes {labels} (same direction)",
        out / "fig7_reference_magnitudes.png"))
    written.append(magnitude_figure(
        bounded, scenario, f"Fig. 7b - the bounded QP (OSQP) for reference magnitudes {labels}",
        out / "fig7b_reference_magnitudes_qp.png"))
    constrained_runs = [(label, magnitude, traces[f"sweep {label} qp-constrained"])
                        for label, magnitude, _ in sweep]
    written.append(magnitude_figure(
        constrained_runs, scenario, f"Fig. 7c - the QP with velocity bounds and collision "
        f"constraints (OSQP) for reference magnitudes {labels}",
        out / "fig7c_reference_magnitudes_qp_constrained.png"))
    return written


# -- one run (qpredund simulate) --------------------------------------------------------------------


def trace_figures(trace: Trace, scenario: Scenario, out_dir: str | Path) -> list[Path]:
    """``arm.png`` (stroboscopic configurations) and ``timeseries.png`` of one run."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figure = _new_figure(7.2, 7.4)
    ax = figure.add_subplot(1, 1, 1)
    draw_strobe(ax, trace, scenario, colorbar_figure=figure)
    magnitude = trace.reference_magnitude
    extra = f", reference {magnitude:g} m/s" if magnitude is not None else ""
    ax.set_title(f"{scenario.name}: {trace.label}{extra}\n{_verdict(trace)}", fontsize=9,
                 color=_CONTACT if trace.collided else "black")
    written = [_save(figure, out / "arm.png")]

    figure = _new_figure(8.0, 8.0)
    ax_qd, ax_err, ax_clear = (figure.add_subplot(3, 1, n) for n in (1, 2, 3))
    for j in range(trace.qdot.shape[1]):
        ax_qd.plot(trace.t[:-1], trace.qdot[:, j], linewidth=1.2, label=f"joint {j + 1}")
    hi, lo = trace.qdot_limit, scenario.velocity_floor
    if np.allclose(hi, hi[0]) and np.allclose(lo, lo[0]):
        ax_qd.axhline(hi[0], color="black", linestyle=":", linewidth=1.0, label="velocity limit")
        ax_qd.axhline(lo[0], color="black", linestyle=":", linewidth=1.0)
    ax_qd.set_ylabel("qd (rad/s)")
    ax_qd.legend(fontsize=7, ncol=4, loc="upper right")
    ax_qd.set_title(f"{scenario.name}: {trace.label}{extra}", fontsize=9)
    ax_err.semilogy(trace.t, np.maximum(trace.ee_error, 1e-9) * 1e3, color="#e377c2", linewidth=1.2,
                    label="|x_d - x|")
    ax_err.axhline(1.0, color=_CONTACT, linestyle=":", linewidth=1.0, label="1 mm")
    ax_err.set_ylabel("ee error (mm)")
    ax_err.legend(fontsize=7, loc="upper right")
    if trace.obstacle_ids:
        for s, segment in enumerate(trace.segment_names):
            for o, obstacle in enumerate(trace.obstacle_ids):
                ax_clear.plot(trace.t, trace.clearance[:, s, o], linewidth=1.1,
                              label=f"{segment} - {obstacle}")
        ax_clear.axhline(0.0, color="black", linewidth=1.0)
        for n, contact in enumerate(trace.contacts):
            ax_clear.plot([contact.t], [contact.clearance], "X", color=_CONTACT, markersize=7,
                          label="contact" if n == 0 else None)
        ax_clear.legend(fontsize=7, ncol=3, loc="upper right")
    else:
        ax_clear.text(0.5, 0.5, "no obstacles", transform=ax_clear.transAxes, ha="center")
    ax_clear.set_ylabel("clearance (m)")
    ax_clear.set_xlabel("time (s)")
    for ax in (ax_qd, ax_err, ax_clear):
        ax.grid(True, linewidth=0.4, alpha=0.5)
    written.append(_save(figure, out / "timeseries.png"))
    return written
