"""The world's stops in a closed loop with latencies: camera captures, commands acting.

One stepper for every in-process loop (`hil.land.run_landing` and the training env
`hil.learn.env.LandingEnv`), so that a scenario's ``[pipeline]`` knobs fly the same
world in both: the world stops at every 30 FPS camera stamp (rendered or not, so that
recording all frames changes nothing in the run) and at each command's act time
(`hil.core.latency.Decision.act_ns`); at one instant a capture comes before a
command acting, so a frame never shows a command decided from it. Queued commands
act in their order. Without latencies each command acts at its decision instant,
the plain loop's order.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from hil.core.command import FlightControl, GimbalCommand
from hil.core.schedule import CAMERA_FPS, frame_stamp_ns
from hil.sim.world import World, WorldState

__all__ = ["LoopEvents"]


class LoopEvents:
    """Steps a `World` through captures and queued commands (module docstring).

    Args:
        world: The world.
        on_capture: Called with each camera frame's number, stamp and the world at
            its capture, when it is captured.
    """

    def __init__(
        self, world: World, on_capture: Callable[[int, int, WorldState], None] | None = None
    ) -> None:
        self.world = world
        self.on_capture = on_capture
        self.next_frame = 0
        self.acts: deque[tuple[int, FlightControl, GimbalCommand]] = deque()
        #: The world at each camera stamp not yet taken: a frame is taken when the
        #: pipeline does, which with a camera latency is after the world flew on.
        self.captured: dict[int, WorldState] = {}

    def take(self, n: int) -> WorldState:
        """The world at camera frame ``n``'s capture; forgets the frames up to ``n``."""
        state = self.captured[n]
        for old in [m for m in self.captured if m <= n]:
            del self.captured[old]
        return state

    def queue(self, act_ns: int, flight: FlightControl, gimbal: GimbalCommand) -> None:
        """A decided command, acting at ``act_ns`` (no earlier than the last queued)."""
        self.acts.append((act_ns, flight, gimbal))

    def run_to(self, t_ns: int, *, acts: bool = False, until_acts_done: bool = False) -> bool:
        """Advance the world to ``t_ns`` through the captures and acts before it.

        Args:
            t_ns: Where to stop.
            acts: Commands acting at ``t_ns`` itself act too.
            until_acts_done: Stop at the last queued command's act instead (the end
                of a run, ``t_ns`` its timeout).

        Returns:
            False when the aircraft touched down on the way.
        """
        world = self.world
        while True:
            stamp = frame_stamp_ns(self.next_frame, CAMERA_FPS)
            act = self.acts[0][0] if self.acts else None
            if until_acts_done and act is None:
                return True
            if stamp <= t_ns and (act is None or stamp <= act):
                world.advance_to(stamp)
                if world.touchdown is not None:
                    return False
                n, self.next_frame = self.next_frame, self.next_frame + 1
                state = self.captured[n] = world.state
                if self.on_capture is not None:
                    self.on_capture(n, stamp, state)
            elif act is not None and (act < t_ns or (acts and act == t_ns)):
                world.advance_to(act)
                if world.touchdown is not None:
                    return False
                _, flight, gimbal = self.acts.popleft()
                world.set_flight_command(flight)
                world.set_gimbal_command(gimbal)
            else:
                world.advance_to(t_ns)
                return world.touchdown is None
