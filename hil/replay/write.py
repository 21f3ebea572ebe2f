"""``hil replay --out``: the log's messages plus the replayed outputs, in one MCAP file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hil.log.reader import LogMessage, open_log
from hil.pipeline import StepResult
from hil.replay.result import ReplayError, ReplayResult
from hil.replay.session import replay

__all__ = ["REPLAY_PREFIX", "write_replay"]

#: Prefix of the replayed outputs in a ``--out`` file, beside the recorded ones.
REPLAY_PREFIX = "/replay"


def write_replay(
    log_path: str | Path, out_path: str | Path, *, overwrite: bool = False, **kwargs: Any
) -> ReplayResult:
    """Replay a log and write its messages plus the replayed outputs to an MCAP file.

    The recorded streams keep their topics; the replayed outputs go under
    `REPLAY_PREFIX` (``/replay/dji/flight_control`` beside ``/dji/flight_control``),
    so Foxglove shows both side by side.

    Args:
        log_path: The log to replay.
        out_path: The MCAP file to write.
        overwrite: Replace an existing file.
        **kwargs: Passed to `replay`.

    Returns:
        The replay's result.
    """
    from hil.log.writer import McapWriter

    if Path(out_path).exists() and Path(out_path).resolve() == Path(log_path).resolve():
        raise ReplayError(f"--out {out_path} is the log being replayed; choose another path")
    meta = {"replay_of": str(log_path)}
    # Written from a log as fast as it reads: chunks by size alone, no fsync.
    with McapWriter(
        out_path,
        overwrite=overwrite,
        metadata=meta,
        chunk_log_s=None,
        chunk_wall_s=None,
        fsync=False,
    ) as writer:
        with open_log(log_path, strict=bool(kwargs.get("strict", False))) as reader:
            for msg in reader.messages():
                writer.write_message(
                    msg.topic, msg.typename, msg.data, msg.log_time_ns, msg.publish_time_ns
                )

        also = kwargs.pop("on_step", None)

        def sink(
            result: StepResult, encoded: list[tuple[str, str, bytes]], frame: LogMessage
        ) -> None:
            # At the frame's log time, beside the recorded outputs on the same timeline.
            log_ns = frame.log_time_ns
            for topic, typename, data in encoded:
                writer.write_message(REPLAY_PREFIX + topic, typename, data, log_ns, log_ns)
            if also is not None:
                also(result, encoded, frame)

        return replay(log_path, on_step=sink, **kwargs)
