"""Replay mode: a :class:`~qpredund.viewer.recording.Recording` played back in the browser.

The panel offers a frame slider (scrub), a play/pause button, a speed choice (x0.1 .. x8 of real
time) and a "loop" box; a caption shows the time, the step's status, its task scale and the kinds
of binding rows. Playback runs on its own thread: at speed ``s`` it shows state
``k = k_0 + floor(s (now - t_0) / dt)``, so a slow browser skips frames instead of slowing time;
at the last frame it stops (or starts over with "loop").
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from ..geometry.obstacles import core_points
from .frames import ArmFrame, lift
from .meshes import visual_model
from .recording import Recording
from .render import SceneView, thin_radius_for

SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "4", "8")
#: Longest pause between two drawn frames while playing, s (the drawing rate is at most 1/this).
FRAME_INTERVAL_S = 1.0 / 30.0


class Replay:
    """Plays ``recording`` in ``server`` (a ``viser.ViserServer``); :meth:`close` stops it."""

    def __init__(self, server: Any, recording: Recording, *, speed: float = 1.0,
                 play: bool = False, loop: bool = False) -> None:
        self.server = server
        self.recording = recording
        self._lock = threading.Lock()
        self._drawing = threading.RLock()
        self._frame = 0
        self._playing = False
        self._loop = loop
        self._speed = float(speed)
        self._anchor = (0, time.monotonic())
        self._stop = threading.Event()
        self.frames_drawn = 0
        self.ee_path = np.array([lift(x) for x in recording.x])

        self.view = SceneView(server, link_radius=recording.link_radius,
                              thin_radius=thin_radius_for(recording.frame(0).segments))
        self.visual = visual_model(recording.robot_spec)
        if self.visual is not None:
            self.view.show_visual(self.visual)
        self.view.show_obstacles(recording.obstacles)
        self.view.show_path(recording.x_desired[0], samples=recording.x_desired)
        self.view.frame_camera(np.array(scene_points(recording)))

        gui = server.gui
        gui.add_markdown(f"**{recording.name}** ({recording.label}), {recording.frames} states, "
                         f"dt = {recording.dt * 1000:.3g} ms")
        self.slider = gui.add_slider("frame", min=0, max=recording.frames - 1, step=1,
                                     initial_value=0)
        self.play_button = gui.add_button("play / pause")
        self.speed = gui.add_dropdown("speed", SPEEDS, initial_value=_speed_option(speed))
        self.loop_box = gui.add_checkbox("loop", initial_value=loop)
        self.caption = gui.add_markdown(recording.caption(0))
        self.slider.on_update(lambda _event: self._scrubbed())
        self.play_button.on_click(lambda _event: self.toggle())
        self.speed.on_update(lambda _event: self.set_speed(float(self.speed.value)))
        self.loop_box.on_update(lambda _event: self._set_loop(bool(self.loop_box.value)))

        self.show(0)
        self._thread = threading.Thread(target=self._run, name="qpredund-replay", daemon=True)
        self._thread.start()
        if play:
            self.play()

    # -- state -----------------------------------------------------------------------------------

    @property
    def frame(self) -> int:
        """The state shown now."""
        return self._frame

    @property
    def playing(self) -> bool:
        return self._playing

    @property
    def last_frame(self) -> int:
        return self.recording.frames - 1

    def play(self) -> None:
        with self._lock:
            start = 0 if self._frame >= self.last_frame else self._frame
            self._anchor = (start, time.monotonic())
            self._playing = True

    def pause(self) -> None:
        with self._lock:
            self._playing = False

    def toggle(self) -> None:
        self.pause() if self._playing else self.play()

    def set_speed(self, speed: float) -> None:
        with self._lock:
            self._anchor = (self._frame, time.monotonic())
            self._speed = float(speed)

    def _set_loop(self, loop: bool) -> None:
        self._loop = loop

    def _scrubbed(self) -> None:
        value = int(self.slider.value)
        if value != self._frame:
            with self._lock:
                self._anchor = (value, time.monotonic())
            self.show(value)

    def show(self, k: int) -> None:
        """Draw state ``k`` (clamped to the recording)."""
        recording = self.recording
        k = int(min(max(k, 0), self.last_frame))
        with self._drawing:     # the slider's callback and the playback thread both draw
            frame = recording.frame(k)
            self.view.show_frame(frame, target=recording.x_desired[k],
                                 ee_history=self.ee_path[:k + 1],
                                 visual_poses=self.visual.poses(recording.q[k])
                                 if self.visual else ())
            self.caption.content = caption(recording.caption(k), frame)
            self._frame = k
            if int(self.slider.value) != k:
                self.slider.value = k
            self.frames_drawn += 1

    def wait_for_frame(self, k: int, timeout: float) -> bool:
        """Block until state ``k`` (or a later one) has been shown; False after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while self._frame < k:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)

    # -- the playback thread ----------------------------------------------------------------------

    def _run(self) -> None:
        dt = self.recording.dt or 1.0
        while not self._stop.wait(FRAME_INTERVAL_S):
            with self._lock:
                if not self._playing:
                    continue
                start, since = self._anchor
                k = start + int(self._speed * (time.monotonic() - since) / dt)
                if k >= self.last_frame:
                    if self._loop:
                        self._anchor = (0, time.monotonic())
                        k = self.last_frame
                    else:
                        self._playing = False
                        k = self.last_frame
            if k != self._frame:
                self.show(k)


def _speed_option(speed: float) -> str:
    """The nearest offered speed, as its option string."""
    return min(SPEEDS, key=lambda option: abs(float(option) - speed))


def scene_points(recording: Recording) -> list:
    """Points the camera should see: the arm over the whole run, the path and the obstacles."""
    points = [lift(x) for x in recording.x_desired]
    for k in np.linspace(0, recording.frames - 1, min(recording.frames, 20)).astype(int):
        for _, start, end in recording.frame(int(k)).segments:
            points += [start, end]
    for obstacle in recording.obstacles:
        for core in core_points(obstacle):
            points += [lift(core) - obstacle.radius, lift(core) + obstacle.radius]
    return points


def caption(line: str, frame: ArmFrame) -> str:
    """The panel's text: ``line`` and one line per witness (kind, pair, clearance)."""
    return "  \n".join([line, *(f"- {w.label}" for w in frame.witnesses)])
