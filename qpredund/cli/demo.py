"""``qpredund demo`` (``make demo``): the main job end to end, through the service.

1. starts ``qpredund serve`` in the background on a free loopback port (scouting off), with
   ``--config FILE`` when given (to serve your own robot: ``--robot`` names one of its
   ``[[robots]]``, ``--scenario`` a scenario on that robot; ``--scene`` then runs only when the file
   serves a robot under the scene's name);
2. runs the paper scenario through it in model mode (:func:`qpredund.remote.simulate_remote`):
   every method of ``qpredund compare`` at the nominal reference magnitude, and Eq. (21) (the
   closed form) against the bounded QP (OSQP, ProxSuite) at the sweep's largest magnitude
   (Fig. 7d), where the velocity limits bind; with the default scenario also every method on
   ``paper_contrast`` (issue 13: the branch placed where the reference-free motions go);
3. prints the comparison tables (those of ``qpredund compare``), checks each run against the same
   run simulated locally (largest joint-position gap), and writes each run's trace (JSON and CSV)
   under ``--out``;
3b. runs ``--scene`` (default ``harvest_panda``: the Panda in a canopy) through the same server,
   whole: obstacles, server-side references and constraints travel in every request
   (Eq. (21) and the constrained QP with OSQP; ProxSuite's scaled steps are ~4x slower there, so it
   is left to ``qpredund compare``), and checks it against the local run the same way;
3c. runs the scene's constrained QP (DAQP) once more with MuJoCo as the arm
   (``--engine mujoco``: the arm's collision shapes and torque limits, the same controller step)
   and prints MuJoCo's contacts, distances, impact speeds and joint velocity tracking, with the
   line that replays its trace in the viewer; without the extra ``qpredund[mujoco]`` it says how
   to add it (``--no-mujoco`` skips this);
4. writes the paper's figures with ``qpredund figures --out <out>/figures`` (when that command is
   installed);
5. stops the server through its PID and checks that it exited cleanly.

With the viewer extra installed (and unless ``--no-viewer``), the server publishes its step states
and ``qpredund view --connect`` shows the runs live: the demo prints the page's URL (open it while
the runs go on; the demo needs no browser) and stops the viewer at the end.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..scenario import Scenario


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo", help="end to end: serve, run the paper scenario through the server, compare, "
                     "write figures",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    parser.add_argument("--scenario", default="paper", help="built-in name or TOML file")
    parser.add_argument("--robot", default="planar3", help="served robot the scenario runs on")
    parser.add_argument("--config", metavar="FILE",
                        help="run the server with this configuration (`qpredund serve --config`),"
                             " e.g. one that serves your robot; --robot names one of its robots")
    parser.add_argument("--scene", default="harvest_panda",
                        help="a scene run whole through the server after the scenario (obstacles, "
                             "server-side references, constraints); 'none' skips it")
    parser.add_argument("--no-figures", action="store_true", help="skip `qpredund figures`")
    parser.add_argument("--no-mujoco", action="store_true",
                        help="skip the scene's run in MuJoCo (the extra qpredund[mujoco])")
    parser.add_argument("--no-viewer", action="store_true", help="do not start the live viewer")
    parser.add_argument("--viewer-port", type=int, default=8080,
                        help="the live viewer's port (default 8080; a free one if busy)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import importlib.util
    import subprocess
    import sys
    import time
    from pathlib import Path

    import numpy as np

    from ..client import Client
    from ..errors import InvalidScenario
    from ..experiments.compare import RUNS, compare_table
    from ..remote import check_robot, serve_config_text, simulate_remote
    from ..scenario import load_scenario
    from ..service import load_config
    from ..service.config import default_robots
    from ..service.process import start_server
    from ..simulation import simulate

    scenario = load_scenario(args.scenario)
    # the served robots are known before the server starts: an unknown --robot is a usage error
    user_config = load_config(args.config) if args.config else None
    served = [entry.name for entry in (user_config.robots if user_config else default_robots())]
    if args.robot not in served:
        where = f"--config {args.config}" if args.config else "the default configuration"
        raise InvalidScenario(
            f"--robot: {args.robot!r} is not served by {where} (served: {', '.join(served)}; "
            f"give --config FILE with a [[robots]] table named {args.robot!r})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    everything = [(m.value, s.value if s else None) for m, s in RUNS]  # compare's six runs
    runs = (("closed-form", None), ("qp", "daqp"), ("qp", "proxsuite"))
    # the nominal scenario, and its largest swept reference magnitude (Fig. 7d) when it has one:
    # there the velocity limits bind, which Eq. (21) cannot respect and the QP does
    # (title, scenario, the (method, solver) runs, the served robot)
    variants: list[tuple[str, Scenario, Sequence[tuple[str, str | None]], str]] = [
        (f"{scenario.name}", scenario, everything, args.robot)]
    sweep = scenario.sweep()
    if sweep:
        label, magnitude, strongest = max(sweep, key=lambda item: item[1])
        variants.append((f"{scenario.name}, reference magnitude {label} = {magnitude:g} m/s",
                         strongest, runs, args.robot))
    if args.scenario == "paper":
        # the paper's contrast next to the nominal scene: the same arm, start and path, the
        # branch where the reference-free runs (Figs. 3, 5) go
        contrast = load_scenario("paper_contrast")
        variants.append((f"{contrast.name} (the branch where the reference-free runs go)",
                         contrast, everything, args.robot))
    # the scene runs on its own robot, served under the scene's name next to the default robots
    config = out / "serve.toml"
    scenes = {}
    if args.scene != "none":
        scene = load_scenario(args.scene)
        if user_config is None or scene.name in served:
            scenes[scene.name] = scene
            variants.append((f"{scene.name}, whole through the server (obstacles, server-side "
                             f"references, constraints)", scene, runs[:2], scene.name))
        else:
            print(f"demo: --scene {scene.name}: skipped, --config {args.config} serves no robot "
                  f"named {scene.name!r} (--scene none silences this)", flush=True)
    if user_config is None:
        config.write_text(serve_config_text(scenes, [{"name": e.name, **e.spec}
                                                     for e in default_robots()]))
    else:  # the user's file as it is (its relative URDF paths resolve against its folder)
        config = Path(args.config)
    tables: dict[str, list] = {}

    started = time.monotonic()
    print("demo: starting qpredund serve on a free loopback port ...", flush=True)
    live = not args.no_viewer and importlib.util.find_spec("viser") is not None
    server = start_server(*(("--publish-state",) if live else ()), config=config)
    viewer = None
    try:
        print(f"demo: server pid {server.pid} ready on {server.endpoint}", flush=True)
        if live:
            shown = next(iter(scenes.values()), None)   # the scene if any, else the scenario
            viewer = start_live_viewer(server.endpoint, str(shown.source_path) if shown
                                       else args.scenario, shown.name if shown else args.robot,
                                       args.viewer_port)
        with Client(connect=[server.endpoint], timeout=5.0) as client:
            for title, variant, methods, robot in variants:
                info = check_robot(client, robot, variant)
                print(f"demo: {variant.name!r} ({variant.steps} steps of {variant.dt * 1e3:g} ms) "
                      f"on the served robot {info.name!r} ({info.dof} DoF), model mode",
                      flush=True)
                for method, solver in methods:
                    trace = simulate_remote(client, robot, variant, method, solver,
                                            client_id=f"demo-{variant.name}-{method}-{solver or ''}")
                    tables.setdefault(title, []).append(trace)
                    suffix = ("" if variant.reference_magnitude is None or variant is scenario
                              else f"_m{variant.reference_magnitude:g}")
                    stem = out / f"{variant.name}{suffix}_{trace.label}"
                    trace.write_json(stem.with_suffix(".json"))
                    trace.write_csv(stem.with_suffix(".csv"))
    finally:
        if viewer is not None:
            viewer.terminate()
            viewer.wait(10)
        code = server.stop()
    for title, traces in tables.items():
        print(f"\n{title}: through the server (the mean step includes the round trip)")
        print(compare_table(traces))
        width = max(len(trace.label) for trace in traces)
        for trace in traces:
            variant = next(v for t, v, _, _ in variants if t == title)
            local = simulate(variant, trace.method, trace.solver, progress=False)
            gap = float(np.max(np.abs(local.q - trace.q)))
            verdict = "; ".join(trace.trouble()) or "tracks the path, no contact, within the limits"
            print(f"  {trace.label:{width}s}  {verdict}  (max |q| gap to the local run: {gap:.1e} rad)")
    print(f"\ndemo: traces written to {out}/ ; server stopped (exit code {code})")
    if live:
        print(f"demo: replay one in the browser: qpredund view --trace {stem}.json --play")

    status = 0 if code == 0 else 1
    if not args.no_mujoco:
        for scene in scenes.values():
            physics_demo(scene, out)
    if args.no_figures:
        pass
    elif importlib.util.find_spec("qpredund.cli.figures") is None:
        print("demo: `qpredund figures` is not installed yet; figures skipped")
    else:
        figures = out / "figures"
        print(f"demo: writing the paper's figures to {figures}/ ...", flush=True)
        done = subprocess.run([sys.executable, "-m", "qpredund", "figures", "--out", str(figures)],
                              timeout=600)
        if done.returncode != 0:
            print(f"demo: `qpredund figures` failed (exit code {done.returncode})")
            status = 1
        else:
            names = sorted(p.name for p in figures.glob("*.png"))
            print(f"demo: {len(names)} figures: {', '.join(names)}")
    print(f"demo: done in {time.monotonic() - started:.1f} s")
    return status


def physics_demo(scene: Scenario, out) -> None:
    """The scene's constrained QP (DAQP) with MuJoCo as the arm: its physics table, its trace
    written under ``out``; or how to install the extra, or why the scene cannot run there."""
    import importlib.util

    from ..errors import InvalidScenario
    from ..experiments.compare import format_physics_rows
    from ..experiments.rows import row
    from ..sim.mujoco_engine import EXTRA
    from ..simulation import simulate

    if importlib.util.find_spec("mujoco") is None:
        print(f"\ndemo: the scene in MuJoCo (physics, the arm's collision shapes and torque "
              f"limits) needs the extra: {EXTRA}, then `qpredund simulate --engine mujoco "
              f"--scenario {scene.name} --method qp --out DIR`")
        return
    print(f"\ndemo: {scene.name} in MuJoCo: the constrained QP (DAQP), the same controller step, "
          f"the arm in physics ...", flush=True)
    try:
        trace = simulate(scene, "qp", "daqp", progress=False, engine="mujoco")
    except InvalidScenario as exc:
        print(f"demo: not run in MuJoCo: {exc}")
        return
    path = trace.write_json(out / f"{scene.name}_mujoco_{trace.label}.json")
    print(format_physics_rows([row(trace)]))
    verdict = "; ".join(trace.trouble()) or "no trouble"
    print(f"demo: MuJoCo run: {verdict}\ndemo: replay it: qpredund view --trace {path} --play")


def start_live_viewer(endpoint: str, scenario: str, robot: str, port: int):
    """``qpredund view --connect ENDPOINT`` on ``port`` (a free one if busy); prints its URL.
    The process, or None when it did not start (the demo goes on without it)."""
    from ..service.process import free_port
    from ..viewer import spawn_viewer

    for chosen in (port, free_port()):
        process, url = spawn_viewer(["--connect", endpoint, "--scenario", scenario, "--robot",
                                     robot, "--port", str(chosen), "--duration", "3600"])
        if url is not None:
            print(f"demo: live viewer at {url} (pid {process.pid}): {scenario} on {robot}",
                  flush=True)
            return process
        process.terminate()
        process.wait(10)
    print("demo: the live viewer did not start; going on without it", flush=True)
    return None
