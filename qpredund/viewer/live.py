"""Live mode: the arm as a running server solves it (``qpredund view --connect ENDPOINT``).

A Zenoh subscriber (client mode, scouting off, like :class:`qpredund.client.Client`) receives the
``StepState`` messages of ``qpredund serve --publish-state`` on ``<prefix>/state/**``, and the
``World`` messages on ``<prefix>/worlds/*/obstacles`` (the newest per name by ``(stamp, seq)``,
as the servers keep them: a delayed or replayed one does not replace it). The callbacks only keep
the latest; a drawing thread draws at most 30 times per second: the arm at the state's ``q``, the
reference arrows of its terms (or of the server's references), the witnesses of its binding
collision rows, and the obstacles: those the request carried plus those of the world the reply
used (its newest message here), or the ``--scenario``'s when the state has neither. The caption
names that world with its seq, stamp and age (s since the server received it, on the server's
clock, when it answered).

The robot to draw: the ``--scenario``'s (robot, link radius, obstacles, path) for every state
with its number of joints (``--robot NAME`` keeps one served robot's states: the scenario's robot
may be served under another name), else the robot the state names among the server's default ones
(``planar3``, ``panda``). Raw-mode states carry no ``q`` and are counted, not drawn.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._generated.qpredund.v1 import controller_pb2 as pb
from ..errors import InvalidScenario
from ..geometry import Obstacle
from ..geometry.obstacles import core_points
from ..robots import Robot, load_robot
from ..scenario import Scenario, load_scenario, scene_table
from ..service.keys import DEFAULT_PREFIX
from ..service.world import world_name_of_key, worlds_selector
from ..wire import obstacles_from_proto, status_name
from .frames import arm_frame, lift
from .meshes import visual_model
from .render import SceneView, thin_radius_for

#: Longest pause between two drawn states, s.
DRAW_INTERVAL_S = 1.0 / 30.0


@dataclass(frozen=True)
class LiveOptions:
    """Where to listen and what to draw (see the module docstring)."""

    connect: tuple[str, ...]
    prefix: str = DEFAULT_PREFIX
    scenario: Scenario | None = None
    robot: str | None = None          # only this served robot's states (None: every robot's)

    @classmethod
    def from_arguments(cls, connect: Sequence[str], prefix: str | None, scenario: str | None,
                       robot: str | None = None) -> LiveOptions:
        return cls(tuple(connect), prefix or DEFAULT_PREFIX,
                   load_scenario(scenario) if scenario else None, robot)

    @property
    def key(self) -> str:
        """The key expression subscribed to."""
        return f"{self.prefix}/state/{self.robot or '**'}"


def default_robot(name: str) -> Robot | None:
    """The server's default robot called ``name`` (None: not one of them)."""
    from ..service.config import default_robots

    for entry in default_robots():
        if entry.name == name:
            return load_robot(entry.spec)
    return None


class LiveView:
    """Draws the latest published state in ``server`` (a ``viser.ViserServer``)."""

    def __init__(self, server: Any, options: LiveOptions) -> None:
        import zenoh

        from ..service.config import zenoh_config

        self.server = server
        self.options = options
        self.received = 0
        self.drawn = 0
        self.raw_states = 0
        self.latest: pb.StepState | None = None
        self._lock = threading.Lock()
        self._fresh = threading.Event()
        self._stop = threading.Event()
        self._robots: dict[str, Robot | None] = {}
        self._obstacle_bytes: bytes | None = None
        scenario = options.scenario
        self._obstacles: tuple[Obstacle, ...] = scenario.obstacles if scenario else ()
        self.view = SceneView(server, link_radius=scenario.link_radius if scenario else 0.0,
                              thin_radius=thin_radius_for(scenario.robot.segments(scenario.q0))
                              if scenario else 0.01)
        self.visual = None
        if scenario is not None:
            self.visual = visual_model(scene_table(scenario)["robot"])
            if self.visual is not None:
                self.view.show_visual(self.visual)
            self.view.show_obstacles(scenario.obstacles)
            samples = np.array([scenario.path(t)[0] for t in
                                np.linspace(0.0, scenario.duration, 200)])
            self.view.show_path(samples[0], samples=samples)
            self.view.frame_camera(np.array([lift(p) for p in samples]
                                            + [lift(c) for o in scenario.obstacles
                                               for c in core_points(o)]))
        self.caption = server.gui.add_markdown(f"waiting for step states on `{options.key}`")
        config = zenoh_config(mode="client", connect=list(options.connect))
        config.insert_json5("listen/endpoints", "[]")
        try:
            self._session = zenoh.open(config)
        except Exception as exc:  # noqa: BLE001 - zenoh.ZError: nothing reachable
            raise InvalidScenario(f"--connect: cannot open a Zenoh session to "
                                  f"{', '.join(options.connect)}: {exc}") from None
        self._subscriber = self._session.declare_subscriber(options.key, self._on_sample)
        self._worlds: dict[str, pb.World] = {}
        self._world_subscriber = self._session.declare_subscriber(
            worlds_selector(options.prefix), self._on_world)
        self._thread = threading.Thread(target=self._run, name="qpredund-live", daemon=True)
        self._thread.start()

    # -- Zenoh thread: keep the latest, nothing else -------------------------------------------

    def _on_sample(self, sample: Any) -> None:
        try:
            state = pb.StepState.FromString(sample.payload.to_bytes())
        except Exception:  # noqa: BLE001 - not ours, or corrupt: ignore
            return
        with self._lock:
            self.latest = state
            self.received += 1
        self._fresh.set()

    def _on_world(self, sample: Any) -> None:
        name = world_name_of_key(str(sample.key_expr), self.options.prefix)
        try:
            world = pb.World.FromString(sample.payload.to_bytes())
        except Exception:  # noqa: BLE001 - not a World: ignore
            return
        if name is not None:
            with self._lock:
                held = self._worlds.get(name)
                if held is None or (world.stamp, world.seq) > (held.stamp, held.seq):
                    self._worlds[name] = world
            self._fresh.set()

    # -- drawing -------------------------------------------------------------------------------

    def _robot(self, name: str) -> Robot | None:
        if self.options.scenario is not None:
            return self.options.scenario.robot
        if name not in self._robots:
            self._robots[name] = default_robot(name)
        return self._robots[name]

    def _run(self) -> None:
        while not self._stop.is_set():
            if not self._fresh.wait(0.5):
                continue
            self._fresh.clear()
            with self._lock:
                state = self.latest
            if state is not None:
                try:
                    self.draw(state)
                except Exception as exc:  # noqa: BLE001 - a bad state must not stop the view
                    self.caption.content = f"cannot draw the last state: {exc}"
            self._stop.wait(DRAW_INTERVAL_S)

    def draw(self, state: pb.StepState) -> None:
        """Draw one state (see the module docstring)."""
        robot = self._robot(state.robot)
        if not state.q or robot is None or len(state.q) != robot.dof:
            self.raw_states += 1
            self.caption.content = (f"{self.received} states; the last ({state.robot or 'raw'}) "
                                    f"cannot be drawn: no q, or a robot this viewer does not know "
                                    f"(pass --scenario)")
            return
        with self._lock:
            world = self._worlds.get(state.world) if state.world else None
        messages = list(state.obstacles) + (list(world.obstacles) if world is not None else [])
        if messages:
            encoded = b"".join(o.SerializeToString() for o in messages)
            if encoded != self._obstacle_bytes:
                self._obstacle_bytes = encoded
                self._obstacles = obstacles_from_proto(messages)
                self.view.show_obstacles(self._obstacles)
        references = {term.point: np.asarray(term.velocity) for term in state.references}
        frame = arm_frame(robot, np.asarray(state.q), obstacles=self._obstacles,
                          link_radius=self.view.link_radius, references=references,
                          active=state.active_constraints)
        self.view.show_frame(frame, visual_poses=self.visual.poses(state.q)
                             if self.visual is not None else ())
        self.drawn += 1
        kinds = sorted({label.split(":", 1)[0] for label in state.active_constraints})
        lines = [f"**{state.robot}** client `{state.client_id or '-'}` seq {state.seq}: "
                 f"{status_name(state.status)}, task scale {state.task_scale:.3g}, "
                 f"active rows: {', '.join(kinds) or 'none'}",
                 f"{self.received} states received, {state.skipped} skipped before this one"
                 + (f", world {state.world} seq {state.world_seq} (stamp {state.world_stamp:.3f}"
                    f" s, age {state.world_age:.3f} s at the reply)" if state.world else "")]
        lines += [f"- {w.label}" for w in frame.witnesses]
        self.caption.content = "  \n".join(lines)

    def close(self) -> None:
        self._stop.set()
        self._fresh.set()
        self._thread.join(5.0)
        for action in (self._subscriber.undeclare, self._world_subscriber.undeclare,
                       self._session.close):
            try:
                action()
            except Exception:  # noqa: BLE001 - shutdown goes on
                pass
