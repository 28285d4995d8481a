#!/usr/bin/env python3
"""Write the wire test vectors of tests/vectors/: a few messages as protobuf binaries and JSON.

Every client checks that it decodes each ``NAME.bin`` to the fields of ``NAME.json`` and encodes them
back to the same bytes (the Rust client in ``clients/rust/tests/vectors.rs``; the Python side in
``tests/test_vectors.py``). ``index.json`` lists the vectors with their message types.

The output is deterministic: run ``python tools/make_vectors.py`` after adding a vector and commit
the files; ``python tools/make_vectors.py --check`` fails when the committed files are stale.

Values are chosen so that the canonical encoding is the same in every protobuf implementation: no
negative zero (prost drops it as a default value, upb keeps it), no NaN, field order by number.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from google.protobuf import json_format

from qpredund._generated.qpredund.v1 import controller_pb2 as pb

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = ROOT / "tests" / "vectors"


def _matrix(rows: int, cols: int, data: list[float]) -> pb.Matrix:
    assert len(data) == rows * cols
    return pb.Matrix(rows=rows, cols=cols, data=data)


def vectors() -> dict[str, object]:
    """The vectors, by name (the file stem). Add new ones at the end."""
    # A 7-DoF raw-mode request: 6x7 end-effector Jacobian, two 3x7 terms, bounds, every option.
    ee = [round(0.1 * ((3 * r + 5 * c) % 11) - 0.5, 3) for r in range(6) for c in range(7)]
    ee = [v if v != 0.0 else 0.25 for v in ee]  # keep clear of (negative) zero
    term_a = [round(0.05 * ((r + 2 * c) % 7) + 0.01, 3) for r in range(3) for c in range(7)]
    term_b = [round(-0.03 * ((2 * r + c) % 5) - 0.02, 3) for r in range(3) for c in range(7)]
    raw = pb.SolveRequest(
        terms=[
            pb.Term(point="link3", jacobian=_matrix(3, 7, term_a), velocity=[0.01, -0.02, 0.03],
                    weight=0.5),
            pb.Term(point="link5", jacobian=_matrix(3, 7, term_b), velocity=[0.0, 0.05, -1e-3],
                    weight=2.0),
        ],
        ee_jacobian=_matrix(6, 7, ee),
        ee_velocity=[0.1, -0.05, 0.02, 0.0, 0.3, -0.25],
        qdot_min=[-1.5, -1.5, -2.0, -2.0, -2.5, -2.5, -3.0],
        qdot_max=[1.5, 1.5, 2.0, 2.0, 2.5, 2.5, 3.0],
        method=pb.METHOD_QP,
        solver=pb.SOLVER_PROXSUITE,
        cross_check=True,
        ee_weight=1.0,
        client_id="rust-vectors",
        seq=42,
    )
    # A model-mode request for a planar arm: q and named control points, no Jacobians.
    model = pb.SolveRequest(
        robot="planar3",
        q=[0.3, -0.7, 1.2],
        terms=[pb.Term(point="link2", velocity=[0.02, -0.01], weight=0.1)],
        ee_velocity=[0.05, 0.0],
        qdot_min=[-1.0, -1.0, -1.0],
        qdot_max=[1.0, 1.0, 1.0],
        method=pb.METHOD_CLOSED_FORM,
        strict=True,
        seq=2**64 - 1,
    )
    # The smallest raw-mode request: a 3x7 Jacobian, no terms, no bounds, every default left out.
    minimal = pb.SolveRequest(
        ee_jacobian=_matrix(3, 7, [float(i + 1) / 8.0 for i in range(21)]),
        ee_velocity=[0.1, 0.2, 0.3],
        seq=1,
    )
    ok = pb.SolveResponse(
        qdot=[0.125, -0.5, 1.5, -1.25e-3, 2.0, -2.5, 3.0e-7],
        status=pb.STATUS_OK,
        task_scale=1.0,
        ee_residual=1.5e-10,
        cost=0.0123,
        solve_time_us=87.5,
        cross_check_max_diff=2.5e-9,
        active_bounds=[4, 5],
        seq=42,
    )
    scaled = pb.SolveResponse(
        qdot=[1.0, -1.0, 0.5],
        status=pb.STATUS_SCALED,
        message="end-effector speed scaled by 0.62 to fit the joint-velocity bounds",
        task_scale=0.62,
        ee_residual=3e-12,
        cost=1.75,
        solve_time_us=140.25,
        active_bounds=[0, 1],
        seq=7,
    )
    invalid = pb.SolveResponse(
        status=pb.STATUS_INVALID_REQUEST,
        message="ee_jacobian: rows*cols = 42 but data has 41 values (ünïcode ok)",
        seq=9,
    )
    info = pb.RobotInfo(
        name="planar3",
        dof=3,
        joint_names=["joint1", "joint2", "joint3"],
        q_min=[-2.5, -2.5, -2.5],
        q_max=[2.5, 2.5, 2.5],
        qdot_max=[1.0, 1.5, 2.0],
        control_points=["link1", "link2", "ee"],
        ee_task_size=2,
        ee_point="ee",
    )
    # Continuous joints (one angle each, unbounded) and a locked joint, as a served Jaco 2 sends them.
    continuous = pb.RobotInfo(
        name="arm3",
        dof=3,
        joint_names=["spin1", "lift2", "spin3"],
        q_min=[float("-inf"), -1.5, float("-inf")],
        q_max=[float("inf"), 1.5, float("inf")],
        qdot_max=[0.625, 0.625, 0.875],
        control_points=["tip_1", "ee"],
        ee_task_size=3,
        ee_point="ee",
        continuous=[True, False, True],
        locked_joints=[pb.LockedJoint(name="finger1", position=0.04),
                       pb.LockedJoint(name="finger2", position=0.5)],
        segments=["link_1", "link_2", "link_3"],
    )
    return {
        "solve_request_raw": raw,
        "solve_request_model": model,
        "solve_request_minimal": minimal,
        "solve_request_empty": pb.SolveRequest(),
        "solve_response_ok": ok,
        "solve_response_scaled": scaled,
        "solve_response_invalid": invalid,
        "robot_info_planar3": info,
        "robot_info_continuous": continuous,
    }


def render() -> dict[str, bytes]:
    """File name -> contents."""
    files: dict[str, bytes] = {}
    index = []
    for name, message in vectors().items():
        files[f"{name}.bin"] = message.SerializeToString(deterministic=True)
        as_json = json_format.MessageToDict(message, preserving_proto_field_name=True)
        files[f"{name}.json"] = (json.dumps(as_json, indent=2, sort_keys=True, ensure_ascii=False)
                                 + "\n").encode()
        index.append({"name": name, "type": message.DESCRIPTOR.full_name})
    files["index.json"] = (json.dumps(index, indent=2) + "\n").encode()
    return files


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder (default tests/vectors)")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 when a file is missing or differs")
    args = parser.parse_args(argv)
    files = render()
    if args.check:
        stale = [name for name, data in files.items()
                 if not (args.out / name).is_file() or (args.out / name).read_bytes() != data]
        extra = sorted(p.name for p in args.out.glob("*")
                       if p.suffix in (".bin", ".json") and p.name not in files)
        for name in stale:
            print(f"stale or missing: {args.out / name}", file=sys.stderr)
        for name in extra:
            print(f"not made by this script: {args.out / name}", file=sys.stderr)
        return 1 if stale or extra else 0
    args.out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        (args.out / name).write_bytes(data)
    print(f"wrote {len(files)} files to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
