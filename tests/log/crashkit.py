"""Kill a recording process with SIGKILL and check what `recover` gets back.

Run as a script, this is the child: it patches `McapWriter.write_message` to
report every message it accepted (after the call returns) as one line on the file
descriptor given first, then either runs a ``hil`` command (``-- land ...``,
``-- record ...``: the real command, only observed) or writes synthetic messages
itself (``--synthetic OUT SEED``) the way the recorders do. The first line is
``open`` once the writer's file exists.

A line is ``<log ns> <publish ns> <topic> <blake2b-64 of the data>``. The parent
side (`run_and_kill`) starts a child, kills it at a moment, recovers the file and
compares: what came back must be the first messages handed, byte for byte, and
hold every one logged more than the writer's log-time bound before the last.
Used by tests/log/test_crash.py and tools/bench_crash.py.
"""

from __future__ import annotations

import hashlib
import os
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mcap.reader import make_reader

#: The writer's default log-time bound: a SIGKILL may lose what was logged within it.
BOUND_NS = 1_000_000_000
ROOT = Path(__file__).resolve().parents[2]


def digest(data: bytes) -> str:
    return hashlib.blake2b(data, digest_size=8).hexdigest()


# --- the child ---------------------------------------------------------------------


def _patch(fd: int) -> None:
    from hil.log.writer import McapWriter

    out = os.fdopen(fd, "w", buffering=1)
    lock = threading.Lock()
    original_open = McapWriter.open
    original_write = McapWriter.write_message

    def open_(self: McapWriter) -> None:
        original_open(self)
        with lock:
            out.write("open\n")

    def write_message(
        self: McapWriter, topic: str, typename: str, data: bytes, log_ns: int, pub_ns: int
    ) -> None:
        original_write(self, topic, typename, data, log_ns, pub_ns)
        with lock:  # one line per write; a line is in the pipe once written
            out.write(f"{log_ns} {pub_ns} {topic} {digest(bytes(data))}\n")

    McapWriter.open = open_  # type: ignore[method-assign]
    McapWriter.write_message = write_message  # type: ignore[method-assign]


def _synthetic(out: str, seed: int) -> None:
    """Write messages forever, the way `hil record` does: CDR, a few topics, paced.

    Log time runs at 1x to 10x wall time by turns, so that chunks close on the log
    bound, on the wall bound and (large images) on the size bound.
    """
    from hil.log.writer import McapWriter
    from hil.msgs import COMPRESSED_IMAGE, DETECTION, UAV_STATE, encode, header, new

    rng = random.Random(seed)
    t = 1_000_000_000
    encode(new(DETECTION, header=header(0)), DETECTION)  # builds the typestore first
    with McapWriter(out, metadata={"seed": str(seed)}, chunk_size=256 * 1024) as w:
        for step in range(10**9):
            speed = (1, 3, 10)[(step // 40) % 3]
            hdr = header(t, "camera_optical")
            size = rng.choice((200, 5_000, 60_000))
            image = new(COMPRESSED_IMAGE, header=hdr, format="jpeg", data=rng.randbytes(size))
            w.write_message(
                "/camera/image/compressed", COMPRESSED_IMAGE, encode(image, COMPRESSED_IMAGE), t, t
            )
            det = new(DETECTION, header=hdr, frame_seq=step, found=step % 2 == 0, xmin=rng.random())
            # Outputs stamped later than the frame, as hil land's are.
            late = t + rng.randrange(50_000_000)
            w.write_message("/hil/detection", DETECTION, encode(det, DETECTION), late, late)
            state = new(UAV_STATE, header=hdr, frame_seq=step, altitude_m=rng.random())
            w.write_message("/uav/state", UAV_STATE, encode(state, UAV_STATE), t, t)
            time.sleep(0.01)
            t += 10_000_000 * speed


def child(argv: list[str]) -> int:
    fd = int(argv[0])
    _patch(fd)
    rest = argv[1:]
    if rest[0] == "--synthetic":
        _synthetic(rest[1], int(rest[2]))
        return 0
    from hil.cli import main

    return main(rest[1:] if rest[0] == "--" else rest)


# --- the parent --------------------------------------------------------------------


@dataclass(frozen=True)
class Handed:
    """One message the child's writer accepted."""

    log_ns: int
    pub_ns: int
    topic: str
    digest: str


@dataclass(frozen=True)
class Outcome:
    """One kill: what was handed, what came back, what `recover` said."""

    handed: list[Handed]
    recovered: list[Handed]
    exit_code: int
    truncated: bool
    report: dict[str, object]
    killed_after_s: float

    @property
    def gap_ns(self) -> int | None:
        """Log time from the last recovered message to the last accepted one.

        The last accepted is the latest of what was handed and what came back (a
        message accepted just before the kill may not have been reported).
        """
        kept = max((r.log_ns for r in self.recovered), default=None)
        if kept is None:
            return None
        return max(kept, *(h.log_ns for h in self.handed)) - kept


def _reader(
    stream: object, lines: list[str], ready: threading.Event, first: threading.Event
) -> None:
    for line in stream:  # type: ignore[attr-defined]
        if line == "open\n":
            ready.set()
        else:
            lines.append(line)
            first.set()
    ready.set()
    first.set()


def run_and_kill(
    args: list[str],
    out: Path,
    kill_after_s: float,
    recovered: Path,
    *,
    from_first: bool = False,
    at_log_s: float | None = None,
    on_open: Callable[[], object] | None = None,
    on_kill: Callable[[int], object] | None = None,
) -> Outcome:
    """Start the child with ``args``, SIGKILL it ``kill_after_s`` after its file opens.

    Args:
        args: The child's arguments (after the pipe's descriptor).
        out: The file it records.
        kill_after_s: When to kill it, after its writer opened the file.
        recovered: Where `recover` writes.
        from_first: Count ``kill_after_s`` from the first message handed instead.
        at_log_s: Instead of a wall-clock delay, kill as soon as the writer has been
            handed a message this many seconds of log time after its first one: the
            same place in a run on a fast machine and a slow one (a landing that runs
            ten times faster than real time could end before a fixed delay).
        on_open: Called once the child's writer has opened the file.
        on_kill: Called with the real-time clock (ns) at the kill.

    Returns:
        The outcome; `check` judges it.
    """
    from hil.log import recover

    read_fd, write_fd = os.pipe()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, __file__, str(write_fd), *args],
        pass_fds=(write_fd,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        cwd=out.parent,
    )
    os.close(write_fd)
    lines: list[str] = []
    ready, first = threading.Event(), threading.Event()
    stream = os.fdopen(read_fd)
    thread = threading.Thread(target=_reader, args=(stream, lines, ready, first), daemon=True)
    thread.start()
    if on_open is not None:
        ready.wait(60)
        on_open()
    if not (first if from_first else ready).wait(60):
        proc.kill()
        raise AssertionError(f"the child did not start writing: {args}")
    t0 = time.monotonic()
    if at_log_s is None:
        time.sleep(kill_after_s)
    else:
        first_ns = _parse(lines[0]).log_ns
        at_ns = first_ns + round(at_log_s * 1e9)
        seen = 0
        while proc.poll() is None and time.monotonic() - t0 < 60:
            if any(_parse(line).log_ns >= at_ns for line in lines[seen:]):
                break
            seen = max(0, len(lines) - 1)
            time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    if on_kill is not None:
        on_kill(time.time_ns())
    proc.wait()
    killed_after = time.monotonic() - t0
    thread.join()
    stream.close()
    handed = [_parse(line) for line in lines]
    report = recover(out, recovered)
    with recovered.open("rb") as f:
        reader = make_reader(f)
        back = [
            Handed(m.log_time, m.publish_time, c.topic, digest(m.data))
            for _, c, m in reader.iter_messages(log_time_order=False)
        ]
    return Outcome(handed, back, report.exit_code, report.truncated, report.to_json(), killed_after)


def _parse(line: str) -> Handed:
    log_ns, pub_ns, topic, dig = line.split()
    return Handed(int(log_ns), int(pub_ns), topic, dig)


def check(outcome: Outcome, bound_ns: int = BOUND_NS) -> None:
    """Assert the crash bound: a prefix of what was handed, short by less than the bound.

    The child reports a message after the writer accepted it, so at most one
    accepted message may be missing from ``handed`` (killed between the two).
    """
    handed, back = outcome.handed, outcome.recovered
    assert len(back) <= len(handed) + 1, (len(back), len(handed))
    assert back[: len(handed)] == handed[: len(back)], "not the first messages handed"
    if handed:
        last = handed[-1].log_ns
        missing = handed[len(back) :]
        older = [h for h in missing if h.log_ns <= last - bound_ns]
        assert not older, f"{len(older)} lost messages older than the bound: {older[:3]}"
    assert outcome.truncated, outcome.report
    assert outcome.exit_code == (3 if back else 1), outcome.report
    assert outcome.report["open_chunk_lost"] is True


if __name__ == "__main__":
    sys.exit(child(sys.argv[1:]))
