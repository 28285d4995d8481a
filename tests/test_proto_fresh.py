"""The committed generated code must describe exactly proto/qpredund/v1/controller.proto."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from google.protobuf import descriptor_pb2

from qpredund._generated.qpredund.v1 import controller_pb2

ROOT = Path(__file__).resolve().parents[1]


def test_generated_module_matches_proto(tmp_path: Path) -> None:
    out = tmp_path / "controller.desc"
    subprocess.run([sys.executable, "-m", "grpc_tools.protoc", "-I", str(ROOT / "proto"),
                    f"--descriptor_set_out={out}", "qpredund/v1/controller.proto"], check=True)
    fresh = descriptor_pb2.FileDescriptorSet.FromString(out.read_bytes()).file[0]
    committed = descriptor_pb2.FileDescriptorProto.FromString(controller_pb2.DESCRIPTOR.serialized_pb)
    # The Python generator drops json_name (derived from the field name); compare without it.
    _clear_json_names(fresh.message_type)
    assert committed == fresh, "qpredund/_generated is stale: run `make proto`"


def test_type_stub_matches_proto(tmp_path: Path) -> None:
    """mypy reads the committed stub: it must be what protoc makes of the .proto today."""
    subprocess.run([sys.executable, "-m", "grpc_tools.protoc", "-I", str(ROOT / "proto"),
                    f"--pyi_out={tmp_path}", "qpredund/v1/controller.proto"], check=True)
    fresh = (tmp_path / "qpredund" / "v1" / "controller_pb2.pyi").read_text()
    committed = (ROOT / "qpredund" / "_generated" / "qpredund" / "v1" / "controller_pb2.pyi").read_text()
    assert committed == fresh, "qpredund/_generated/.../controller_pb2.pyi is stale: run `make proto`"


def _clear_json_names(messages) -> None:
    for message in messages:
        for field in message.field:
            field.ClearField("json_name")
        _clear_json_names(message.nested_type)
