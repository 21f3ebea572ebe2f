"""The virtual camera playing a log or a video file, as a real process over loopback Zenoh.

The camera runs as ``hil node virtual-camera --source log:PATH|video:PATH``; the test
is a Zenoh peer it connects to, subscribed to both image topics and the camera info.
Videos are written with OpenCV's ``VideoWriter`` (MJPG in an AVI, which needs no
codec beyond OpenCV's own); the log is the committed fixture.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from hil import topics
from hil.cli import main as hil_main
from hil.log.reader import open_log
from hil.log.writer import McapWriter
from hil.msgs import decode, stamp_ns
from hil.sim.codec import decode_frame

from .node_helpers import WAIT_S, kill_group, listening_peer
from .test_nodes import zenoh_ok  # noqa: F401 (a fixture)

ROOT = Path(__file__).resolve().parents[2]
FIXTURE_LOG = ROOT / "fixtures" / "logs" / "landing.mcap"
IMAGE_TOPICS = (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW)


@dataclass
class Received:
    """What the test's peer got: (arrival, topic, attachment seq, decoded message)."""

    images: list[tuple[float, str, int, Any]] = field(default_factory=list)
    data: dict[int, bytes] = field(default_factory=dict)  # attachment seq → CDR
    infos: list[tuple[int, Any]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_image(self, sample: Any) -> None:
        msg = decode(sample.data, sample.typename)
        seq = sample.attachment.seq if sample.attachment is not None else -1
        with self.lock:
            self.images.append((time.monotonic(), sample.topic, seq, msg))
            self.data[seq] = sample.data

    def on_info(self, sample: Any) -> None:
        msg = decode(sample.data, sample.typename)
        with self.lock:
            self.infos.append((sample.attachment.seq, msg))


def play(tmp_path: Path, source: str, *extra: str) -> tuple[Received, dict[str, Any], float]:
    """Run the camera on ``source`` to its end; return what arrived, its report, wall s."""
    got = Received()
    report = tmp_path / "camera.json"
    with listening_peer("camera_tester") as (bus, port):
        cmd = [sys.executable, "-m", "hil.cli", "node", "virtual-camera", "--source", source]
        cmd += ["--connect", f"tcp/127.0.0.1:{port}", "--report", str(report), *extra]
        for topic in IMAGE_TOPICS:
            bus.subscribe(topic, topics.TOPIC_TYPES[topic], got.on_image)
        bus.subscribe(topics.CAMERA_INFO, topics.TOPIC_TYPES[topics.CAMERA_INFO], got.on_info)
        proc = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
        )
        t0 = time.monotonic()
        try:
            _, err = proc.communicate(timeout=60)
            wall = time.monotonic() - t0
            assert proc.returncode == 0, err.decode()
            summary = json.loads(report.read_text())
            # The last samples may still be on their way: wait for every one published.
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline:
                with got.lock:
                    if min(len(got.images), len(got.infos)) >= summary["frames_published"]:
                        break
                time.sleep(0.01)
        finally:
            kill_group(proc)
    return got, summary, wall


def write_video(path: Path, frames: int, fps: float, size: tuple[int, int]) -> list[float]:
    """Write an MJPG AVI whose frame ``i`` is a flat grey of level ``10 + 8 i``."""
    width, height = size
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (width, height))
    assert writer.isOpened(), "OpenCV cannot write MJPG here"
    levels = []
    for i in range(frames):
        level = 10 + 8 * i
        writer.write(np.full((height, width, 3), level, dtype=np.uint8))
        levels.append(float(level))
    writer.release()
    return levels


def image_of(msg: Any, topic: str) -> np.ndarray:
    if topic == topics.CAMERA_IMAGE:
        return decode_frame(msg.format, bytes(msg.data))
    return np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.width, 3)


@pytest.mark.usefixtures("zenoh_ok")
@pytest.mark.parametrize(
    ("quality", "topic"), [(0, topics.CAMERA_IMAGE_RAW), (80, topics.CAMERA_IMAGE)]
)
def test_a_video_file_is_published_frame_by_frame_at_its_fps(tmp_path, quality, topic):
    fps, count, size = 20.0, 24, (96, 64)
    video = tmp_path / "clip.avi"
    levels = write_video(video, count, fps, size)
    got, report, wall = play(tmp_path, f"video:{video}", "--jpeg-quality", str(quality))
    images = sorted(got.images, key=lambda r: r[2])
    assert [r[2] for r in images] == list(range(1, count + 1))  # each frame once, seq n + 1
    assert {r[1] for r in images} == {topic}
    stamps = [stamp_ns(m.header) for *_, m in images]
    assert stamps == [round(i * 1e9 / fps) for i in range(count)]
    for (_, t, _, msg), level in zip(images, levels, strict=True):
        img = image_of(msg, t)
        assert img.shape == (size[1], size[0], 3)
        assert abs(float(img.mean()) - level) < 4.0  # the right frame, through MJPG (+ JPEG)
    if topic == topics.CAMERA_IMAGE_RAW:
        assert all(m.encoding == "bgr8" and m.step == 3 * size[0] for *_, m in images)
    else:
        assert all(m.format == "jpeg" for *_, m in images)
    # At the file's timing: 50 ms apart (the median, robust to a slow first put), 23
    # periods from the first to the last frame.
    span = images[-1][0] - images[0][0]
    gap = float(np.median(np.diff([r[0] for r in images])))
    print(
        f"\nvideo q{quality}: {len(images)} frames, first to last {span:.3f} s "
        f"(process {wall:.2f} s), max lag {report['max_lag_ms']:.1f} ms"
    )
    assert 0.7 / fps <= gap <= 1.3 / fps
    assert span <= (count - 1) / fps + 1.0
    # Camera info goes with every frame, same seq and stamp, sized like the video.
    infos = dict(got.infos)
    assert sorted(infos) == list(range(1, count + 1))
    for _, _, seq, msg in images:
        info = infos[seq]
        assert (info.width, info.height) == size
        assert stamp_ns(info.header) == stamp_ns(msg.header)
    assert report["frames_published"] == count
    assert report["ended"] is True
    assert report["video_fps"] == fps


@pytest.mark.usefixtures("zenoh_ok")
def test_a_looped_video_keeps_its_stamps_increasing_and_rate_speeds_it_up(tmp_path):
    fps, count = 10.0, 6
    video = tmp_path / "clip.avi"
    write_video(video, count, fps, (32, 32))
    camera = [sys.executable, "-m", "hil.cli", "node", "virtual-camera", "--source"]
    got = Received()
    with listening_peer("camera_tester") as (bus, port):
        bus.subscribe(
            topics.CAMERA_IMAGE_RAW, topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW], got.on_image
        )
        proc = subprocess.Popen(
            [*camera, f"video:{video}", "--loop", "--rate", "4", "--jpeg-quality", "0",
             "--connect", f"tcp/127.0.0.1:{port}", "--report", str(tmp_path / "r.json")],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
        )  # fmt: skip
        try:
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline:
                with got.lock:
                    if len(got.images) >= 3 * count:
                        break
                assert proc.poll() is None, proc.communicate()[1].decode()
                time.sleep(0.02)
            proc.terminate()
            _, err = proc.communicate(timeout=WAIT_S)
            assert proc.returncode == 0, err.decode()
        finally:
            kill_group(proc)
    with got.lock:
        images = sorted(got.images, key=lambda r: r[2])
    report = json.loads((tmp_path / "r.json").read_text())
    assert len(images) >= 3 * count
    assert report["passes"] >= 3
    assert report["ended"] is False  # stopped by SIGTERM, not by the end of the source
    seqs = [r[2] for r in images]
    stamps = [stamp_ns(r[3].header) for r in images]
    assert seqs == list(range(1, len(seqs) + 1))
    assert stamps == [round(i * 1e9 / fps) for i in range(len(stamps))]  # across passes
    # --rate 4: 100 ms frames come every 25 ms.
    gaps = np.diff([r[0] for r in images])
    assert float(np.median(gaps)) < 0.06


@pytest.mark.usefixtures("zenoh_ok")
@pytest.mark.parametrize("name", ["landing.mcap", "landing.bag", "landing_ros2"])
def test_the_fixture_log_is_published_as_recorded(tmp_path, name):
    log = FIXTURE_LOG.parent / name  # the same landing as MCAP, ROS 1 and ROS 2 bag
    with open_log(log) as reader:
        recorded = [(m.log_time_ns, m.data) for m in reader.messages(topics=[topics.CAMERA_IMAGE])]
    rate = 4.0
    got, report, wall = play(tmp_path, f"log:{log}", "--rate", str(rate))
    images = sorted(got.images, key=lambda r: r[2])
    assert len(recorded) > 20  # the committed landing (tools/make_fixtures.py)
    # A live camera's frames use DROP (docs/wire.md §6): a subscriber slowed by a loaded
    # machine may lose some, never get one twice or out of order; the camera's report
    # says it published every one (checked below).
    seqs = [r[2] for r in images]
    assert seqs == sorted(set(seqs))
    assert set(seqs) <= set(range(1, len(recorded) + 1))
    assert len(seqs) >= len(recorded) // 2, (len(seqs), len(recorded))
    assert {r[1] for r in images} == {topics.CAMERA_IMAGE}
    # Byte for byte the recorded frames, in order, with the recorded stamps.
    assert [got.data[s] for s in seqs] == [recorded[s - 1][1] for s in seqs]
    stamps = [stamp_ns(m.header) for *_, m in images]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    for _, t, _, msg in images[:: len(images) // 4]:
        assert image_of(msg, t).shape == (720, 1280, 3)
    # At the recorded timing, four times faster (7 s of log in under 2 s): the gaps
    # between frames that follow each other, the span between the first and last got.
    span_log = (recorded[seqs[-1] - 1][0] - recorded[seqs[0] - 1][0]) / 1e9
    span = images[-1][0] - images[0][0]
    next_ones = [(a, b) for a, b in itertools.pairwise(images) if b[2] == a[2] + 1]
    gap = float(np.median([b[0] - a[0] for a, b in next_ones]))
    recorded_gap = float(np.median(np.diff([t for t, _ in recorded]))) / 1e9
    print(
        f"\n{name}: {len(images)} of {len(recorded)} frames at --rate {rate}, first to last "
        f"{span:.3f} s (process {wall:.2f} s), max lag {report['max_lag_ms']:.1f} ms"
    )
    assert 0.7 * recorded_gap / rate <= gap <= 1.3 * recorded_gap / rate
    assert 0.7 * span_log / rate <= span <= span_log / rate + 1.5
    # The recorded camera info, paired with each frame (both may lose a few alike).
    infos = dict(got.infos)
    assert set(infos) <= set(range(1, len(recorded) + 1))
    assert len(infos) >= len(recorded) // 2
    both = [(s, m) for _, _, s, m in images if s in infos]
    assert all(stamp_ns(infos[s].header) == stamp_ns(m.header) for s, m in both)
    assert {(i.width, i.height) for i in infos.values()} == {(1280, 720)}
    assert report["frames_published"] == len(recorded)
    assert report["log_topic"] == topics.CAMERA_IMAGE
    assert report["log_problems"] == 0


@pytest.mark.usefixtures("zenoh_ok")
def test_a_looped_log_plays_again_each_pass_shifted_by_its_length(tmp_path):
    with open_log(FIXTURE_LOG) as reader:
        logged = list(reader.messages(topics=[topics.CAMERA_IMAGE]))
    recorded = [m.decode() for m in logged]
    n = len(recorded)
    got = Received()
    with listening_peer("camera_tester") as (bus, port):
        bus.subscribe(topics.CAMERA_IMAGE, topics.TOPIC_TYPES[topics.CAMERA_IMAGE], got.on_image)
        proc = subprocess.Popen(
            [sys.executable, "-m", "hil.cli", "node", "virtual-camera",
             "--source", f"log:{FIXTURE_LOG}", "--loop", "--rate", "20",
             "--connect", f"tcp/127.0.0.1:{port}", "--report", str(tmp_path / "r.json")],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
        )  # fmt: skip
        try:
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline and len(got.images) < 2 * n + 1:
                assert proc.poll() is None, proc.communicate()[1].decode()
                time.sleep(0.02)
            proc.terminate()
            _, err = proc.communicate(timeout=WAIT_S)
            assert proc.returncode == 0, err.decode()
        finally:
            kill_group(proc)
    with got.lock:
        images = sorted(got.images, key=lambda r: r[2])
    # A live camera's frames use DROP: under load a few may be lost, never reordered.
    seqs = [r[2] for r in images]
    assert seqs == sorted(set(seqs))
    assert seqs[-1] > 2 * n
    stamps = [stamp_ns(r[3].header) for r in images]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    # Pass 2 is pass 1 again (same pixels), one pass length later: the camera's log-time
    # span plus its mean frame period (about 7 s + 0.125 s). Frame k of pass p is the
    # camera's (p - 1) * n + k-th.
    first = [stamp_ns(m.header) for m in recorded]
    span = logged[-1].log_time_ns - logged[0].log_time_ns
    shift = span + span // (n - 1)
    assert span < shift < span + 200_000_000
    by_seq = {r[2]: r[3] for r in images}
    checked = 0
    for k in range(n):
        for p in (1, 2):
            again = by_seq.get(p * n + k + 1)
            if again is not None:
                assert bytes(again.data) == bytes(recorded[k].data)
                assert stamp_ns(again.header) == first[k] + p * shift
                checked += 1
    assert checked >= n, (checked, n)  # most of passes 2 and 3 arrived


@pytest.mark.parametrize(
    ("source", "needle"),
    [
        ("video:{tmp}/missing.avi", "no such file"),
        ("video:{tmp}/text.avi", "OpenCV cannot open it as a video"),
        ("video:{tmp}", "a folder"),
        ("log:{tmp}/missing.mcap", "not a log"),
        ("log:{tmp}/text.avi", "not a log"),
        ("log:{tmp}/no_camera.mcap", "no camera topic"),
        ("tape:{tmp}/x", "expected render, log:PATH or video:PATH"),
    ],
)
def test_a_missing_or_unreadable_source_is_one_error_line_naming_it_and_exit_2(
    tmp_path, capsys, source, needle
):
    (tmp_path / "text.avi").write_text("not a video\n")
    with open_log(FIXTURE_LOG) as reader, McapWriter(tmp_path / "no_camera.mcap") as writer:
        for m in reader.messages(topics=[topics.UAV_STATE]):
            writer.write_message(m.topic, m.typename, m.data, m.log_time_ns, m.publish_time_ns)
    source = source.format(tmp=tmp_path)
    # In process: the source is opened before the camera joins Zenoh.
    assert hil_main(["node", "virtual-camera", "--source", source]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("error: ")
    assert source in err
    assert needle in err
    assert "Traceback" not in err


def test_the_camera_process_exits_2_on_a_missing_source(tmp_path):
    source = f"video:{tmp_path}/missing.avi"
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "node", "virtual-camera", "--source", source],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr == f"error: --source {source}: no such file\n"
