"""``qpredund solve``: JSON lines in, JSON lines out, bad lines answered and skipped over."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from qpredund import Method, solve
from qpredund.examples import paper_example
from qpredund.wire import (METHOD_TO_PROTO, pb, problem_from_request, request_from_problem,
                           response_to_json)
from google.protobuf import json_format


def run_cli(*args: str, stdin: str = "") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qpredund", *args], input=stdin,
                          capture_output=True, text=True, timeout=120, check=False)


def request_line(method: Method, **kwargs) -> str:
    request = request_from_problem(paper_example(qdot_limit=kwargs.pop("limit", None)),
                                   method=method, **kwargs)
    return json_format.MessageToJson(request, indent=None)


def test_round_trip_every_method_in_order() -> None:
    lines = [request_line(m, seq=i) for i, m in enumerate(Method)]
    lines.insert(2, "{not json")
    lines.insert(4, '{"eeJacobian": {"rows": 2, "cols": 3, "data": [1, 2]}, "eeVelocity": [0, 0]}')
    out = run_cli("solve", "--input", "-", stdin="\n".join(lines) + "\n\n")
    assert out.returncode == 0, out.stderr
    replies = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(replies) == len(Method) + 2
    assert replies[2]["status"] == "STATUS_INVALID_REQUEST" and "line 3" in replies[2]["message"]
    assert replies[4]["status"] == "STATUS_INVALID_REQUEST"
    assert "rows * cols = 2 * 3 = 6 != len(data) = 2" in replies[4]["message"]
    solved = [r for i, r in enumerate(replies) if i not in (2, 4)]
    for index, (method, reply) in enumerate(zip(Method, solved)):
        assert reply["status"] == "STATUS_OK", reply
        assert int(reply.get("seq", 0)) == index
        np.testing.assert_allclose(reply["qdot"], solve(paper_example(), method).qdot, atol=1e-6)


def test_scaled_reply_and_file_input(tmp_path) -> None:
    path = tmp_path / "requests.jsonl"
    path.write_text(request_line(Method.QP, limit=0.03, seq=9) + "\n")
    out = run_cli("solve", "--input", str(path))
    reply = json.loads(out.stdout)
    assert reply["status"] == "STATUS_SCALED"
    assert reply["taskScale"] == pytest.approx(0.9, abs=1e-4)
    assert reply["seq"] == "9"  # uint64 is a string in the proto3 JSON mapping
    assert reply["activeBounds"] == [1, 2]


def test_pretty_table_and_help() -> None:
    out = run_cli("solve", "--pretty", stdin=request_line(Method.CLOSED_FORM) + "\n")
    assert out.returncode == 0
    header, row = out.stdout.splitlines()
    assert header.split("\t")[:3] == ["line", "seq", "status"]
    assert "STATUS_OK" in row and "-0.14" in row
    help_text = run_cli("solve", "--help").stdout
    assert "proto3 JSON" in help_text and "STATUS_INVALID_REQUEST" in help_text


def test_wire_round_trip_preserves_the_problem() -> None:
    problem = paper_example(qdot_limit=0.5)
    request = request_from_problem(problem, method=Method.MOORE_PENROSE, seq=3, client_id="c")
    again = problem_from_request(pb.SolveRequest.FromString(request.SerializeToString()))
    assert request.method == METHOD_TO_PROTO[Method.MOORE_PENROSE]
    np.testing.assert_array_equal(again.ee_jacobian, problem.ee_jacobian)
    np.testing.assert_array_equal(again.qdot_max, problem.qdot_max)
    assert [t.point for t in again.terms] == ["link1", "link2"]
    assert "STATUS_OK" in response_to_json(pb.SolveResponse(status=pb.STATUS_OK))
