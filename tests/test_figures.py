"""``qpredund figures`` writes the paper's Figs. 2-7 as PNG; the plotting helpers on edge cases."""

from __future__ import annotations

import io
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from qpredund.cli import main
from qpredund.scenario import load_scenario, parse_scenario

PAPER_TOML = Path(__file__).resolve().parents[1] / "qpredund" / "scenarios" / "paper.toml"
PNG = b"\x89PNG\r\n\x1a\n"


def coarse_paper(tmp_path: Path) -> Path:
    """The paper scenario at dt = 50 ms (5x fewer steps), to keep the test fast."""
    text = PAPER_TOML.read_text().replace("dt = 0.01 ", "dt = 0.05 ")
    assert "dt = 0.05" in text
    path = tmp_path / "coarse.toml"
    path.write_text(text)
    return path


def run_cli(*argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def test_cli_figures_writes_fig2_to_fig7(tmp_path):
    out = tmp_path / "figs"
    code, stdout, stderr = run_cli("figures", "--scenario", str(coarse_paper(tmp_path)),
                                   "--out", str(out))
    assert code == 0, stderr
    written = {Path(line).name for line in stdout.split()}
    for number in range(2, 8):
        matches = sorted(out.glob(f"fig{number}*.png"))
        assert matches, f"no fig{number}*.png"
        for path in matches:
            assert path.read_bytes()[:8] == PNG and path.stat().st_size > 10_000
            assert path.name in written
    assert {"fig2_closed_form.png", "fig3_closed_form_particular.png", "fig4_moore_penrose.png",
            "fig5_moore_penrose_particular.png", "fig6_joint_velocities.png",
            "fig7_reference_magnitudes.png"} <= written


def test_cli_figures_errors(tmp_path):
    code, _, stderr = run_cli("figures", "--scenario", "nope", "--out", str(tmp_path))
    assert code == 2 and "unknown built-in" in stderr
    code, _, stderr = run_cli("figures", "--scenario", "harvest", "--out", str(tmp_path))
    assert code == 2 and "need a [sweep]" in stderr


def test_trace_figures_with_contacts_capsules_and_flexible_obstacles(tmp_path):
    from qpredund.experiments.figures import trace_figures
    from qpredund.simulation import simulate

    scenario = parse_scenario({
        "duration": 0.5, "dt": 0.05, "tracking_gain": 5.0,
        "robot": {"kind": "planar", "link_lengths": [1.0, 1.0, 1.0]},
        "initial": {"q0_deg": [180.0, -90.0, 0.0]},
        "path": {"waypoints": [[-1.0, 2.0], [-0.9, 2.0]]},
        "obstacles": [
            {"kind": "capsule", "id": "limb", "a": [-1.2, 0.5], "b": [-0.8, 0.5], "radius": 0.03},
            {"kind": "circle", "id": "leaf", "center": [-0.5, 1.5], "radius": 0.1,
             "flexible": True, "max_impact_speed": 0.1},
        ],
    }, default_name="edge")
    trace = simulate(scenario, "moore-penrose-particular")
    assert trace.collided  # the capsule crosses link 2 from the start
    written = trace_figures(trace, scenario, tmp_path)
    assert [p.name for p in written] == ["arm.png", "timeseries.png"]
    for path in written:
        assert path.read_bytes()[:8] == PNG


def test_builtin_paper_has_the_fig6_fig7_family():
    scenario = load_scenario("paper")
    assert len(scenario.sweep()) == 4
    assert load_scenario("harvest").sweep() == []
