#!/usr/bin/env python3
"""Every bundled scene's QP runs, kinematic and MuJoCo side by side (issue 26): the README table.

    PYTHONPATH=. python tools/mujoco_side_by_side.py [--json FILE] [--only LABEL ...]

The runs of ``qpredund scenes`` (the QP with limits only, with DAQP; with the collision rows, with
DAQP and ProxSuite), each once with ``--engine kinematic`` and once with ``--engine mujoco``
(default options). Prints one Markdown row per run: the kinematic engine's rigid contacts and
smallest rigid clearance (the link model), its largest impact speed and the end's distance to the
target; MuJoCo's rigid contact steps, its smallest distance to a rigid obstacle (the arm's
collision shapes), its largest impact speed on a flexible obstacle, the end's distance to the
target, the joint velocity tracking (max / RMS) and the torque-saturated control steps; and the
"Done when" misses of each engine (``qpredund.experiments.scenes.done_when_misses``). A scene MuJoCo cannot run
says why in its row.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from qpredund.errors import InvalidScenario
from qpredund.result import Method
from qpredund.experiments.scenes import bundled_scenes, done_when_misses, run_scene, scene_rows, scene_runs
from qpredund.simulation import make_plant


def _mm(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e3:.1f}"


def _speed(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", metavar="FILE", help="also write every row as JSON")
    parser.add_argument("--only", nargs="+", metavar="LABEL", help="scene labels to run")
    args = parser.parse_args()
    scenes = bundled_scenes()
    if args.only:
        scenes = [(label, s) for label, s in scenes if label in args.only]
    print("| scene | run | solver | kin. rigid contacts | kin. min rigid clear. mm | kin. max impact m/s "
          "| kin. to target mm | MuJoCo rigid contact steps | MuJoCo min rigid dist. mm | MuJoCo max "
          "impact m/s | MuJoCo to target mm | MuJoCo tracking max / RMS rad/s | saturated steps "
          "| kinematic misses | MuJoCo misses |")
    print("|---" * 15 + "|")
    everything = []
    for label, scenario in scenes:
        runs = [r for r in scene_runs(scenario) if r.method is Method.QP]
        started = time.monotonic()
        kinematic = scene_rows(run_scene(scenario, runs))
        try:
            make_plant(scenario, "mujoco")
        except InvalidScenario as exc:
            for row in kinematic:
                misses = done_when_misses(row)
                print(f"| {label} | {row['run']} | {row['solver'].removeprefix('SOLVER_').lower()} "
                      f"| {row['rigid_contacts']} | {_mm(row['min_rigid_clearance_m'])} "
                      f"| {_speed(row['max_impact_speed_mps'])} "
                      f"| {row['final_target_error_m'] * 1e3:.3f} | not run: {exc} |||||| "
                      f"{'; '.join(misses) or '-'} | - |")
                everything.append({"scene": label, "kinematic": row, "mujoco": None,
                                   "mujoco_refused": str(exc)})
            sys.stdout.flush()
            continue
        physical = scene_rows(run_scene(scenario, runs, engine="mujoco"))
        for row, other in zip(kinematic, physical):
            p = other["physics"]
            print(f"| {label} | {row['run']} | {row['solver'].removeprefix('SOLVER_').lower()} "
                  f"| {row['rigid_contacts']} | {_mm(row['min_rigid_clearance_m'])} "
                  f"| {_speed(row['max_impact_speed_mps'])} "
                  f"| {row['final_target_error_m'] * 1e3:.3f} | {p['rigid_contact_steps']} "
                  f"| {_mm(p['min_rigid_distance_m'])} | {_speed(p['max_flexible_impact_speed_mps'])} "
                  f"| {other['final_target_error_m'] * 1e3:.3f} "
                  f"| {p['max_tracking_error_rad_s']:.3f} / {p['rms_tracking_error_rad_s']:.4f} "
                  f"| {p['saturated_steps']} | {'; '.join(done_when_misses(row)) or '-'} "
                  f"| {'; '.join(done_when_misses(other)) or '-'} |")
            everything.append({"scene": label, "kinematic": row, "mujoco": other})
        print(f"<!-- {label}: {time.monotonic() - started:.0f} s -->")
        sys.stdout.flush()
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(everything, handle, indent=1, allow_nan=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
