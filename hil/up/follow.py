"""What the launcher of ``hil up`` listens to beside the run: the progress bar, the live view.

Both only listen: a run is the same with them or without them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

__all__ = ["follow_progress", "forward_live"]


def forward_live(launcher: Any, live: Any) -> None:
    """Hand every sample of the recording's topics to ``live`` as it arrives.

    No node publishes the box overlay (a recording draws it): it is drawn here from
    each detection, labelled with the phase of the runner's last command.
    """
    from hil import topics
    from hil.core.controller import Phase
    from hil.msgs.cdr import decode, encode, stamp_ns
    from hil.record import box_annotation

    box_type = topics.TOPIC_TYPES[topics.IMAGE_ANNOTATIONS]
    phase = [""]

    def forward(topic: str, typename: str) -> Callable[[Any], None]:
        def on_sample(sample: Any) -> None:
            now = time.time_ns()  # receive time on the real-time clock, as hil record
            sent = sample.attachment.timestamp_ns if sample.attachment is not None else now
            sent = sent if sent >= 0 else now
            live.write_message(topic, typename, sample.data, now, sent)
            if topic == topics.FLIGHT_CONTROL:
                try:
                    phase[0] = Phase(int(decode(sample.data, typename).phase)).name
                except ValueError:
                    phase[0] = ""
            elif topic == topics.DETECTION:
                det = decode(sample.data, typename)
                box = box_annotation(stamp_ns(det.header), det, phase[0])
                live.write_message(
                    topics.IMAGE_ANNOTATIONS, box_type, encode(box, box_type), now, sent
                )

        return on_sample

    for topic, typename in topics.TOPIC_TYPES.items():
        if topic != topics.IMAGE_ANNOTATIONS:
            launcher.subscribe(topic, typename, forward(topic, typename))


def follow_progress(
    launcher: Any, keys: dict[str, bytes], on_progress: Callable[[float, str], None]
) -> None:
    """Subscribe to the bridge's states and the runner's commands, for a progress bar.

    Only the owners' publishers count (as for every node): a peer's samples could
    otherwise move the bar.
    """
    from hil import topics
    from hil.bus.transport import derived_gid
    from hil.core.controller import Phase
    from hil.msgs.cdr import decode, stamp_ns

    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]
    command_type = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
    bridge = derived_gid(keys["dji_bridge"], topics.UAV_STATE)
    runner = derived_gid(keys["jetson_runner"], topics.FLIGHT_CONTROL)
    phase = [""]

    def owned(sample: Any, gid: bytes) -> bool:
        return sample.attachment is not None and sample.attachment.gid == gid

    def on_command(sample: Any) -> None:
        if owned(sample, runner):
            value = int(decode(sample.data, command_type).phase)
            try:
                phase[0] = Phase(value).name
            except ValueError:  # a phase this release does not know: its number
                phase[0] = str(value)

    def on_state(sample: Any) -> None:
        if owned(sample, bridge):
            on_progress(stamp_ns(decode(sample.data, state_type).header) / 1e9, phase[0])

    launcher.subscribe(topics.FLIGHT_CONTROL, command_type, on_command)
    launcher.subscribe(topics.UAV_STATE, state_type, on_state)
