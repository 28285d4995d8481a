"""The browser viewer (``qpredund view``): the arm, the world, the references and the binding
constraint rows, drawn with viser (``pip install 'qpredund[viewer]'``).

Modules: :mod:`.frames` (what to draw for one state, no viewer needed), :mod:`.recording` (a saved
``trace.json``), :mod:`.render` (drawing in a viser server), :mod:`.replay` (replay mode),
:mod:`.live` (live mode: a running server's published step states). Nothing in the core imports
this package.
"""

from __future__ import annotations

import queue
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

from ..errors import QpredundError

#: Default address of the viewer's web page (loopback: the page controls nothing, but it shows
#: the scene; pass ``--host 0.0.0.0`` to show it to other machines).
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


class ViewerUnavailable(QpredundError, RuntimeError):
    """viser is not installed (the ``viewer`` extra)."""


def start_server(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> Any:
    """A running ``viser.ViserServer`` on ``host:port``: the page and its websocket, served from
    files inside the viser wheel (no outside address is ever fetched)."""
    try:
        import viser
    except ImportError as exc:
        raise ViewerUnavailable(
            "the viewer needs viser: pip install 'qpredund[viewer]'") from exc
    server = viser.ViserServer(host=host, port=port, verbose=False)
    server.scene.set_up_direction("+z")
    return server


def server_url(server: Any) -> str:
    """The page's address."""
    host = server.get_host()
    return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{server.get_port()}/"


def spawn_viewer(arguments: Sequence[str], timeout: float = 60.0
                 ) -> tuple[subprocess.Popen, str | None]:
    """Start ``qpredund view ARGUMENTS`` as a child process; ``(process, url)`` once it printed its
    URL (``url`` None when it did not within ``timeout`` s, e.g. viser missing: see its stderr).
    Stop it with ``process.terminate()`` (its own PID)."""
    process = subprocess.Popen([sys.executable, "-m", "qpredund", "view", *arguments],
                               stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)
    lines: queue.Queue[str | None] = queue.Queue()

    def pump() -> None:
        assert process.stdout is not None
        for line in iter(process.stdout.readline, ""):
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=max(0.0, min(0.5, deadline - time.monotonic())))
        except queue.Empty:
            continue
        if line is None:
            return process, None
        if line.startswith("http://"):
            return process, line.strip()
    return process, None
