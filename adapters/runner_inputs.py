"""What the Jetson runner takes in on Zenoh threads: camera frames and the UAV state.

Free running, a frame goes into the one slot (`hil.core.schedule.scheduler_offer`: a
newer frame replaces a waiting one, an older one is late) and a state into the recent
telemetry; in lockstep both are kept by frame index, under the lockstep link's
condition, until the tick that names them. Frames are taken only from the camera's
publishers and states only from the bridge's (`hil.bus.command_gate.PublisherLock`:
their keys, or the first publisher heard); the rest is counted and never seen by the
pipeline. The runner's loops are in `hil_adapters.jetson_runner`.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import TYPE_CHECKING, Any, NamedTuple

from hil_adapters.common import LockstepLink, NodeConfig, wall_ns

from hil import topics

if TYPE_CHECKING:
    from hil.bus import Sample
    from hil.core.controller import Telemetry
    from hil.core.schedule import OfferedFrame
    from hil.sim.pipeline_timing import LoopSchedule

__all__ = ["FRAME_TOPICS", "Polled", "RunnerInputs"]

#: The camera topics the runner takes frames from (JPEG and raw).
FRAME_TOPICS = (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW)

#: Telemetry samples kept to pair with frames (3 s at 30 Hz).
_TELEMETRY_KEPT = 90

#: A frame kept for a step: stamp, type name, message, publication and arrival wall times.
LockstepFrame = tuple[int, str, Any, int, int]


class Polled(NamedTuple):
    """The free-running inputs at a decision tick (`RunnerInputs.poll`).

    Attributes:
        offered: The frame the scheduler hands over, or None.
        pending: The waiting frame: ``(offered, typename, (msg, published, arrival))``.
        landed: A state said the aircraft has landed.
        history: The recent telemetry, ``(stamp, telemetry)`` oldest first.
        last_frame_ns: Monotonic arrival of the newest frame (None: none yet).
    """

    offered: OfferedFrame | None
    pending: tuple[OfferedFrame, str, tuple[Any, int, int]] | None
    landed: bool
    history: list[tuple[int, Telemetry]]
    last_frame_ns: int | None


class RunnerInputs:
    """The frame slot, the recent telemetry and the lockstep inputs, with their counts.

    Args:
        node: The runner's shared settings (its peers' keys).

    Attributes:
        link: The lockstep link (set before subscribing), or None: free running.
    """

    def __init__(self, node: NodeConfig) -> None:
        from hil.bus import LossCounter
        from hil.bus.command_gate import PublisherLock
        from hil.core.schedule import SchedulerState

        self.link: LockstepLink | None = None
        #: Lockstep: the run's decisions (the frames the camera renders), set with ``link``.
        self.schedule: LoopSchedule | None = None
        self.lock = threading.Lock()
        self.sched = SchedulerState()
        self.pending: tuple[OfferedFrame, str, tuple[Any, int, int]] | None = None
        self.telemetry: deque[tuple[int, Telemetry]] = deque(maxlen=_TELEMETRY_KEPT)
        self.landed = False
        self.last_frame_ns: int | None = None  # monotonic arrival of the newest frame
        self.received = 0
        self.bad = 0
        self.states_ignored = 0
        self.frames_ignored = 0
        self.loss = LossCounter()
        # Lockstep inputs, by frame index: frames and the telemetry of their capture.
        self._frames: dict[int, LockstepFrame] = {}
        self._states: dict[int, Telemetry] = {}
        self._seen: set[int] = set()
        # Without a peer's key: its first publisher heard (learned again after 1 s of silence).
        self._state_lock = PublisherLock(node.peer_gid("dji_bridge", topics.UAV_STATE))
        self._frame_locks = {
            t: PublisherLock(node.peer_gid("virtual_camera", t)) for t in FRAME_TOPICS
        }

    def on_frame(self, sample: Sample) -> None:
        """A camera frame (a Zenoh callback)."""
        from hil.core.schedule import OfferedFrame, scheduler_offer
        from hil.msgs import decode, stamp_ns

        arrival_wall, arrival_mono = wall_ns(), time.monotonic_ns()
        att = sample.attachment
        if att is None:
            self.bad += 1
            return
        lock = self._frame_locks[sample.topic]
        with self.lock:
            if not lock.believes(att.gid, arrival_mono):
                self.frames_ignored += 1  # not the camera: never seen by the pipeline
                return
            lock.admit(att.gid, arrival_mono)
        msg = decode(sample.data, sample.typename)
        if self.link is not None:
            with self.link.cond:
                self.loss.observe(att)
                self.received += 1
                entry = (stamp_ns(msg.header), sample.typename, msg, att.timestamp_ns, arrival_wall)
                self._frames[att.seq - 1] = entry
                self._seen.add(att.seq - 1)
                self.link.cond.notify_all()
            return
        offered = OfferedFrame(att.seq - 1, stamp_ns(msg.header), arrival_mono)
        with self.lock:
            self.last_frame_ns = arrival_mono
            self.loss.observe(att)
            self.received += 1
            self.sched = scheduler_offer(self.sched, offered)
            if self.sched.pending is offered:
                self.pending = (offered, sample.typename, (msg, att.timestamp_ns, arrival_wall))

    def on_state(self, sample: Sample) -> None:
        """A UAV state (a Zenoh callback)."""
        from hil.core.controller import Telemetry
        from hil.msgs import decode, stamp_ns

        att = sample.attachment
        now = time.monotonic_ns()
        with self.lock:
            if att is None or not self._state_lock.believes(att.gid, now):
                self.states_ignored += 1  # not the bridge: never telemetry, never "landed"
                return
            self._state_lock.admit(att.gid, now)
        msg = decode(sample.data, topics.TOPIC_TYPES[topics.UAV_STATE])
        telemetry = Telemetry(
            height_m=float(msg.position.z),
            gimbal_pitch_deg=float(msg.gimbal_pitch_deg),
            yaw_deg=float(msg.yaw_deg),
            velocity_mps=(float(msg.velocity.x), float(msg.velocity.y)),
        )
        if self.link is not None:
            with self.link.cond:
                self._states[int(msg.frame_seq)] = telemetry
                self.link.cond.notify_all()
            return
        with self.lock:
            self.telemetry.append((stamp_ns(msg.header), telemetry))
            self.landed = self.landed or bool(msg.landed)

    def has_step(self, n: int) -> bool:
        """Lockstep: frame ``n`` and its state are both here (call under the link's cond)."""
        return n in self._frames and n in self._states

    def take_step(self, n: int) -> tuple[LockstepFrame, Telemetry]:
        """Lockstep: frame ``n`` and its state; those up to ``n`` are forgotten."""
        assert self.link is not None
        with self.link.cond:
            frame = self._frames[n]
            telemetry = self._states[n]
            for old in [i for i in self._frames if i <= n]:
                del self._frames[old]
            for old in [i for i in self._states if i <= n]:
                del self._states[old]
        return frame, telemetry

    def poll(self, period_ns: int) -> Polled:
        """Free running, at a decision tick: the scheduler's frame and the telemetry."""
        from hil.core.schedule import scheduler_poll

        with self.lock:
            self.sched, offered = scheduler_poll(self.sched, time.monotonic_ns(), period_ns)
            pending, self.pending = self.pending, None
            return Polled(offered, pending, self.landed, list(self.telemetry), self.last_frame_ns)

    def lost_frames(self) -> int:
        """Frames the transport lost (the lockstep camera's gaps by design left out)."""
        lost: int = self.loss.lost_total
        if self.link is not None and self.schedule is not None and self._seen:
            # The lockstep camera renders only the decision frames: the others are gaps by design.
            is_taken = self.schedule.is_decision_frame
            lost -= sum(not is_taken(n) for n in range(max(self._seen) + 1))
        return lost
