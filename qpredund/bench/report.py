"""The human side of a run: markdown tables (stdout) and the plots (``--out``)."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from typing import Any


def _us(value: float | None) -> str:
    if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
        return "-"
    if value >= 10000:
        return f"{value / 1000:.1f} ms"
    if value >= 1000:
        return f"{value / 1000:.2f} ms"
    return f"{value:.0f} µs" if value >= 100 else f"{value:.1f} µs"


def _x(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.2f}x" if value < 10 else f"{value:.1f}x"


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def _met(record: dict[str, Any]) -> str:
    return "met" if record["met"] else "**missed**"


def machine_line(machine: dict[str, Any]) -> str:
    blas = ", ".join(f"{b.get('internal_api')} {b.get('version')} ({b.get('architecture')})"
                     for b in machine.get("blas", []) if b.get("user_api") == "blas")
    env = machine.get("env", {})
    coretype = env.get("OPENBLAS_CORETYPE")
    return (f"Machine: {machine['cpu_model']}, nproc {machine['nproc']}, Python {machine['python']}, "
            f"numpy {machine['packages'].get('numpy')}; BLAS {blas or '-'}; "
            f"OPENBLAS_CORETYPE {'unset' if coretype is None else repr(coretype)}; load average "
            f"{_load(machine.get('loadavg_at_start'))} at the start, "
            f"{_load(machine.get('loadavg_at_end'))} at the end (other processes share the cores).")


def _load(values: Any) -> str:
    return "-" if not values else "/".join(f"{v:.1f}" for v in values)


def markdown(results: dict[str, Any]) -> str:
    parts = [f"# qpredund bench{' --quick' if results.get('quick') else ''}",
             machine_line(results["machine"])]
    for key, error in results.get("errors", {}).items():
        parts.append(f"**Section {key} failed:** {error}")
    steps = results.get("step_time")
    if steps and "error" not in steps:
        s = steps["stats"]
        seq = steps["sequence"]
        parts.append(
            f"## 1. Step time, 7-DoF control loop ({seq['name']}, {steps['timed_steps']} timed "
            f"steps after {steps['warmup_steps']} warm-up; a bound active in "
            f"{100 * seq['bound_active_fraction']:.0f}% of the steps)")
        parts.append(_table(("method", "median", "p99", "max"),
                            ((name, _us(v["median_us"]), _us(v["p99_us"]), _us(v["max_us"]))
                             for name, v in s.items())))
        rows: list[tuple[Any, ...]] = []  # table rows, of each table's width
        for record in steps["targets"]:
            method, baseline = record["what"].split(" <= ")[0], record["what"].split("x ")[1].split(" (")[0]
            with_problem = steps["ratios"].get(f"{method}+problem/{baseline}")
            rows.append((record["what"], _x(record["ratio"]), _x(with_problem), _met(record)))
        parts.append(_table(("target", "ratio (median)", "incl. Problem()", "status"), rows))
        settings = steps.get("baseline_settings", {})
        parts.append("Hand-written calls: cost (3) formed with numpy, then `qpsolvers.solve_qp` with "
                     "the controller's accuracy: " + "; ".join(
                         f"{name}: " + ", ".join(f"{k}={v}" for k, v in options.items())
                         for name, options in settings.items()) + ".")
        agreement = steps["max_relative_difference"]
        parts.append("Agreement (max relative difference): " + "; ".join(
            f"{k}: {v:.1e}" if v is not None else f"{k}: -" for k, v in agreement.items()))
    pink = results.get("pink")
    if pink and "error" not in pink:
        parts.append("## 2. Pink on the bundled Panda (same job, same solver)")
        if "skipped" in pink:
            parts.append(f"Skipped: {pink['skipped']}")
        else:
            parts.append(_table(("method", "median", "p99"),
                                ((n, _us(v["median_us"]), _us(v["p99_us"]))
                                 for n, v in pink["stats"].items())))
            parts.append(_table(("target", "ratio (median)", "status", "max rel. difference"),
                                ((r["what"], _x(r["ratio"]), _met(r),
                                  _fmt(list(pink["max_relative_difference"].values())[i]))
                                 for i, r in enumerate(pink["targets"]))))
            parts.append(f"Fairness: {pink['fairness']}")
    scaling = results.get("scaling")
    if scaling and "error" not in scaling:
        names = list(scaling["sizes"][0]["stats"])
        parts.append("## 3. Scaling with DoF (planar arms; median step time)")
        parts.append(_table(["DoF"] + names,
                            ([size["dof"]] + [_us(size["stats"][n]["median_us"]) for n in names]
                             for size in scaling["sizes"])))
    alone = results.get("handler")
    if alone and "error" not in alone:
        parts.append("## 4a. The request handler in process")
        parts.append(handler_table(alone))
        parts.append(_table(("target", "ratio", "status"),
                            ((r["what"], _x(r["ratio"]), _met(r)) for r in alone["targets"])))
    rt = results.get("round_trip")
    if rt and "error" not in rt:
        parts.append("## 4. Round trip through `qpredund serve` (7-DoF raw request, TCP loopback)")
        if "skipped" in rt:
            parts.append(f"Skipped: {rt['skipped']}")
        else:
            rows = [(n, _us(v["median_us"]), _us(v["p99_us"]), _us(v["max_us"]),
                     _x(rt["ratios"].get(f"{n} p50 / echo p50")))
                    for n, v in rt["stats"].items()]
            rust = rt.get("rust", {})
            if "p50_us" in rust:
                rows.append(("rust-client/serve", _us(rust["p50_us"]), _us(rust["p99_us"]),
                             _us(rust["max_us"]), _x(rt["ratios"].get("rust-client/serve p50 / echo p50"))))
            elif "skipped" in rust:
                rows.append(("rust-client/serve", "-", "-", "-", f"skipped: {rust['skipped']}"))
            parts.append(_table(("path", "p50", "p99", "max", "p50 / echo p50"), rows))
            parts.append(_table(("target", "ratio", "status"),
                                ((r["what"], _x(r["ratio"]), _met(r)) for r in rt["targets"])))
            handler = rt.get("handler_in_process")
            if rt.get("server_solve_time_us"):
                parts.append(f"Server side: Controller.solve (reported in the replies) median "
                             f"{_us(rt['server_solve_time_us']['median_us'])}.")
            if handler:
                parts.append(handler_table(handler))
            through = rt["throughput"]
            rows = [(row["clients"], f"{row['serve']['requests_per_s']:.0f}",
                     f"{row['serve-workers']['requests_per_s']:.0f}",
                     f"{row['echo']['requests_per_s']:.0f}",
                     row["serve"]["errors"] + row["serve-workers"]["errors"])
                    for row in through["rows"]]
            parts.append(_table(("clients", "serve req/s", "serve-workers req/s", "echo req/s",
                                 "errors"), rows))
            hol = rt.get("head_of_line")
            if hol:
                parts.append("A 7-DoF client beside a slow request looping on the same key:")
                parts.append(_table(
                    ("server", "fast alone p50", "p99", "beside slow p50", "p99",
                     "fast replies per slow request", "slow p50"),
                    ((name, _us(h["fast_alone_us"]["median_us"]), _us(h["fast_alone_us"]["p99_us"]),
                      _us(h["fast_beside_slow_us"]["median_us"]),
                      _us(h["fast_beside_slow_us"]["p99_us"]), f"{h['fast_per_slow_request']:.1f}",
                      _us(h["slow"]["p50_us"])) for name, h in hol.items())))
            loops = rt.get("rust", {}).get("control_loop")
            if loops:
                parts.append("The Rust client's model-mode control loop on the Panda "
                             f"({loops['serve'][0].get('steps', '-')} steps):")
                parts.append(_table(("server", "rate", "late", "p50", "p99"), (
                    (name, f"{r['rate_hz']:g} Hz", r.get("late", r.get("error", "-")),
                     _us(r["p50_us"]) if "p50_us" in r else "-",
                     _us(r["p99_us"]) if "p99_us" in r else "-")
                    for name, records in loops.items() for r in records)))
    stages = results.get("stages")
    if stages and "error" not in stages:
        pinned = stages.get("pinned")
        parts.append("## 4b. Where a round trip goes (7-DoF raw request, bare querier, "
                     + (f"servers on CPU {pinned['servers_cpu']}, client on CPU "
                        f"{pinned['client_cpu']})" if pinned else "unpinned)"))
        stage_names = ("rtt", "in", "hand-over", "handler", "reply", "out", "final")
        parts.append(_table(("path", *stage_names, "rtt p99"), (
            [path, *(_us(stages[path].get(n)) if n in stages[path] else "-" for n in stage_names),
             _us(stages[path]["rtt_p99"])] for path in ("serve", "echo"))))
        parts.append(f"Handler CPU time in the server: {_us(stages['serve']['handler_cpu'])}; "
                     "in process: " + ", ".join(f"{name} {_us(v['median_us'])}"
                                              for name, v in stages["handler_idle"].items()) + ".")
    control = results.get("control")
    if control and "error" not in control and "skipped" not in control:
        parts.append("## 4c. The Rust client's model-mode control loop on the Panda")
        parts.append(_table(("server", "rate", "late", "p50", "p99"), (
            (name, f"{r['rate_hz']:g} Hz", r.get("late", r.get("error", "-")),
             _us(r["p50_us"]) if "p50_us" in r else "-",
             _us(r["p99_us"]) if "p99_us" in r else "-")
            for name, records in control["control_loop"].items() for r in records)))
    memory = results.get("memory")
    if memory and "error" not in memory:
        parts.append("## 5. Memory of a server with warm client sessions")
        if "skipped" in memory:
            parts.append(f"Skipped: {memory['skipped']}")
        else:
            parts.append(_table(("state", "RSS"), (
                ("ready", f"{memory['rss_ready_mib']:.1f} MiB"),
                ("after one solve", f"{memory['rss_after_first_solve_mib']:.1f} MiB"),
                (f"{memory['sessions']} warm sessions", f"{memory['rss_with_sessions_mib']:.1f} MiB"),
                ("per session", f"{memory['per_session_kib']:.0f} KiB"))))
    cloud = results.get("pointcloud")
    if cloud and "error" not in cloud:
        parts.append(f"## 6. Point-cloud queries ({cloud['points']} points, "
                     f"{cloud['postures']} Panda postures)")
        kd, octree = cloud["kdtree"], cloud.get("octree", {})
        rows = [("k-d tree (exact balls)", _us(kd["build_us"]), _us(kd["segment_query_us"]),
                 _us(kd["point_query_us"]), _us(kd["step_us"]))]
        if "error" not in octree:
            rows.append((f"coal octree ({octree['resolution_m'] * 100:g} cm voxels)",
                         _us(octree["build_us"]), _us(octree["segment_query_us"]), "-",
                         _us(octree["step_us"]) + " (segments only)"))
        parts.append(_table(("index", "build", "segment query", "point query",
                             f"control step ({cloud['segments_per_step']} segments + "
                             f"{cloud['control_points_per_step']} points)"), rows))
        parts.append(f"k-d tree, the same number of points filling the canopy's volume: "
                     f"{_us(kd['worst_volume_step_us'])} per step.")
    restarts = results.get("restarts")
    if restarts and "error" not in restarts:
        parts.append(f"## 7. Restarts: the gap in answers of a {restarts['period_ms']:.0f} ms "
                     f"control loop while the replica answering it goes ({restarts['rounds']} "
                     f"round(s); query timeout {restarts['query_timeout_s']:g} s)")
        rows = [(topology, event, "no answer" if row["longest_gap_ms"] is None
                 else f"{row['longest_gap_ms']:.0f} ms", row["unanswered"],
                 sum(run["answered"] for run in row["runs"]))
                for topology, events in restarts.items() if isinstance(events, dict)
                for event, row in events.items()]
        parts.append(_table(("topology", "event", "longest gap", "unanswered", "answered"), rows))
    harvest = results.get("harvest")
    if harvest and "error" not in harvest:
        parts.append(f"## 8. harvest_panda constrained step ({harvest['steps']} steps, the same "
                     f"sequence for every method, interleaved)")
        rows = []
        for name, v in harvest["stats"].items():
            info = harvest["summary"][name]
            gap = info.get("max_task_scale_gap_vs_lp")
            rows.append((name, _us(v["mean_us"]), _us(v["median_us"]), _us(v["p99_us"]),
                         _us(v["max_us"]), info["unanswered_steps"], info["scaled_steps"],
                         info["lp_vertex_steps"], info["relaxed_steps"],
                         "-" if gap is None else f"{gap:.1e}"))
        parts.append(_table(("method", "mean", "median", "p99", "max", "unanswered", "scaled",
                             "LP vertex", "accel. relaxed", "max |s - s*|"), rows))
    targets = results.get("targets", [])
    if targets:
        parts.append("## Targets")
        parts.append(_table(("target", "ratio", "status"),
                            ((t["what"], _x(t["ratio"]), _met(t)) for t in targets)))
    return "\n\n".join(parts) + "\n"


def handler_table(handler: dict[str, Any]) -> str:
    """The in-process handler's stages (benchmark 4a)."""
    return ("The request handler in process (7-DoF request, no Zenoh; solver "
            f"{handler.get('solver', '?')}), whole and stage by stage:\n\n"
            + _table(("stage", "p50", "p99"), ((name, _us(v["median_us"]), _us(v["p99_us"]))
                                               for name, v in handler["stats"].items())))


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.1e}"


def plots(results: dict[str, Any], out_dir: str) -> list[str]:
    """Write the plots into ``out_dir``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .scaling import plot as scaling_plot

    os.makedirs(out_dir, exist_ok=True)
    written = []
    if results.get("scaling") and "sizes" in results["scaling"]:
        path = os.path.join(out_dir, "scaling.png")
        scaling_plot(results["scaling"], path)
        written.append(path)
    bars: list[tuple[str, float, float]] = []
    for section in ("step_time", "pink"):
        data = results.get(section)
        if data and "stats" in data:
            prefix = "" if section == "step_time" else "Pink job: "
            bars += [(prefix + name, v["median_us"], v["p99_us"]) for name, v in data["stats"].items()]
    if bars:
        path = os.path.join(out_dir, "step_time.png")
        figure, axis = plt.subplots(figsize=(8.0, 0.38 * len(bars) + 1.4), dpi=120)
        labels = [b[0] for b in bars][::-1]
        medians = [b[1] for b in bars][::-1]
        p99s = [b[2] for b in bars][::-1]
        axis.barh(labels, p99s, color="#c8d7ea", label="p99")
        axis.barh(labels, medians, color="#2f6db5", label="median")
        axis.set_xscale("log")
        axis.set_xlabel("step time, µs (log)")
        axis.set_title("7-DoF step time: qpredund against the hand-written peers")
        axis.legend(loc="lower right", fontsize=8)
        axis.tick_params(axis="y", labelsize=7)
        axis.grid(True, axis="x", which="both", alpha=0.3)
        figure.tight_layout()
        figure.savefig(path)
        plt.close(figure)
        written.append(path)
    return written
