"""The wire messages of ``proto/qpredund/v1/controller.proto``, the public way to import them.

Clients write ``from qpredund import messages`` (or ``from qpredund.messages import SolveRequest``)
instead of importing the generated module ``qpredund._generated``, whose path may change. Every
message class and enum value of the schema is here under its proto name::

    from qpredund import messages

    request = messages.SolveRequest(robot="ur5", q=[...], ee_velocity=[0.0, 0.0, -0.05],
                                    method=messages.METHOD_CLOSED_FORM)
    messages.Status.Name(response.status)        # "STATUS_OK"

Enum names against the Python and TOML spellings (``qpredund.result.Method``, scenario files,
``serve.toml``): ``METHOD_QP`` = ``"qp"``, ``METHOD_CLOSED_FORM`` = ``"closed-form"`` (Eq. (21)),
``METHOD_CLOSED_FORM_PARTICULAR`` = ``"closed-form-particular"``, ``METHOD_MOORE_PENROSE`` =
``"moore-penrose"``, ``METHOD_MOORE_PENROSE_PARTICULAR`` = ``"moore-penrose-particular"``;
``SOLVER_OSQP`` = ``"osqp"``, ``SOLVER_PROXSUITE`` = ``"proxsuite"``, ``SOLVER_DAQP`` = ``"daqp"``;
``STATUS_OK`` = ``"ok"`` and so on (:data:`METHOD_NAMES`, :data:`SOLVER_NAMES`). In proto JSON
(``qpredund solve``, ``qpredund client --request``) the enum *names* are written:
``"method": "METHOD_CLOSED_FORM"``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from google.protobuf import descriptor as _descriptor

from ._generated.qpredund.v1 import controller_pb2 as _pb

if TYPE_CHECKING:  # the names the two `globals().update` below make, as protoc's stub declares them
    from ._generated.qpredund.v1.controller_pb2 import *  # noqa: F403

_FILE = _pb.DESCRIPTOR

#: The message classes, by proto name.
MESSAGE_NAMES: tuple[str, ...] = tuple(sorted(_FILE.message_types_by_name))
#: The enums, by proto name.
ENUM_NAMES: tuple[str, ...] = tuple(sorted(_FILE.enum_types_by_name))

globals().update({name: getattr(_pb, name) for name in MESSAGE_NAMES + ENUM_NAMES})
globals().update({value.name: value.number for enum in _FILE.enum_types_by_name.values()
                  for value in enum.values})


def _spelling(enum: _descriptor.EnumDescriptor, prefix: str) -> dict[str, str]:
    return {value.name: value.name.removeprefix(prefix).lower().replace("_", "-")
            for value in enum.values if value.number}


#: Proto enum name -> the Python/TOML spelling (``"METHOD_CLOSED_FORM"`` -> ``"closed-form"``).
METHOD_NAMES: dict[str, str] = _spelling(_FILE.enum_types_by_name["Method"], "METHOD_")
#: Proto enum name -> the Python/TOML spelling (``"SOLVER_OSQP"`` -> ``"osqp"``).
SOLVER_NAMES: dict[str, str] = _spelling(_FILE.enum_types_by_name["Solver"], "SOLVER_")

__all__ = list(MESSAGE_NAMES + ENUM_NAMES) + [
    value.name for enum in _FILE.enum_types_by_name.values() for value in enum.values] + [
    "ENUM_NAMES", "MESSAGE_NAMES", "METHOD_NAMES", "SOLVER_NAMES"]
