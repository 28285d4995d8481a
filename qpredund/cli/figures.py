"""``qpredund figures``: the paper's Figs. 2-7 again, as PNG files."""

from __future__ import annotations

import argparse

from .options import add_scenario_arguments, output_directory

DESCRIPTION = """\
Simulate the scenario (default: paper) and write to DIR:
  fig2_closed_form.png               Eq. (21)                        (paper Fig. 2)
  fig3_closed_form_particular.png    J+ Xd_n                         (paper Fig. 3)
  fig4_moore_penrose.png             J* Xd_n + (I - J* J) W^-1 S2    (paper Fig. 4)
  fig5_moore_penrose_particular.png  J* Xd_n                         (paper Fig. 5)
  fig6_joint_velocities.png          qd(t), Eq. (21), magnitudes a-d (paper Fig. 6)
  fig6b_joint_velocities_qp.png      the same with the bounded QP
  fig7_reference_magnitudes.png      configurations, Eq. (21), a-d   (paper Fig. 7)
  fig7b_reference_magnitudes_qp.png  the same with the bounded QP
  fig7c_reference_magnitudes_qp_constrained.png  the same with the QP and collision constraints
Figs. 2-5 are stroboscopic arm configurations with the obstacles, the end-effector path and the
contacts. Figs. 6-7 need a [sweep] in the scenario. `--scenario paper_contrast` draws them for
the scene whose branch lies where the reference-free runs go (issue 13).
A scenario with a [constraints] table (e.g. harvest_panda) is a constraint scene instead:
  scene_sweep.png                    the arm's sweep (3-D for spatial arms) for Eq. (21), the QP
                                     with limits and the QP with collision constraints
  scene_margins.png                  rigid clearance, flexible impact speed, tracking over time
Exit codes: 0 done, 2 invalid scenario or arguments."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "figures", help="write the paper's Figs. 2-7 as PNG", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    add_scenario_arguments(parser, variants=False)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from ..errors import InvalidScenario
    from ..experiments.figures import paper_figures
    from ..scenario import load_scenario

    try:
        scenario = load_scenario(args.scenario)
    except InvalidScenario as exc:
        print(f"qpredund figures: {exc}", file=sys.stderr)
        return 2
    out = output_directory(args.out, "figures")
    if out is None:
        return 2
    try:
        if scenario.constraints is not None:
            from ..experiments.scene_figures import scene_figures
            written = scene_figures(scenario, out)
        else:
            written = paper_figures(scenario, out)
    except InvalidScenario as exc:
        print(f"qpredund figures: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    return 0
