"""Profiles of the methods that miss a target: where a step's time goes.

For one method, the steps of its sequence are run under cProfile (deterministic: per-function call
counts and self times, reported per step) and under pyinstrument (sampling: the call tree as text),
after a warm-up. ``qpredund bench --profile --out DIR`` writes ``DIR/profile-<method>.txt`` and puts
the cProfile top functions in the JSON.
"""

from __future__ import annotations

import cProfile
import io
import pstats
import warnings
from collections.abc import Callable
from typing import Any


def _label(func: tuple[str, int, str]) -> str:
    filename, line, name = func
    for marker in ("site-packages/", "qpredund/"):
        if marker in filename:
            filename = (marker if marker == "qpredund/" else "") + filename.split(marker, 1)[1]
            break
    return f"{filename}:{line}({name})"


def profile(function: Callable[[int], Any], steps: range, *, repeat: int = 3,
            top: int = 20) -> dict[str, Any]:
    """cProfile top functions (per step) and a pyinstrument tree of ``function`` over ``steps``."""
    calls = len(steps) * repeat
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k in steps[: min(20, len(steps))]:
            function(k)
        profiler = cProfile.Profile()
        profiler.enable()
        for _ in range(repeat):
            for k in steps:
                function(k)
        profiler.disable()
        stats = pstats.Stats(profiler)
        rows = []
        for func, (_cc, ncalls, tottime, cumtime, _callers) in stats.stats.items():  # type: ignore[attr-defined]
            rows.append({"function": _label(func), "calls_per_step": ncalls / calls,
                         "self_us_per_step": tottime / calls * 1e6,
                         "cumulative_us_per_step": cumtime / calls * 1e6})
        rows.sort(key=lambda row: row["self_us_per_step"], reverse=True)
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).sort_stats("cumulative").print_stats(40)
        tree = None
        try:
            from pyinstrument import Profiler

            sampler = Profiler(interval=2e-5)
            sampler.start()
            for _ in range(repeat):
                for k in steps:
                    function(k)
            sampler.stop()
            tree = sampler.output_text(unicode=False, color=False, show_all=False)
        except ImportError:
            tree = "pyinstrument is not installed (pip install -e '.[bench]')"
    return {"steps": calls, "top_self": rows[:top], "cprofile_text": text.getvalue(),
            "pyinstrument_text": tree}
