"""What the round-trip benchmarks serve and who asks: the served robots and the client id.

Shared by the round trip through ``qpredund serve`` (:mod:`.roundtrip`) and the same requests
answered in process (:mod:`.handler`), so that both measure the same model-mode problems.
"""

from __future__ import annotations

#: The model-mode robot of ``python-client/serve-model``: the bundled Panda with the pose task of
#: :func:`~qpredund.bench.sequences.panda_sequence`, unbounded by default (the requests send bounds).
MODEL_ROBOT = "panda-pose"
#: The Rust model-mode control loop's robot (``--robot panda``): the bundled Panda as
#: ``qpredund serve`` serves it without a config (its velocity limits on).
CONTROL_ROBOT = "panda"
#: The served robots of ``serve``: a config replaces the default list, so it names both.
MODEL_CONFIG = f"""
[[robots]]
name = "{CONTROL_ROBOT}"
kind = "panda"

[[robots]]
name = "{MODEL_ROBOT}"
kind = "panda"
ee_task = "pose"
use_velocity_limits = false
"""
#: The ``client_id`` of the benchmarks' requests (suffixed per path), so the server keeps their
#: sessions warm, as for a control loop.
CLIENT_ID = "bench-roundtrip"
