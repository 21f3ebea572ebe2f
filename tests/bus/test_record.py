"""``hil record``: live Zenoh traffic into MCAP, with `hil.bus.record.LiveRecorder`.

The end-to-end tests run ``hil record`` as a real OS process connected over loopback
to a `ZenohTransport` publisher in the test process.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from hil.bus import (
    Attachment,
    ZenohConfig,
    ZenohTransport,
    encode_attachment,
    topic_key,
)
from hil.bus.record import LOG_TIME_CLOCK, UNKNOWN_TYPE, LiveRecorder, key_expressions
from hil.cli import main as hil_main
from hil.log.reader import open_log
from hil.msgs import DETECTION, TARGET_ESTIMATE, decode, encode, header, new

from ..adapters.node_helpers import listening_peer
from ..json_contract import check_documented

DET_TOPIC = "/hil/detection"
EST_TOPIC = "/hil/target_estimate"
WAIT_S = 10.0
REPO = Path(__file__).resolve().parents[2]


def detection(n: int) -> bytes:
    return encode(new(DETECTION, header=header(n, "camera"), frame_seq=n, found=True), DETECTION)


def estimate(n: int) -> bytes:
    msg = new(TARGET_ESTIMATE, header=header(n, "camera"), frame_seq=n, valid=True)
    return encode(msg, TARGET_ESTIMATE)


@pytest.fixture
def publisher_side():
    """A peer listening on a free loopback port: ``(transport, port)``."""
    with listening_peer("test_publisher") as pair:
        yield pair


def start_recorder(out: Path, port: int, *options: str) -> subprocess.Popen[str]:
    """Start ``hil record`` as its own process, connected to ``port``."""
    cmd = [sys.executable, "-m", "hil.cli", "record", "-o", str(out)]
    cmd += ["--connect", f"tcp/127.0.0.1:{port}", "--json", *options]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=env
    )


def finish(proc: subprocess.Popen[str], timeout_s: float = 30.0) -> dict:
    """Wait for the recorder; return its JSON summary (asserting exit 0)."""
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        stdout, stderr = proc.communicate()
        pytest.fail(f"hil record did not stop; stderr: {stderr}")
    assert proc.returncode == 0, stderr
    assert "hil record: recording" in stderr
    return json.loads(stdout)


def wait_matched(proc: subprocess.Popen[str], *pubs) -> None:
    for pub in pubs:
        if not pub.wait_matched(WAIT_S):
            proc.kill()
            _, stderr = proc.communicate()
            pytest.fail(f"the recorder never subscribed to {pub.topic}; stderr: {stderr}")


def messages_by_topic(path: Path) -> dict[str, list]:
    with open_log(path, strict=True) as log:
        got: dict[str, list] = {}
        for message in log.messages():
            got.setdefault(message.topic, []).append(message)
        assert log.problem_count == 0
    return got


def assert_indexed(path: Path, *, chunks: bool = True) -> None:
    """The file ends with a summary: statistics, chunk indexes (a clean close)."""
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert summary.statistics is not None
    assert bool(summary.chunk_indexes) == chunks


# --- end to end: a real hil record process ---------------------------------------------


def test_records_all_topics_with_types_publish_times_and_nothing_lost(tmp_path, publisher_side):
    bus, port = publisher_side
    out = tmp_path / "live.mcap"
    n = 40
    proc = start_recorder(out, port, "--duration", "2.5")
    det = bus.publisher(DET_TOPIC, DETECTION)
    est = bus.publisher(EST_TOPIC, TARGET_ESTIMATE)
    wait_matched(proc, det, est)
    before = time.time_ns()
    for i in range(1, n + 1):
        det.publish(detection(i), 1_000_000_000 + i)
        est.publish(estimate(i), 2_000_000_000 + i)
    summary = finish(proc)
    after = time.time_ns()

    assert summary["messages"] == 2 * n
    assert summary["lost"] == 0
    assert summary["stopped_by"] == "duration"
    assert summary["key_exprs"] == ["0/**"]
    assert summary["log_time_clock"] == LOG_TIME_CLOCK == "realtime"
    for topic, typename, pub in ((DET_TOPIC, DETECTION, det), (EST_TOPIC, TARGET_ESTIMATE, est)):
        entry = summary["topics"][topic]
        assert (entry["type"], entry["messages"], entry["lost"]) == (typename, n, 0)
        assert entry["publishers"] == [
            {
                "gid": pub.gid.hex(),
                "received": n,
                "lost": 0,
                "duplicates": 0,
                "reordered": 0,
                "first_seq": 1,
                "last_seq": n,
            }
        ]

    assert_indexed(out)
    got = messages_by_topic(out)
    assert set(got) == {DET_TOPIC, EST_TOPIC}
    expected = ((DET_TOPIC, DETECTION, 1_000_000_000), (EST_TOPIC, TARGET_ESTIMATE, 2_000_000_000))
    for topic, typename, base in expected:
        msgs = got[topic]
        assert len(msgs) == n
        assert {m.typename for m in msgs} == {typename}
        assert [m.publish_time_ns for m in msgs] == [base + i for i in range(1, n + 1)]
        assert [decode(m.data, typename).frame_seq for m in msgs] == list(range(1, n + 1))
        # log_time: the recorder's real-time clock when the sample arrived.
        assert all(before <= m.log_time_ns <= after for m in msgs)


def test_topics_filter_and_skipped_sequence_numbers_reported_as_lost(tmp_path, publisher_side):
    bus, port = publisher_side
    out = tmp_path / "filtered.mcap"
    proc = start_recorder(out, port, "--topics", f"{DET_TOPIC},/not/published", "--duration", "2")
    det = bus.publisher(DET_TOPIC, DETECTION)
    other = bus.publisher(EST_TOPIC, TARGET_ESTIMATE)  # not asked for
    wait_matched(proc, det)
    for i in range(1, 6):
        det.publish(detection(i), i)
        other.publish(estimate(i), i)
    det.skip(3)  # seq 6, 7, 8 never sent
    for i in range(9, 14):
        det.publish(detection(i), i)
    summary = finish(proc)

    assert summary["key_exprs"] == ["0/hil/detection/*/*", "0/not/published/*/*"]
    assert list(summary["topics"]) == [DET_TOPIC]
    entry = summary["topics"][DET_TOPIC]
    assert (entry["messages"], entry["lost"]) == (10, 3)
    assert entry["publishers"][0]["gid"] == det.gid.hex()
    assert (entry["publishers"][0]["first_seq"], entry["publishers"][0]["last_seq"]) == (1, 13)
    assert summary["lost"] == 3
    got = messages_by_topic(out)
    assert list(got) == [DET_TOPIC]
    assert [m.publish_time_ns for m in got[DET_TOPIC]] == [1, 2, 3, 4, 5, 9, 10, 11, 12, 13]


def test_sigterm_mid_recording_leaves_a_complete_indexed_mcap(tmp_path, publisher_side):
    """SIGTERM while samples stream in: the file is closed whole (summary, indexes) and
    holds an unbroken run from the first sample, exactly the messages its summary
    counts. Nothing here depends on how far the recording got: no sleep decides it."""
    import threading

    bus, port = publisher_side
    out = tmp_path / "stopped.mcap"
    proc = start_recorder(out, port)  # no --duration: until a signal
    det = bus.publisher(DET_TOPIC, DETECTION)
    wait_matched(proc, det)
    sent = 0
    done = threading.Event()

    def stream() -> None:
        nonlocal sent
        while not done.is_set():
            det.publish(detection(sent + 1), sent + 1)
            sent += 1
            done.wait(0.005)

    streamer = threading.Thread(target=stream, daemon=True)
    streamer.start()
    try:
        deadline = time.monotonic() + WAIT_S
        while sent < 50 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert proc.poll() is None, "the recorder stopped by itself"
        proc.send_signal(signal.SIGTERM)
        summary = finish(proc)
    finally:
        done.set()
        streamer.join(timeout=WAIT_S)
    assert summary["stopped_by"] == "signal"
    assert summary["lost"] == 0
    assert_indexed(out)
    got = messages_by_topic(out).get(DET_TOPIC, [])
    assert summary["messages"] == len(got) > 0
    assert [m.publish_time_ns for m in got] == list(range(1, len(got) + 1))


def _chattr(path: Path, flag: str) -> bool:
    done = subprocess.run(["chattr", flag, str(path)], capture_output=True, check=False)
    return done.returncode == 0


def test_a_file_made_unwritable_mid_recording_ends_it_with_one_line_and_exit_1(
    tmp_path, publisher_side
):
    """``chattr +i`` on the file as it is written: hil record stops within about a
    second of the first failed write (the writer puts a chunk on the disk every
    second), prints the error as one line naming the file and the errno, and exits 1
    long before its duration."""
    import shutil
    import threading

    if shutil.which("chattr") is None:
        pytest.skip("no chattr to make the recording immutable")
    probe = tmp_path / "probe"
    probe.write_bytes(b"")
    if not _chattr(probe, "+i"):
        pytest.skip("chattr +i refused here (not root, or the filesystem lacks it)")
    _chattr(probe, "-i")
    bus, port = publisher_side
    out = tmp_path / "cut.mcap"
    proc = start_recorder(out, port, "--duration", "60")
    det = bus.publisher(DET_TOPIC, DETECTION)
    wait_matched(proc, det)
    done = threading.Event()

    def stream() -> None:
        n = 0
        while not done.is_set():
            n += 1
            det.publish(detection(n), n)
            done.wait(0.005)

    streamer = threading.Thread(target=stream, daemon=True)
    streamer.start()
    try:
        time.sleep(1.5)  # a chunk or more on the disk
        assert proc.poll() is None, "the recorder stopped by itself"
        assert _chattr(out, "+i")
        made = time.monotonic()
        try:
            stdout, stderr = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
            pytest.fail(f"hil record did not stop on the write error; stderr: {stderr}")
        ended = time.monotonic() - made
    finally:
        done.set()
        streamer.join(timeout=WAIT_S)
        _chattr(out, "-i")
        if proc.poll() is None:
            proc.kill()
    print(f"\nfile immutable: hil record ended {ended:.2f} s later; stderr: {stderr!r}")
    assert proc.returncode == 1, stderr
    assert "Traceback" not in stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines[0].startswith("hil record: recording"), lines
    assert len(lines) == 2, lines
    assert lines[1].startswith(f"hil record: cannot write {out}: [Errno 1] (EPERM)"), lines
    # One chunk period (1 s) for the writer to meet the error, the poll, the close.
    assert ended < 3.0, ended
    summary = json.loads(stdout)
    assert summary["stopped_by"] == "write_error"
    assert summary["messages"] > 0


# --- bad input: one line, exit 2 ----------------------------------------------------


def test_bad_connect_endpoint_is_one_line_and_exit_2(tmp_path):
    out = tmp_path / "x.mcap"
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "record", "-o", str(out), "--connect", "tcp/nohost"],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=30,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ")
    assert "tcp/nohost" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        (["--duration", "0"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--topics", "/bad//name"], "bad topic name"),
        (["--topics", "/ok,9bad"], "bad topic name"),
        (["--listen", "foo/bar"], "unknown protocol"),
        (["--mode", "client"], "client mode"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(tmp_path, capsys, options, needle):
    out = tmp_path / "x.mcap"
    assert hil_main(["record", "-o", str(out), *options]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("error: ")
    assert needle in err[0]
    assert not out.exists()


def test_missing_folder_is_exit_2(tmp_path, capsys):
    assert hil_main(["record", "-o", str(tmp_path / "no" / "x.mcap"), "--duration", "1"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_refuses_to_overwrite_without_force(tmp_path, capsys):
    out = tmp_path / "old.mcap"
    out.write_bytes(b"keep me")
    assert hil_main(["record", "-o", str(out), "--duration", "0.2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "already exists" in err[0]
    assert "--force" in err[0]
    assert out.read_bytes() == b"keep me"

    assert hil_main(["record", "-o", str(out), "--duration", "0.2", "--force", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    check_documented(summary)
    assert (summary["messages"], summary["stopped_by"]) == (0, "duration")
    assert_indexed(out, chunks=False)  # nothing recorded: no chunk, still a summary
    assert messages_by_topic(out) == {}


# --- LiveRecorder without a network ------------------------------------------------------


def test_key_expressions():
    assert key_expressions() == ("0/**",)
    assert key_expressions((), 3) == ("3/**",)
    assert key_expressions(["hil/detection", "/hil/detection", "/a"]) == (
        "0/hil/detection/*/*",
        "0/a/*/*",
    )


def test_handle_writes_known_types_and_skips_the_rest(tmp_path):
    out = tmp_path / "direct.mcap"
    gid = bytes(range(16))
    clock = iter(range(100, 200))
    with LiveRecorder(out, clock=lambda: next(clock)) as rec:
        key = topic_key(DET_TOPIC, DETECTION)
        assert rec.handle(key, detection(1), encode_attachment(1, 11, gid))
        assert rec.handle(key, detection(3), encode_attachment(3, 13, gid))  # 2 lost
        assert rec.handle(key, detection(4), None)  # no attachment: publish = log time
        assert rec.handle(key, detection(5), b"short")  # malformed: likewise
        unknown = "0/some/topic/other_msgs::msg::dds_::Thing_/RIHS01_" + "0" * 64
        assert not rec.handle(unknown, b"\x00\x01\x00\x00", encode_attachment(1, 1, gid))
        other_hash = key.rsplit("/", 1)[0] + "/RIHS01_" + "f" * 64
        assert not rec.handle(other_hash, detection(6), encode_attachment(1, 1, gid))
        # the same topic with a second type
        wrong = topic_key(DET_TOPIC, TARGET_ESTIMATE).replace("target_estimate", "detection")
        assert not rec.handle(wrong, estimate(1), encode_attachment(1, 1, gid))
        assert not rec.handle("0/not-rmw", b"", None)
    summary = rec.summary()
    assert rec.closed
    assert summary.stopped_by == "caller"
    assert (summary.messages, summary.lost, summary.not_rmw) == (4, 1, 1)
    topic = summary.topic(DET_TOPIC)
    assert topic is not None
    assert (topic.messages, topic.lost, topic.bad_attachments) == (4, 1, 2)
    assert [p.gid for p in topic.publishers] == [gid]
    reasons = {(s.topic, s.reason.split(" (")[0]): s.count for s in summary.skipped}
    assert reasons == {
        ("/some/topic", UNKNOWN_TYPE): 1,
        (DET_TOPIC, "type hash differs from hil's"): 1,
        (DET_TOPIC, "topic already recorded with another type"): 1,
    }
    assert summary.skipped_total == 3
    text = summary.format()
    assert "recorded 4 messages on 1 topic into" in text
    assert "; lost 1" in text
    assert f"skipped 1 on /some/topic (other_msgs/msg/Thing): {UNKNOWN_TYPE}" in text
    assert json.loads(json.dumps(summary.to_json()))["topics"][DET_TOPIC]["bad_attachments"] == 2

    msgs = messages_by_topic(out)[DET_TOPIC]
    assert [(m.log_time_ns, m.publish_time_ns) for m in msgs] == [
        (100, 11),
        (101, 13),
        (102, 102),
        (103, 103),
    ]
    assert [m.sequence for m in msgs] == [1, 2, 3, 4]
    assert not rec.handle(topic_key(DET_TOPIC, DETECTION), detection(7), None)  # closed


def test_in_process_pair_records_over_zenoh(tmp_path, publisher_side):
    bus, port = publisher_side
    out = tmp_path / "pair.mcap"
    config = ZenohConfig.loopback(0, connect=[f"tcp/127.0.0.1:{port}"])
    with ZenohTransport(config, node="recorder") as rbus:
        rec = LiveRecorder(out, rbus, topics=[DET_TOPIC])
        rec.start()
        pub = bus.publisher(DET_TOPIC, DETECTION)
        assert pub.wait_matched(WAIT_S)
        for i in range(1, 11):
            pub.put(detection(i), Attachment(i, i, pub.gid))
        deadline = time.monotonic() + WAIT_S
        while rec.message_count < 10 and time.monotonic() < deadline:
            time.sleep(0.01)
        summary = rec.close("caller")
    assert (summary.messages, summary.lost) == (10, 0)
    assert len(messages_by_topic(out)[DET_TOPIC]) == 10
