"""The wire test vectors of tests/vectors/ (shared with the Rust client) match tools/make_vectors.py."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
from google.protobuf import json_format

from qpredund._generated.qpredund.v1 import controller_pb2 as pb

ROOT = Path(__file__).resolve().parent.parent
VECTORS = ROOT / "tests" / "vectors"


def _script():
    spec = importlib.util.spec_from_file_location("make_vectors", ROOT / "tools" / "make_vectors.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


make_vectors = _script()
INDEX = json.loads((VECTORS / "index.json").read_text())
TYPES = {"qpredund.v1.SolveRequest": pb.SolveRequest, "qpredund.v1.SolveResponse": pb.SolveResponse,
         "qpredund.v1.RobotInfo": pb.RobotInfo}


def test_committed_files_are_what_the_script_makes(tmp_path: Path) -> None:
    assert make_vectors.main(["--out", str(tmp_path)]) == 0
    made = sorted(p.name for p in tmp_path.iterdir())
    committed = sorted(p.name for p in VECTORS.iterdir() if p.suffix in (".bin", ".json"))
    assert made == committed
    for name in made:
        assert (tmp_path / name).read_bytes() == (VECTORS / name).read_bytes(), (
            f"tests/vectors/{name} is stale: run python tools/make_vectors.py")
    assert make_vectors.main(["--check"]) == 0


def test_index_covers_every_message_type() -> None:
    assert {entry["type"] for entry in INDEX} == set(TYPES)
    assert len({entry["name"] for entry in INDEX}) == len(INDEX) >= 6


@pytest.mark.parametrize("entry", INDEX, ids=[e["name"] for e in INDEX])
def test_vector_decodes_to_its_json_and_reencodes(entry: dict) -> None:
    cls = TYPES[entry["type"]]
    data = (VECTORS / f"{entry['name']}.bin").read_bytes()
    decoded = cls.FromString(data)
    from_json = json_format.Parse((VECTORS / f"{entry['name']}.json").read_text(), cls())
    assert decoded == from_json
    assert decoded.SerializeToString(deterministic=True) == data
    assert decoded == make_vectors.vectors()[entry["name"]]


def test_vectors_exercise_the_edges() -> None:
    model = pb.SolveRequest.FromString((VECTORS / "solve_request_model.bin").read_bytes())
    assert model.seq == 2**64 - 1 and model.robot == "planar3" and not model.HasField("ee_jacobian")
    assert all(not t.HasField("jacobian") for t in model.terms)
    assert (VECTORS / "solve_request_empty.bin").read_bytes() == b""
    invalid = pb.SolveResponse.FromString((VECTORS / "solve_response_invalid.bin").read_bytes())
    assert invalid.status == pb.STATUS_INVALID_REQUEST and "ü" in invalid.message
