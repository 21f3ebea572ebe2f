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


def _watch(argv, wanted):
    """Run ``hil ARGV --json --foxglove 127.0.0.1:0`` with the client subscribed to
    ``wanted``; return the command's JSON and what the client saw."""
    cmd = [sys.executable, "-m", "hil.cli", *argv, "--json"]
    cmd += ["--foxglove", "127.0.0.1:0", "--foxglove-wait", "30"]
    run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert run.stderr is not None
        line = run.stderr.readline()  # "hil ...: Foxglove live view on ws://HOST:PORT"
        assert "Foxglove live view on ws://127.0.0.1:" in line, line
        client = subprocess.run(
            ["node", str(CLIENT / "client.js"), line.split()[-1], ",".join(wanted), "60000"],
            capture_output=True,
            text=True,
            timeout=90,
            check=False,
        )
        out, err = run.communicate(timeout=90)
    finally:
        run.kill()
    assert run.returncode == 0, err
    seen = json.loads(client.stdout)
    assert seen["errors"] == []
    return json.loads(out), seen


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
        ["land", "--scenario", str(FIXTURE), "--detector", _golden_detector()],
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
        ["replay", str(ROOT / "fixtures/logs/landing.mcap")], [topics.CAMERA_IMAGE, box, command]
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
