"""The MCAP backend of `hil.log.reader.open_log`: a `LogReader` over the scanner.

`McapReader` scans the file once when it opens (`hil.log.mcap_scan`) and then reads
the units that hold the wanted topics and times, merged into log-time order. A
truncated file, a damaged chunk, and a channel whose schema is missing, not
``ros2msg``/``ros2idl`` or not ``cdr`` are counted as problems (with the messages
they cost) and skipped; the rest still reads.
"""

from __future__ import annotations

import heapq
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import IO

from hil.log.errors import McapRecordError
from hil.log.mcap_records import Channel, Schema
from hil.log.mcap_scan import McapScan, Unit, scan_mcap, unit_messages
from hil.log.qos import QOS_KEY
from hil.log.reader_base import (
    ROS1_DEFINITION_KEY,
    ROS1_MD5_KEY,
    LogMessage,
    LogProblem,
    LogReader,
)
from hil.log.type_learning import learn_type

__all__ = ["McapReader"]


class McapReader(LogReader):
    """A `LogReader` over an MCAP file; use `hil.log.reader.open_log` to make one.

    Attributes:
        scan: What the scan found when the file opened.
    """

    format = "mcap"

    def __init__(self, path: Path, *, strict: bool, validate: bool) -> None:
        super().__init__(path, strict=strict, validate=validate)
        self._file: IO[bytes] | None = path.open("rb")
        try:
            self.scan = scan_mcap(path, self._file)
            self._take_in(self.scan)
        except BaseException:
            self.close()
            raise

    def _take_in(self, scan: McapScan) -> None:
        self.truncated = scan.truncated
        for name, mapping in scan.metadata:
            self.metadata.setdefault(name, {}).update(mapping)
        problems = list(scan.problems)
        for d in scan.damaged:
            problems.append(LogProblem(d.kind, d.detail, None, d.offset, None, d.indexed or None))
        self._types: dict[int, str] = {}
        self._readable: set[int] = set()
        for channel in sorted(scan.channels.values(), key=lambda c: c.id):
            schema = scan.schemas.get(channel.schema_id)
            typename = schema.name if schema is not None else ""
            self.topics[channel.topic] = typename
            self._types[channel.id] = typename
            if channel.metadata.get(QOS_KEY):
                self.qos.setdefault(channel.topic, channel.metadata[QOS_KEY])
            ros1 = (channel.metadata.get(ROS1_DEFINITION_KEY), channel.metadata.get(ROS1_MD5_KEY))
            if ros1[0] and ros1[1]:
                self.ros1_definitions.setdefault(channel.topic, (ros1[0], ros1[1]))
            count = scan.counts.get(channel.id, 0)
            trouble = self._channel_trouble(channel, schema)
            if trouble is None:
                self._readable.add(channel.id)
                self.message_counts[channel.topic] = (
                    self.message_counts.get(channel.topic, 0) + count
                )
            else:
                kind, reason = trouble
                problems.append(LogProblem(kind, reason, channel.topic, None, None, count))
        for unit in scan.units:
            for channel_id in unit.channels - set(scan.channels):
                problems.append(
                    LogProblem(
                        "unknown-schema",
                        f"messages on channel {channel_id}, which has no channel record",
                        None,
                        unit.offset,
                        None,
                        None,
                    )
                )
        problems.sort(key=lambda p: -1 if p.offset is None else p.offset)
        for problem in problems:
            self._problem(problem)
        units = [u for u in scan.units if u.channels & self._readable]
        if units:
            self.start_ns = min(u.start_ns for u in units)
            self.end_ns = max(u.end_ns for u in units) + 1

    @staticmethod
    def _channel_trouble(channel: Channel, schema: Schema | None) -> tuple[str, str] | None:
        if channel.encoding != "cdr":
            return (
                "unknown-schema",
                f"message encoding {channel.encoding!r}, expected 'cdr'",
            )
        if schema is None:
            what = "no schema" if channel.schema_id == 0 else f"schema {channel.schema_id} missing"
            return ("unknown-schema", f"the channel has {what}")
        if schema.encoding not in ("ros2msg", "ros2idl"):
            return (
                "unknown-schema",
                f"schema encoding {schema.encoding!r}, expected 'ros2msg' or 'ros2idl'",
            )
        try:
            text = schema.data.decode()
        except UnicodeDecodeError:
            text = ""
        fmt = "msg" if schema.encoding == "ros2msg" else "idl"
        return learn_type(schema.name, text, fmt, compare=True)

    def messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[LogMessage]:
        """Yield messages in log-time order; see `LogReader.messages`."""
        return self._messages(topics, start_ns, end_ns, ordered=True)

    def messages_stored(self, topics: Collection[str] | None = None) -> Iterator[LogMessage]:
        """Yield messages in the order they are stored in the file (for `log_info`)."""
        return self._messages(topics, None, None, ordered=False)

    def _messages(
        self,
        topics: Collection[str] | None,
        start_ns: int | None,
        end_ns: int | None,
        *,
        ordered: bool,
    ) -> Iterator[LogMessage]:
        self._check_open()
        file = self._file
        assert file is not None  # _check_open: the file is open
        wanted_topics = self._select(topics)
        wanted = {cid for cid in self._readable if self.scan.channels[cid].topic in wanted_topics}
        lo = -1 if start_ns is None else start_ns
        hi = 2**64 if end_ns is None else end_ns
        units = [
            u for u in self.scan.units if u.channels & wanted and u.end_ns >= lo and u.start_ns < hi
        ]
        if ordered:
            units.sort(key=lambda u: (u.start_ns, u.offset))
        heap: list[tuple[int, int, int, LogMessage]] = []
        for order, unit in enumerate(units):
            while ordered and heap and heap[0][0] < unit.start_ns:
                yield heapq.heappop(heap)[3]
            for index, message in enumerate(self._load(file, unit, wanted, lo, hi)):
                if message is None:
                    continue
                if ordered:
                    heapq.heappush(heap, (message.log_time_ns, order, index, message))
                else:
                    yield message
        while heap:
            yield heapq.heappop(heap)[3]

    def _load(
        self, file: IO[bytes], unit: Unit, wanted: set[int], lo: int, hi: int
    ) -> Iterator[LogMessage | None]:
        try:
            records = list(unit_messages(file, unit))
        except McapRecordError as exc:
            self._problem(
                LogProblem("bad-chunk", str(exc), None, unit.offset, None, unit.count),
                ("unit", unit.offset),
            )
            return
        for index, (channel_id, sequence, log_time, publish_time, data) in enumerate(records):
            if channel_id not in wanted or not lo <= log_time < hi:
                yield None
                continue
            message = LogMessage(
                self.scan.channels[channel_id].topic,
                self._types[channel_id],
                log_time,
                publish_time,
                data,
                sequence,
            )
            yield self._validated(message, (unit.offset, index))

    @property
    def closed(self) -> bool:
        """Whether `close` was called (the file is released)."""
        return self._file is None

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None
