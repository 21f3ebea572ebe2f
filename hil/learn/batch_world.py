"""N simulated landings at once: a batch of `hil.sim.world.World`, with frame history.

The training environment (`hil.learn.batch_env`) flies many landings side by side.
Their physics is the one world model, `hil.sim.world.advance_world`, run per world:
world ``i`` of a batch *is* the `World` of its scenario and seed, bit for bit,
whatever the other worlds do, because it is the same code on the same state.

Why per world and not vectorised over the batch: a vectorised copy of the world
(numpy arrays, one row per world) was measured against this loop in
`tools/bench_env.py` and lost at the batch sizes training uses (16-64 worlds):
numpy's per-call cost on short arrays outweighs the float arithmetic it replaces,
the rounds at the end of a step hold only a few worlds, and the controller, which
decides every world's commands, is per-world Python anyway. One scalar model also
keeps the trained policy's world the evaluated one by construction (see
``docs/decisions.md``).

What the batch adds is what the environment reads as arrays: every world's time and
touchdown flag, and a ring of the newest camera frames per
world (aircraft pose, gimbal pitch and platform pose at each frame stamp, the
columns of `FRAME_FIELDS`), recorded as the worlds pass the frame stamps of their
camera clock.

A world reset with ``queued=True`` (a scenario with ``[pipeline]`` knobs) is stepped
by `hil.sim.loop_events.LoopEvents`, the stepper of `hil land` and
`hil.learn.env.LandingEnv`: its commands act at the time they are queued for
(`command`), and every frame it captures is held until `forget` drops it, since a
late frame may be taken after newer ones were captured.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from hil.core.command import FlightControl, GimbalCommand
from hil.core.schedule import CAMERA_FPS, frame_stamp_ns, newest_frame_index
from hil.sim.gimbal import GimbalParams
from hil.sim.loop_events import LoopEvents
from hil.sim.scenario import Scenario
from hil.sim.uav import UavParams
from hil.sim.world import MAX_STEP_NS, Touchdown, World, WorldState

__all__ = ["FRAME_FIELDS", "BatchWorld"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Columns of a recorded camera frame (`BatchWorld.frames`).
FRAME_FIELDS = ("x", "y", "z", "yaw_deg", "vx", "vy", "pitch_deg", "px", "py", "pheading_deg")


def _frame_row(state: WorldState) -> tuple[float, ...]:
    """A world at a frame stamp, as the `FRAME_FIELDS` columns."""
    u, p = state.uav, state.platform
    return (u.x, u.y, u.z, u.yaw_deg, u.vx, u.vy, state.gimbal.pitch_deg, p.x, p.y, p.heading_deg)


class BatchWorld:
    """N worlds stepped together (module docstring).

    Worlds are set up with `reset`; until then a world must not be advanced.

    Args:
        n: Number of worlds.
        uav_params: Aircraft dynamics of every world (default `UavParams()`).
        gimbal_params: Gimbal limits of every world (default `GimbalParams()`).
        max_step_ns: Longest physics sub-step (default 10 ms, as `World`).
        camera_fps: When set, sub-steps also end on every frame stamp
            ``floor(k * 1e9 / camera_fps)`` and the frames are recorded.
        frame_history: How many of the newest frames to keep per world (>= 1).

    Raises:
        ValueError: An argument is out of range.
    """

    def __init__(
        self,
        n: int,
        *,
        uav_params: UavParams | None = None,
        gimbal_params: GimbalParams | None = None,
        max_step_ns: int = MAX_STEP_NS,
        camera_fps: int | None = None,
        frame_history: int = 1,
    ) -> None:
        if n < 1:
            raise ValueError(f"n={n!r}, expected >= 1")
        if max_step_ns <= 0:
            raise ValueError(f"max_step_ns={max_step_ns!r}, expected > 0")
        if camera_fps is not None and camera_fps <= 0:
            raise ValueError(f"camera_fps={camera_fps!r}, expected > 0")
        if frame_history < 1:
            raise ValueError(f"frame_history={frame_history!r}, expected >= 1")
        self.n = n
        self.uav_params = uav_params if uav_params is not None else UavParams()
        self.gimbal_params = gimbal_params if gimbal_params is not None else GimbalParams()
        self.max_step_ns = max_step_ns
        self.camera_fps = camera_fps
        self.frame_history = frame_history
        self._worlds: list[World | None] = [None] * n
        self._t = np.zeros(n, np.int64)
        self._touched = np.zeros(n, np.bool_)
        # Camera frames: a ring of the newest `frame_history` frames per world.
        self._ring = np.zeros((frame_history, n, len(FRAME_FIELDS)))
        self._ring_index = np.full((frame_history, n), -1, np.int64)
        # Queued worlds: their stepper and the frames they hold (module docstring).
        self._loops: list[LoopEvents | None] = [None] * n
        self._held: list[dict[int, tuple[float, ...]]] = [{} for _ in range(n)]

    # --- set-up ----------------------------------------------------------------------

    def reset(
        self, i: int, scenario: Scenario, seed: int | None = None, *, queued: bool = False
    ) -> None:
        """Start world ``i`` at time 0 of a scenario (``World(scenario, seed)``).

        Args:
            i: The world.
            scenario: The scenario.
            seed: Overrides ``scenario.seed`` when given.
            queued: Step it through `LoopEvents` (module docstring); needs the
                30 FPS camera.

        Raises:
            ValueError: ``queued`` without the 30 FPS camera.
        """
        if queued and self.camera_fps != CAMERA_FPS:
            raise ValueError(f"queued: needs camera_fps={CAMERA_FPS}, not {self.camera_fps}")
        world = World(
            scenario,
            seed,
            uav_params=self.uav_params,
            gimbal_params=self.gimbal_params,
            max_step_ns=self.max_step_ns,
            camera_fps=self.camera_fps,
        )
        self._worlds[i] = world
        self._t[i] = 0
        self._touched[i] = False
        self._ring_index[:, i] = -1
        held = self._held[i] = {}
        self._loops[i] = None
        if queued:  # frame 0 is captured on the first advance, at t = 0

            def hold(n: int, _stamp: int, state: WorldState) -> None:
                held[n] = _frame_row(state)

            self._loops[i] = LoopEvents(world, hold)
        elif self.camera_fps is not None:
            # Frame 0 is captured at t = 0, before any step.
            self._record(i, 0, world.state)

    def _world(self, i: int) -> World:
        world = self._worlds[i]
        if world is None:
            raise ValueError(f"world {i} has not been reset")
        return world

    def _record(self, i: int, index: int, state: WorldState) -> None:
        slot = index % self.frame_history
        self._ring_index[slot, i] = index
        self._ring[slot, i] = _frame_row(state)

    # --- commands --------------------------------------------------------------------

    def set_flight_commands(self, rows: Sequence[int], commands: Sequence[FlightControl]) -> None:
        """Receive flight commands now (`World.set_flight_command`, per world).

        Args:
            rows: The worlds (each at most once).
            commands: One command per world.
        """
        for i, command in zip(rows, commands, strict=True):
            self._world(i).set_flight_command(command)

    def set_gimbal_commands(self, rows: Sequence[int], commands: Sequence[GimbalCommand]) -> None:
        """Receive gimbal commands now (`World.set_gimbal_command`, per world).

        Args:
            rows: The worlds.
            commands: One command per world.
        """
        for i, command in zip(rows, commands, strict=True):
            self._world(i).set_gimbal_command(command)

    def command(
        self,
        rows: Sequence[int],
        flights: Sequence[FlightControl],
        gimbals: Sequence[GimbalCommand],
        act_ns: Sequence[int],
    ) -> None:
        """Each world's flight then gimbal command: now, or queued to act at ``act_ns``.

        A queued world's commands due now act at once, as in `hil.land.run_landing`.

        Args:
            rows: The worlds (each at most once).
            flights: One flight command per world.
            gimbals: One gimbal command per world.
            act_ns: When each acts (read for queued worlds only; >= their time).
        """
        for i, flight, gimbal, act in zip(rows, flights, gimbals, act_ns, strict=True):
            loop = self._loops[i]
            if loop is None:
                world = self._world(i)
                world.set_flight_command(flight)
                world.set_gimbal_command(gimbal)
            else:
                loop.queue(act, flight, gimbal)
                loop.run_to(loop.world.t_ns, acts=True)

    def forget(self, i: int, taken: int, oldest: int) -> None:
        """A queued world's frame ``taken`` was taken: drop the frames before ``oldest``."""
        loop = self._loops[i]
        if loop is not None:
            loop.take(taken)
            held = self._held[i]
            for old in [m for m in held if m < oldest]:
                del held[old]

    # --- stepping --------------------------------------------------------------------

    def advance_to(self, targets: IntArray) -> None:
        """Integrate each world up to its own time (`World.advance_to`, per world).

        With a camera, the newest ``frame_history`` frames captured before each
        target are recorded on the way (not a frame at or after a touchdown). After
        touchdown only the clock moves.

        Args:
            targets: (n,) times; a world whose target is its current time stays.

        Raises:
            ValueError: A target is before its world's time, or the shape is wrong.
        """
        targets = np.asarray(targets, np.int64)
        if targets.shape != (self.n,):
            raise ValueError(f"targets has shape {targets.shape}, expected ({self.n},)")
        behind = targets < self._t
        if behind.any():
            i = int(np.argmax(behind))
            raise ValueError(f"advance_to: world {i} target {targets[i]} is before {self._t[i]}")
        fps = self.camera_fps
        for i in np.flatnonzero(targets > self._t).tolist():
            world = self._world(i)
            target = int(targets[i])
            loop = self._loops[i]
            if loop is not None:  # it stops where LoopEvents does (at a touchdown: there)
                loop.run_to(target)
                self._t[i] = world.t_ns
                self._touched[i] = world.touchdown is not None
                continue
            if fps is not None and world.touchdown is None:
                first = newest_frame_index(world.t_ns, fps) + 1
                last = newest_frame_index(target, fps)
                for index in range(max(first, last - self.frame_history + 1), last + 1):
                    world.advance_to(frame_stamp_ns(index, fps))
                    if world.touchdown is not None:
                        break
                    self._record(i, index, world.state)
            world.advance_to(target)
            self._t[i] = target
            self._touched[i] = world.touchdown is not None

    # --- reading ---------------------------------------------------------------------

    @property
    def t_ns(self) -> IntArray:
        """Stream time of every world (a read-only view)."""
        view = self._t.view()
        view.flags.writeable = False
        return view

    @property
    def touched_down(self) -> BoolArray:
        """Whether each world's aircraft has touched down (a read-only view)."""
        view = self._touched.view()
        view.flags.writeable = False
        return view

    def state(self, i: int) -> WorldState:
        """World ``i`` now."""
        return self._world(i).state

    def frames(self, rows: IntArray, indices: IntArray) -> FloatArray:
        """Recorded camera frames (`FRAME_FIELDS` columns).

        Args:
            rows: The worlds.
            indices: Frame index per world; it must be one of the newest
                ``frame_history`` frames of that world.

        Returns:
            (len(rows), 10) array.

        Raises:
            ValueError: A frame is not held (too old, not yet captured, or no camera).
        """
        if any(self._loops[i] is not None for i in rows.tolist()):
            pairs = zip(rows.tolist(), indices.tolist(), strict=True)
            return np.array([self._frame(i, n) for i, n in pairs])
        slots = indices % self.frame_history
        if not np.array_equal(self._ring_index[slots, rows], indices):
            raise ValueError("frames(): a requested frame is not in the history")
        return self._ring[slots, rows]

    def _frame(self, i: int, n: int) -> tuple[float, ...]:
        """One recorded frame of world ``i`` (held, or in the ring)."""
        if self._loops[i] is not None:
            if n not in self._held[i]:
                raise ValueError(f"frames(): world {i} holds no frame {n}")
            return self._held[i][n]
        slot = n % self.frame_history
        if self._ring_index[slot, i] != n:
            raise ValueError("frames(): a requested frame is not in the history")
        return tuple(self._ring[slot, i].tolist())

    def touchdown(self, i: int) -> Touchdown | None:
        """The touchdown record of world ``i``, once it has touched down."""
        return self._world(i).touchdown
