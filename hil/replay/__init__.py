"""Open-loop replay: a recorded log's frames and telemetry through the current pipeline.

The log drives a virtual clock; the pipeline sees each frame with the telemetry
that the aircraft reported at its capture, and its outputs are compared, frame by
frame, with the outputs the log recorded (docs/architecture.md §1, §4, §8).

Which frames are processed:

* a log that recorded the pipeline's outputs (``hil land --record``, or a field log
  with the runner's outputs beside the wrapper's) names its processed frames by their
  capture stamps: the outputs' ``header.stamp``. Replay processes exactly those, so a
  replay of a log by the same release reproduces it bit for bit;
* a field log with only the setpoints the aircraft received (``[telemetry.commands]``)
  names them by when each was sent: the newest frame captured by then, a frame not
  answered twice (`hil.log.joy_setpoint.answered_frames`);
* a log without recorded outputs is scheduled as the runner would: every 125 ms
  of stream time (from the first frame) the newest frame captured by then.

Telemetry for a frame is the ``UavState`` stamped at its capture when the log has
one, else the newest earlier one. Frames without any telemetry before them are
counted and skipped, never guessed. A field log whose topic map has a
``[telemetry]`` section (standard messages, one quantity per topic) gets its state
by that section's rule (`hil.log.telemetry`: interpolated to the frame's stamp);
frames inside a gap longer than its ``max_gap_s`` are counted apart and skipped, and
every such gap is listed.

The digest is computed exactly as in the closed loop (`hil.outputs.Digest`): it
depends only on the frames and telemetry processed, never on the replay rate.

The package, one step each: `hil.replay.sources` (the log's topics, recorded outputs
and received commands), `hil.replay.schedule` (the runner's tick grid),
`hil.replay.settings` (profile, controller, policy and detector from the
recording), `hil.replay.session` (`ReplaySession` and the `replay` driver),
`hil.replay.compare` (the divergence comparison), `hil.replay.result` (what a replay
returns) and `hil.replay.write` (``--out``).
"""

from hil.replay.result import Divergence, ReplayError, ReplayResult
from hil.replay.session import ReplaySession, replay
from hil.replay.sources import first_frame_stamp
from hil.replay.write import REPLAY_PREFIX, write_replay

__all__ = [
    "REPLAY_PREFIX",
    "Divergence",
    "ReplayError",
    "ReplayResult",
    "ReplaySession",
    "first_frame_stamp",
    "replay",
    "write_replay",
]
