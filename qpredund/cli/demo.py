"""``qpredund demo`` (``make demo``): the main job end to end, through the service.

1. starts ``qpredund serve`` in the background on a free loopback port (scouting off), with
   ``--config FILE`` when given (to serve your own robot: ``--robot`` names one of its
   ``[[robots]]``, ``--scenario`` a scenario on that robot);
2. runs the paper scenario through it in model mode (:func:`qpredund.service.remote.simulate_remote`):
   every method of ``qpredund compare`` at the nominal reference magnitude, and Eq. (21) (the
   closed form) against the bounded QP (OSQP, ProxSuite) at the sweep's largest magnitude
   (Fig. 7d), where the velocity limits bind;
3. prints the comparison tables (those of ``qpredund compare``), checks each run against the same
   run simulated locally (largest joint-position gap), and writes each run's trace (JSON and CSV)
   under ``--out``;
4. writes the paper's figures with ``qpredund figures --out <out>/figures`` (when that command is
   installed);
5. stops the server through its PID and checks that it exited cleanly.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo", help="end to end: serve, run the paper scenario through the server, compare, "
                     "write figures",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    parser.add_argument("--scenario", default="paper", help="built-in name or TOML file")
    parser.add_argument("--robot", default="planar3", help="served robot the scenario runs on")
    parser.add_argument("--config", metavar="FILE",
                        help="the server's configuration (`qpredund serve --config`), e.g. one "
                             "that serves your robot; default: planar3 and panda")
    parser.add_argument("--no-figures", action="store_true", help="skip `qpredund figures`")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import importlib.util
    import subprocess
    import sys
    import time
    from pathlib import Path

    import numpy as np

    from ..client import Client
    from ..compare import RUNS
    from ..scenario import load_scenario
    from ..service.process import start_server
    from ..service.remote import check_robot, compare_table, simulate_remote
    from ..simulation import simulate

    from ..errors import InvalidScenario
    from ..service import ServeConfig, load_config

    scenario = load_scenario(args.scenario)
    # the served robots are known before the server starts: an unknown --robot is a usage error
    config = load_config(args.config) if args.config else ServeConfig()
    served = [entry.name for entry in config.robots]
    if args.robot not in served:
        where = f"--config {args.config}" if args.config else "the default configuration"
        raise InvalidScenario(
            f"--robot: {args.robot!r} is not served by {where} (served: {', '.join(served)}; "
            f"give --config FILE with a [[robots]] table named {args.robot!r})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    everything = [(m.value, s.value if s else None) for m, s in RUNS]  # compare's six runs
    runs = (("closed-form", None), ("qp", "osqp"), ("qp", "proxsuite"))
    # the nominal scenario, and its largest swept reference magnitude (Fig. 7d) when it has one:
    # there the velocity limits bind, which Eq. (21) cannot respect and the QP does
    variants = [(f"{scenario.name}", scenario, everything)]
    sweep = scenario.sweep()
    if sweep:
        label, magnitude, strongest = max(sweep, key=lambda item: item[1])
        variants.append((f"{scenario.name}, reference magnitude {label} = {magnitude:g} m/s",
                         strongest, runs))
    tables: dict[str, list] = {}

    started = time.monotonic()
    print("demo: starting qpredund serve on a free loopback port ...", flush=True)
    server = start_server(config=args.config)
    try:
        print(f"demo: server pid {server.pid} ready on {server.endpoint}", flush=True)
        with Client(connect=[server.endpoint], timeout=5.0) as client:
            info = check_robot(client, args.robot, scenario)
            print(f"demo: {scenario.name!r} ({scenario.steps} steps of {scenario.dt * 1e3:g} ms) "
                  f"on the served robot {info.name!r} ({info.dof} DoF), model mode", flush=True)
            for title, variant, methods in variants:
                for method, solver in methods:
                    trace = simulate_remote(client, args.robot, variant, method, solver,
                                            client_id=f"demo-{method}-{solver or ''}")
                    tables.setdefault(title, []).append(trace)
                    suffix = "" if variant is scenario else f"_m{variant.reference_magnitude:g}"
                    stem = out / f"{scenario.name}{suffix}_{trace.label}"
                    trace.write_json(stem.with_suffix(".json"))
                    trace.write_csv(stem.with_suffix(".csv"))
    finally:
        code = server.stop()
    for title, traces in tables.items():
        print(f"\n{title}: through the server (the mean step includes the round trip)")
        print(compare_table(traces))
        width = max(len(trace.label) for trace in traces)
        for trace in traces:
            variant = next(v for t, v, _ in variants if t == title)
            local = simulate(variant, trace.method, trace.solver, progress=False)
            gap = float(np.max(np.abs(local.q - trace.q)))
            verdict = "; ".join(trace.trouble()) or "tracks the path, no contact, within the limits"
            print(f"  {trace.label:{width}s}  {verdict}  (max |q| gap to the local run: {gap:.1e} rad)")
    print(f"\ndemo: traces written to {out}/ ; server stopped (exit code {code})")

    status = 0 if code == 0 else 1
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
