"""One definition of lost (issue 33): lost in transport, never a frame the camera
did not render. The camera numbers its samples by frame (``n + 1``), so its gaps are
frames not received, reported apart; `hil record` and `hil info` agree on lost."""

from __future__ import annotations

import contextlib
import io
import json

from hil import topics
from hil.bus import encode_attachment, topic_key
from hil.bus.record import LiveRecorder
from hil.cli import main
from hil.msgs import DETECTION, encode, header, new

COMPRESSED = topics.TOPIC_TYPES[topics.CAMERA_IMAGE]


def frame(n: int) -> bytes:
    msg = new(COMPRESSED, header=header(n, "camera_optical"), format="jpeg", data=b"\xff\xd8")
    return encode(msg, COMPRESSED)


def detection(n: int) -> bytes:
    return encode(new(DETECTION, header=header(n, "camera"), frame_seq=n, found=True), DETECTION)


def test_camera_frames_not_rendered_are_not_lost_in_the_summary_nor_in_info(tmp_path):
    out = tmp_path / "live.mcap"
    camera_gid, runner_gid = bytes(range(16)), bytes(range(1, 17))
    clock = iter(range(100, 200))
    with LiveRecorder(out, clock=lambda: next(clock)) as rec:
        key = topic_key(topics.CAMERA_IMAGE, COMPRESSED)
        for n in (0, 1, 4, 5, 9):  # frames 2, 3, 6, 7, 8 never rendered
            assert rec.handle(key, frame(n), encode_attachment(n + 1, 10 + n, camera_gid))
        det = topic_key(topics.DETECTION, DETECTION)
        for seq in (1, 2, 4):  # the runner counts its samples: 3 was lost in transport
            assert rec.handle(det, detection(seq), encode_attachment(seq, 20 + seq, runner_gid))
    summary = rec.summary()
    assert summary.lost == 1
    assert summary.frames_not_received == 5
    cam = summary.topic(topics.CAMERA_IMAGE)
    assert cam is not None
    assert (cam.lost, cam.frames_not_received) == (0, 5)
    text = summary.format()
    assert "; lost 1 in transport" in text
    assert "camera frames not received 5 (not lost" in text
    body = json.loads(json.dumps(summary.to_json()))
    assert (body["lost"], body["frames_not_received"]) == (1, 5)
    assert body["topics"][topics.CAMERA_IMAGE]["lost"] == 0
    # hil info on the same file says the camera lost nothing, in the same word.
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["info", str(out), "--json"]) == 0
    info = json.loads(buf.getvalue())["topics"]
    entry = (
        info[topics.CAMERA_IMAGE]
        if isinstance(info, dict)
        else next(t for t in info if t["topic"] == topics.CAMERA_IMAGE)
    )
    assert entry["lost"] == 0


def test_the_recordings_camera_frames_lost_are_what_the_camera_sent_and_it_lacks(tmp_path):
    """`hil up --record`'s ``frames_lost``: what the recording's link dropped, as lost."""
    from hil.bus.record_summary import camera_frames_lost

    camera_gid, rogue_gid = bytes(range(16)), bytes(range(2, 18))
    clock = iter(range(100, 200))
    with LiveRecorder(tmp_path / "live.mcap", clock=lambda: next(clock)) as rec:
        key = topic_key(topics.CAMERA_IMAGE, COMPRESSED)
        # The camera sent frames 0, 1, 2, 4, 5, 7, 9 (3, 6, 8 never drawn): 2 and 7 dropped.
        for n in (0, 1, 4, 5, 9):
            assert rec.handle(key, frame(n), encode_attachment(n + 1, 10 + n, camera_gid))
        for n in (0, 1, 5):  # another publisher's frames on the topic are not the camera's
            assert rec.handle(key, frame(n), encode_attachment(n + 1, 10 + n, rogue_gid))
    summary = rec.summary()
    camera = {"topic": topics.CAMERA_IMAGE, "gid": camera_gid.hex(), "sent": 7, "last_seq": 10}
    assert camera_frames_lost(summary, [camera]) == 2
    # Frames sent after the last one heard count too; other topics do not.
    later = {**camera, "sent": 9, "last_seq": 12}
    info = {"topic": topics.CAMERA_INFO, "gid": camera_gid.hex(), "sent": 50, "last_seq": 50}
    assert camera_frames_lost(summary, [later, info]) == 4
    assert camera_frames_lost(summary, []) == 0  # an external camera: no report
