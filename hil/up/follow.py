"""What the launcher of ``hil up`` listens to beside the run: the progress bar, the live view.

Both only listen: a run is the same with them or without them.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

__all__ = ["follow_progress", "forward_live"]


def forward_live(launcher: Any, live: Any, start_time_ns: int = 0) -> None:
    """Hand every sample of the recording's topics to ``live`` as it arrives.

    The live view's clock is `hil land`'s: the scenario's ``[run] start_time`` plus
    stream time, here each sample's own ``header.stamp`` (the simulation's clock in
    both modes), so a run watched under ``hil up`` and under ``hil land`` shows the
    same dates. A sample without a readable stamp gets the newest stamp seen.

    No node publishes the box overlay (a recording draws it): it is drawn here from
    each detection, labelled with the phase of the runner's last command.

    Args:
        launcher: The launcher's session (``subscribe``).
        live: The sink (`hil.live.FoxgloveSink`).
        start_time_ns: The instant of stream time 0 (``Scenario.start_time_ns``).
    """
    from hil import topics
    from hil.core.controller import Phase
    from hil.msgs.cdr import decode, encode, header_stamp_ns, stamp_ns
    from hil.record import box_annotation

    box_type = topics.TOPIC_TYPES[topics.IMAGE_ANNOTATIONS]
    phase = [""]
    newest = [0]
    lock = threading.Lock()  # samples of several topics arrive on several threads

    def forward(topic: str, typename: str) -> Callable[[Any], None]:
        def on_sample(sample: Any) -> None:
            stamp = header_stamp_ns(sample.data)
            with lock:
                if stamp is None or stamp < 0:
                    stamp = newest[0]
                newest[0] = max(newest[0], stamp)
                t = start_time_ns + stamp
                live.write_message(topic, typename, sample.data, t, t)
                if topic == topics.FLIGHT_CONTROL:
                    try:
                        phase[0] = Phase(int(decode(sample.data, typename).phase)).name
                    except ValueError:
                        phase[0] = ""
                elif topic == topics.DETECTION:
                    det = decode(sample.data, typename)
                    box = box_annotation(stamp_ns(det.header), det, phase[0])
                    drawn = encode(box, box_type)
                    live.write_message(topics.IMAGE_ANNOTATIONS, box_type, drawn, t, t)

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
