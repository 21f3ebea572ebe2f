"""``hil land --foxglove``: a real Foxglove WebSocket client watches the run as it goes.

The client (tests/foxglove_client/client.js) is the protocol's own client library,
@foxglove/ws-protocol, decoding each message with Foxglove's own ROS 2 reader
(@foxglove/rosmsg2-serialization); `make test` installs it with npm ci.
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.reader import make_reader

from hil import topics
from hil.cli import main
from hil.replay import REPLAY_PREFIX
from hil.report.golden import load_manifest
from hil.sim.scenario import DEFAULT_START_TIME_NS

ROOT = Path(__file__).resolve().parents[1]
CLIENT = ROOT / "tests" / "foxglove_client"
FIXTURE = ROOT / "fixtures" / "scenarios" / "fixture-landing.toml"

needs_client = pytest.mark.skipif(
    shutil.which("node") is None or not (CLIENT / "node_modules").is_dir(),
    reason="the Foxglove client needs node and `npm ci --prefix tests/foxglove_client`",
)


def _watch(argv, wanted, *, protocols=None, check=True):
    """Run ``hil ARGV --json --foxglove 127.0.0.1:0`` with the client subscribed to
    ``wanted`` (``["*"]``: every channel); return the command's JSON and what the
    client saw (and the command's stderr, with ``check=False``)."""
    cmd = [sys.executable, "-m", "hil.cli", *argv, "--json"]
    cmd += ["--foxglove", "127.0.0.1:0", "--foxglove-wait", "30" if check else "3"]
    run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert run.stderr is not None
        line = run.stderr.readline()  # "hil ...: Foxglove live view on ws://HOST:PORT[, paced ...]"
        assert "Foxglove live view on ws://127.0.0.1:" in line, line
        url = line.split()[6].rstrip(",")
        client_cmd = ["node", str(CLIENT / "client.js"), url, ",".join(wanted), "90000"]
        client = subprocess.run(
            client_cmd + ([",".join(protocols)] if protocols else []),
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        out, err = run.communicate(timeout=120)
    finally:
        run.kill()
    assert run.returncode == 0, err
    seen = json.loads(client.stdout)
    if not check:
        return json.loads(out), seen, line + err
    assert seen["errors"] == []
    return json.loads(out), seen


def _layout_topics():
    """The topics ``docs/foxglove-layout.json``'s panels read (``/topic.field`` paths too)."""
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    found = []

    def walk(node):
        if isinstance(node, dict):
            for key, value in node.items():
                walk(key)  # an annotation topic is a key of the image panel's config
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)
        elif isinstance(node, str) and node.startswith("/"):
            found.append(node)

    walk(layout["configById"])
    return found


def _raw_frame_scenario(tmp_path):
    """fixture-landing (6.9 s of flight) with raw frames, as ``linear`` sends them."""
    text = FIXTURE.read_text()
    raw = "\n".join(ln for ln in text.splitlines() if not ln.startswith("jpeg_quality"))
    path = tmp_path / "raw-landing.toml"
    path.write_text(raw + "\n")
    return path


def _golden_digest():
    golden = {log.path.name: log.digest for log in load_manifest(ROOT / "fixtures/golden.toml")}
    return golden["landing.mcap"]


def _golden_detector():
    """The detector the committed recording flew (its ``hil`` metadata), whatever the default."""
    with (ROOT / "fixtures" / "logs" / "landing.mcap").open("rb") as f:
        records = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    return records["hil"]["detector"]


@needs_client
def test_a_real_foxglove_client_decodes_the_camera_and_the_boxes_while_the_run_goes():
    result, seen = _watch(
        ["land", "--scenario", str(FIXTURE), "--detector", _golden_detector(), "--rate", "0"],
        [topics.CAMERA_IMAGE, topics.IMAGE_ANNOTATIONS],
    )
    advertised = seen["advertised"][topics.CAMERA_IMAGE]
    assert (advertised["encoding"], advertised["schemaEncoding"]) == ("cdr", "ros2msg")
    camera = seen["topics"][topics.CAMERA_IMAGE]
    boxes = seen["topics"][topics.IMAGE_ANNOTATIONS]
    # Every processed frame and its box, decoded by Foxglove's reader, on a dated timeline.
    assert camera["count"] == boxes["count"] == result["frames_processed"] > 0
    assert (camera["format"], camera["magic"]) == ("jpeg", [0xFF, 0xD8, 0xFF])
    assert int(camera["first_ns"]) == DEFAULT_START_TIME_NS
    assert boxes["boxes"] > 0
    # Served live, the run is the run: the digest of the committed recording of it.
    assert result["digest"] == _golden_digest()


@needs_client
def test_a_replay_serves_the_logs_frames_and_the_replayed_boxes():
    box = REPLAY_PREFIX + topics.IMAGE_ANNOTATIONS
    command = REPLAY_PREFIX + topics.FLIGHT_CONTROL
    result, seen = _watch(
        ["replay", str(ROOT / "fixtures/logs/landing.mcap"), "--rate", "0"],
        [topics.CAMERA_IMAGE, box, command],
    )
    frames = result["frames_processed"]
    assert seen["topics"][topics.CAMERA_IMAGE]["count"] == frames > 0
    assert seen["topics"][box]["count"] == seen["topics"][command]["count"] == frames
    assert seen["topics"][box]["boxes"] > 0
    assert result["digest"] == _golden_digest()


@pytest.mark.parametrize("spec", ["nohost", "127.0.0.1:http", "127.0.0.1:70000", ":8765"])
def test_a_bad_foxglove_endpoint_is_one_line(capsys, spec):
    code = main(["land", "--scenario", str(FIXTURE), "--foxglove", spec])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1
    assert err.startswith("error: --foxglove: expected HOST:PORT")


def test_a_foxglove_port_already_taken_is_one_line_before_the_run(capsys):
    import socket

    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        code = main(["land", "--scenario", str(FIXTURE), "--foxglove", f"127.0.0.1:{port}"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1
    assert err.startswith(f"error: --foxglove 127.0.0.1:{port}: cannot serve there:")


def _fields(typename: str) -> dict[str, dict[str, str]]:
    """``{type: {field: field type}}`` from a ros2msg definition and its MSG: sections."""
    from hil.msgs.typestore import msgdef

    out: dict[str, dict[str, str]] = {}
    name = typename.replace("/msg/", "/")
    for section in msgdef(typename).split("=" * 80):
        lines = [ln.strip() for ln in section.strip().splitlines() if ln.strip()]
        if lines and lines[0].startswith("MSG: "):
            name, lines = lines[0][5:], lines[1:]
        fields = {}
        for line in lines:
            if line.startswith("#") or "=" in line.split("#")[0]:
                continue  # comments and constants
            kind, field = line.split()[:2]
            fields[field] = kind
        out[name] = fields
        name = ""
    return out


def test_the_layout_plots_only_topics_and_fields_the_recording_holds():
    from hil.record import RECORDED_TOPICS

    found = _layout_topics()
    assert topics.CAMERA_IMAGE in found
    assert topics.IMAGE_ANNOTATIONS in found
    for path in found:
        topic, _, rest = path.partition(".")
        assert topic in RECORDED_TOPICS, path
        typename = RECORDED_TOPICS[topic]
        defs = _fields(typename)
        kind = typename.replace("/msg/", "/")
        for part in filter(None, rest.split(".")):
            field = part.split("[")[0]
            assert field in defs[kind], f"{path}: no field {field} in {kind}"
            kind = defs[kind][field].split("[")[0]  # a nested type, or a builtin at the end


def _layout_topic_set():
    return {path.partition(".")[0] for path in _layout_topics()}


def _pace(seen):
    """Log time over this host's wall time, first message to last, as the client saw them."""
    (t0, wall0), (t1, wall1) = seen["first"], seen["last"]
    return (int(t1) - int(t0)) / 1e6 / (wall1 - wall0)


@needs_client
def test_a_foxglove_client_watches_a_raw_frame_landing_at_real_time_every_panel_with_data(
    tmp_path,
):
    # The acceptance: `hil land --foxglove --rate 1`, a raw-frame run (as linear flies).
    result, seen = _watch(
        ["land", "--scenario", str(_raw_frame_scenario(tmp_path)), "--rate", "1"], ["*"]
    )
    # Every channel advertised was subscribed, its schema parsed, each message decoded.
    assert set(seen["topics"]) == set(seen["advertised"])
    for topic, entry in seen["topics"].items():
        assert entry["count"] > 0, topic
    # The layout's every panel has data: its camera is the compressed view of the raw frame.
    for topic in _layout_topic_set():
        assert seen["topics"][topic]["count"] > 0, topic
    camera = seen["topics"][topics.CAMERA_IMAGE]
    assert camera["count"] == seen["topics"][topics.CAMERA_IMAGE_RAW]["count"]
    assert camera["count"] == result["frames_processed"]
    assert (camera["format"], camera["magic"]) == ("jpeg", [0xFF, 0xD8, 0xFF])
    # Paced at 1x: the simulated seconds the client saw over its own wall seconds.
    pace = _pace(seen)
    print(f"pace {pace:.4f}x over {result['time_s']} s of flight")
    assert abs(pace - 1.0) <= 0.05, pace
    # The server's clock is the run's: time messages from the scenario's start time on.
    clock = seen["time"]
    assert clock["count"] > 0
    assert clock["backwards"] == 0
    assert int(clock["first_ns"]) == DEFAULT_START_TIME_NS
    assert int(clock["last_ns"]) >= int(seen["first"][0])
    # On the way out every channel is unadvertised, then a close frame with a status code:
    # 1000 "run ended" (foxglove-sdk's own carries none, which a client reads as 1005).
    assert sorted(seen["unadvertised"]) == sorted(seen["advertised"])
    assert seen["close"] == {"code": 1000, "reason": "run ended"}


@needs_client
@pytest.mark.parametrize(
    "protocols", [["foxglove.websocket.v1"], ["foxglove.sdk.v1"]], ids=["old-name", "sdk-name"]
)
def test_a_client_offering_one_name_of_the_protocol_watches_the_run_to_its_end(protocols):
    # Older Lichtblick and roslibjs-based clients offer foxglove.websocket.v1 alone.
    result, seen = _watch(
        ["land", "--scenario", str(FIXTURE), "--rate", "0"], ["*"], protocols=protocols
    )
    assert seen["protocol"] == protocols[0]
    assert seen["topics"][topics.CAMERA_IMAGE]["count"] == result["frames_processed"] > 0
    assert sorted(seen["unadvertised"]) == sorted(seen["advertised"])
    assert seen["close"] == {"code": 1000, "reason": "run ended"}
    assert result["digest"] == _golden_digest()


@needs_client
def test_a_client_offering_neither_name_is_refused_and_the_run_says_so():
    _, seen, err = _watch(
        ["land", "--scenario", str(FIXTURE), "--rate", "0"],
        ["*"],
        protocols=["foxglove.websocket.v2"],
        check=False,
    )
    assert seen["close"] == {"refused": 400}
    refused = [ln for ln in err.splitlines() if "refused at the WebSocket handshake" in ln]
    assert len(refused) == 1, err
    assert "foxglove.sdk.v1" in refused[0]
    assert "foxglove.websocket.v1" in refused[0]


@needs_client
def test_a_watched_replay_plays_at_real_time_with_the_logs_own_channels():
    # No --rate: a replay watched plays at 1x; the log's state and outputs are sent too.
    result, seen = _watch(["replay", str(ROOT / "fixtures/logs/landing.mcap")], ["*"])
    for topic in _layout_topic_set():
        assert seen["topics"][topic]["count"] > 0, topic
    assert seen["topics"][topics.UAV_STATE]["count"] >= result["frames_processed"]
    assert seen["topics"][topics.FLIGHT_CONTROL]["count"] == result["frames_processed"]
    pace = _pace(seen)
    assert abs(pace - 1.0) <= 0.05, pace
    assert result["digest"] == _golden_digest()


@needs_client
@pytest.mark.parametrize(
    ("verb", "argv"),
    [
        ("land", ["land", "--scenario", str(FIXTURE), "--rate", "0"]),
        ("replay", ["replay", str(ROOT / "fixtures/logs/landing.mcap"), "--rate", "0"]),
        ("up", ["up", "--scenario", str(FIXTURE), "--lockstep"]),
    ],
)
def test_every_topic_of_the_layout_is_a_channel_each_command_advertises(verb, argv):
    from hil.record import PLATFORM_TRUTH

    _, seen = _watch(argv, ["*"])
    missing = _layout_topic_set() - set(seen["advertised"])
    # No node publishes the simulator's truth: under hil up the top-down plot shows the
    # aircraft alone (docs/live.md). Every other panel reads a channel it advertises.
    assert missing == ({PLATFORM_TRUTH} if verb == "up" else set()), missing
    unfed = {t for t in _layout_topic_set() - missing if not seen["topics"].get(t, {}).get("count")}
    assert unfed == set(), unfed
    # One clock: every command's timeline starts at the scenario's (the log's) start time.
    assert int(seen["time"]["first_ns"]) == DEFAULT_START_TIME_NS


@pytest.mark.parametrize("verb", ["land", "replay"])
@pytest.mark.parametrize("rate", ["-1", "nan", "inf", "1001", "fast", "1e-300", "0.0009"])
def test_a_bad_rate_is_one_line(capsys, verb, rate):
    target = ["--scenario", str(FIXTURE)] if verb == "land" else [str(FIXTURE)]
    code = main([verb, *target, "--rate", rate])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1
    assert f"--rate: expected 0 or a number in [0.001, 1000], found {rate!r}" in err


def test_a_watched_run_plays_at_real_time_unless_told():
    from hil.live import watch_rate

    assert watch_rate(None, watched=True) == 1.0
    assert watch_rate(None, watched=False) is None
    assert watch_rate(0.0, watched=True) is None
    assert watch_rate(2.5, watched=False) == 2.5


def test_the_pacer_holds_log_time_to_the_rate():
    import time

    from hil.live import Pacer

    pacer = Pacer(4.0)
    t0 = time.perf_counter()
    for k in range(9):  # 0.4 s of log time at 4x: 0.1 s of wall time
        pacer.wait(k * 50_000_000)
        pacer.wait(k * 50_000_000 - 30_000_000)  # an older time waits for nothing
    assert 0.1 <= time.perf_counter() - t0 < 0.3


@given(
    sec=st.integers(min_value=0, max_value=2**31 - 1),
    nanosec=st.integers(min_value=0, max_value=999_999_999),
)
def test_the_header_stamp_is_read_from_the_cdr_bytes(sec, nanosec):
    from hil.msgs.cdr import encode, header, header_stamp_ns, new

    typename = topics.TOPIC_TYPES[topics.UAV_STATE]
    stamp = sec * 1_000_000_000 + nanosec
    data = encode(new(typename, header=header(stamp, "map")), typename)
    assert header_stamp_ns(data) == stamp
    assert header_stamp_ns(data[:8]) is None


def test_the_compressed_view_of_a_raw_frame_is_the_frame():
    import cv2
    import numpy as np

    from hil.live import compressed_view
    from hil.msgs.cdr import decode, encode, header, new, stamp_ns

    rng = np.random.default_rng(1)
    image = np.repeat(np.repeat(rng.integers(0, 255, (6, 8, 3), dtype=np.uint8), 20, 0), 20, 1)
    h, w = image.shape[:2]
    typename = topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW]
    fields = {"height": h, "width": w, "encoding": "bgr8", "step": 3 * w}
    msg = new(typename, header=header(1_250_000_000, "camera"), data=image.tobytes(), **fields)
    view = decode(compressed_view(encode(msg, typename)), topics.TOPIC_TYPES[topics.CAMERA_IMAGE])
    assert view.format == "jpeg"
    assert stamp_ns(view.header) == 1_250_000_000
    shown = cv2.imdecode(np.frombuffer(bytes(view.data), np.uint8), cv2.IMREAD_COLOR)
    assert shown.shape == image.shape
    assert np.abs(shown.astype(int) - image.astype(int)).mean() < 8
