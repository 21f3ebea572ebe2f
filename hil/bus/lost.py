"""Lost-message counting from attachment sequence numbers (docs/architecture.md §7).

Every rmw_zenoh publisher numbers its samples 1, 2, 3, ... and stamps its GID on
each. `LossCounter` keeps, per GID, the set of sequence numbers received (as merged
intervals, so memory grows with the number of gaps, not of samples) and defines:

* **lost**: numbers in ``[first, highest]`` never received, where ``first`` is 1 when
  the counter was told the stream starts at 1 (``from_first=True``) and otherwise the
  lowest number seen (a subscriber that joins late has not lost what came before).
  A gap of k is k lost; a late sample that fills a gap is no longer lost.
* **duplicates**: samples whose number was already received.
* **reordered**: samples that arrived after a higher number from the same publisher.

Example:
    >>> from hil.bus.attachment import Attachment
    >>> counter = LossCounter()
    >>> gid = bytes(16)
    >>> for seq in (1, 2, 5, 4, 4):
    ...     _ = counter.observe(Attachment(seq, 0, gid))
    >>> counter.lost_total, counter.duplicates_total, counter.reordered_total
    (1, 1, 1)
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

from hil.bus.attachment import Attachment

__all__ = ["LossCounter", "PublisherStats"]


@dataclass(frozen=True)
class PublisherStats:
    """What one publisher's sequence numbers say.

    Attributes:
        gid: The publisher GID.
        received: Samples observed, duplicates included.
        lost: Numbers in the expected range never received.
        duplicates: Samples whose number had already been received.
        reordered: Samples that arrived after a higher number.
        first_seq: The start of the expected range (1, or the lowest seen).
        last_seq: The highest number seen.
    """

    gid: bytes
    received: int
    lost: int
    duplicates: int
    reordered: int
    first_seq: int
    last_seq: int


@dataclass
class _Track:
    """The received numbers of one GID, as sorted disjoint closed intervals."""

    starts: list[int] = field(default_factory=list)
    ends: list[int] = field(default_factory=list)
    distinct: int = 0
    received: int = 0
    duplicates: int = 0
    reordered: int = 0

    def add(self, seq: int) -> bool:
        """Record ``seq``; return False if it was already there (a duplicate)."""
        i = bisect.bisect_right(self.starts, seq) - 1
        if i >= 0 and seq <= self.ends[i]:
            return False
        joins_left = i >= 0 and self.ends[i] == seq - 1
        joins_right = i + 1 < len(self.starts) and self.starts[i + 1] == seq + 1
        if joins_left and joins_right:
            self.ends[i] = self.ends[i + 1]
            del self.starts[i + 1], self.ends[i + 1]
        elif joins_left:
            self.ends[i] = seq
        elif joins_right:
            self.starts[i + 1] = seq
        else:
            self.starts.insert(i + 1, seq)
            self.ends.insert(i + 1, seq)
        self.distinct += 1
        return True

    def low(self, first: int | None) -> int:
        """The start of the expected range: ``first``, or the lowest number received."""
        return self.starts[0] if first is None else min(first, self.starts[0])

    def lost(self, first: int | None) -> int:
        """Numbers in ``[low, highest]`` not received."""
        if not self.starts:
            return 0
        return self.ends[-1] - self.low(first) + 1 - self.distinct


class LossCounter:
    """Count lost, duplicated and reordered samples per publisher GID.

    Args:
        from_first: Treat each publisher's stream as starting at sequence number 1,
            so samples missed before the first one received count as lost. Use it
            when the subscriber is known to be up before the publishers start
            (``hil up`` waits for readiness); leave it off for late joiners.
    """

    def __init__(self, *, from_first: bool = False) -> None:
        self.from_first = from_first
        self._tracks: dict[bytes, _Track] = {}

    def observe(self, attachment: Attachment) -> int:
        """Record one sample's attachment.

        Args:
            attachment: The sample's attachment.

        Returns:
            How many numbers this sample showed to be missing (k for a gap of k
            before it, 0 for an in-order sample, negative when a late sample
            filled a gap).
        """
        track = self._tracks.setdefault(attachment.gid, _Track())
        first = 1 if self.from_first else None
        before = track.lost(first)
        track.received += 1
        highest = track.ends[-1] if track.ends else None
        if not track.add(attachment.seq):
            track.duplicates += 1
        elif highest is not None and attachment.seq < highest:
            track.reordered += 1
        return track.lost(first) - before

    def stats(self, gid: bytes) -> PublisherStats:
        """Return the counts of one publisher.

        Args:
            gid: Its GID.

        Returns:
            The counts (all zero for a GID never seen).
        """
        track = self._tracks.get(gid, _Track())
        first = 1 if self.from_first else None
        return PublisherStats(
            gid=gid,
            received=track.received,
            lost=track.lost(first),
            duplicates=track.duplicates,
            reordered=track.reordered,
            first_seq=track.low(first) if track.starts else 0,
            last_seq=track.ends[-1] if track.ends else 0,
        )

    def publishers(self) -> tuple[PublisherStats, ...]:
        """Return every publisher's counts, in the order they were first seen."""
        return tuple(self.stats(gid) for gid in self._tracks)

    @property
    def lost_total(self) -> int:
        """Lost samples over all publishers."""
        return sum(stats.lost for stats in self.publishers())

    @property
    def duplicates_total(self) -> int:
        """Duplicated samples over all publishers."""
        return sum(track.duplicates for track in self._tracks.values())

    @property
    def reordered_total(self) -> int:
        """Reordered samples over all publishers."""
        return sum(track.reordered for track in self._tracks.values())

    @property
    def received_total(self) -> int:
        """Samples observed over all publishers, duplicates included."""
        return sum(track.received for track in self._tracks.values())
