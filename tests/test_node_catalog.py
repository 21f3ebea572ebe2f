"""The node catalog (`hil.node_specs`): the tables it replaced, and a node added in one place.

The first tests pin every derived table to the value it had as a hand-written table
before the catalog, so that deriving them changed nothing. The last ones add a
throwaway node (a tiny adapter written in ``tmp_path`` and one `NodeSpec`) and check
that every table picks it up with no other edit, and that it starts as a process the
way ``hil up`` starts a node.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from hil import node_specs, topics
from hil.bus.access import TOPIC_OWNERS, TOPIC_READERS, access_control, denied_put, denied_read
from hil.bus.certs import ROLES, check_secure_dir, make_certs
from hil.bus.clock import SUBSCRIBERS
from hil.cli import main
from hil.defaults import DEFAULT_DETECTOR, DEFAULT_GEOMETRY, DEFAULT_POLICY
from hil.node_specs import NODES, PEER_KEY_OPTIONS, LaunchOption, NodeSpec
from hil.nodes import load_adapter
from hil.tomltable import SEED, Bound
from hil.up.errors import LaunchError
from hil.up.launch import LAUNCH_BOUNDS, NODE_NAMES, Launch, parse_launch
from hil.up.supervisor import HEARTBEATS, STALL_LIMITS_S, StallWatch

# --- the tables as they were written before the catalog ---------------------------


def test_the_node_names_and_adapters_are_the_former_tables():
    assert list(NODE_NAMES.items()) == [
        ("dji_bridge", "dji-bridge"),
        ("virtual_camera", "virtual-camera"),
        ("jetson_runner", "jetson-runner"),
    ]
    # NODES held the module's name in adapters/; the catalog holds its import path.
    assert {name: path.removeprefix("hil_adapters.") for name, path in NODES.items()} == {
        "virtual-camera": "virtual_camera",
        "jetson-runner": "jetson_runner",
        "dji-bridge": "dji_bridge",
        "ros1-bridge": "ros1_bridge",  # hil up --ros1 only (docs/ros1.md)
    }
    for path in NODES.values():
        assert load_adapter(path) is load_adapter(path.removeprefix("hil_adapters."))


def test_the_peer_keys_heartbeats_and_stall_limits_are_the_former_tables():
    assert list(PEER_KEY_OPTIONS.items()) == [
        ("virtual_camera", ("--camera-key", "camera frames")),
        ("jetson_runner", ("--runner-key", "flight and gimbal commands")),
        ("dji_bridge", ("--bridge-key", "UAV state and lockstep acks")),
        ("hil_up", ("--clock-key", "lockstep clock ticks")),
    ]
    assert list(HEARTBEATS.items()) == [
        ("dji_bridge", "/uav/state"),
        ("virtual_camera", "/camera/camera_info"),
        ("jetson_runner", "/dji/flight_control"),
    ]
    assert list(STALL_LIMITS_S.items()) == [
        ("dji_bridge", 0.5),
        ("virtual_camera", 0.5),
        ("jetson_runner", 0.5),
    ]


def test_the_roles_topic_owners_and_lockstep_subscribers_are_the_former_tables():
    assert tuple(ROLES) == ("camera", "runner", "bridge", "recorder", "launcher")
    ack, touchdown = "/hil/clock_ack", "/hil/touchdown"
    assert dict(TOPIC_OWNERS) == {
        "camera": (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW, topics.CAMERA_INFO, ack),
        "runner": (
            topics.FLIGHT_CONTROL,
            topics.GIMBAL_ROTATION,
            topics.DETECTION,
            topics.TARGET_ESTIMATE,
            topics.STAGE_TIMING,
            topics.IMAGE_ANNOTATIONS,
            ack,
        ),
        "bridge": (topics.UAV_STATE, touchdown, ack),
        "launcher": ("/clock", "/hil/launcher_beat"),  # its own heartbeat (hil.up.hearing)
        "recorder": (),
    }
    assert dict(SUBSCRIBERS) == {
        "/clock": frozenset({"dji_bridge", "virtual_camera", "jetson_runner"}),
        ack: frozenset({"hil_up", "jetson_runner"}),
        topics.UAV_STATE: frozenset({"virtual_camera", "jetson_runner"}),
        topics.CAMERA_IMAGE: frozenset({"jetson_runner"}),
        topics.CAMERA_IMAGE_RAW: frozenset({"jetson_runner"}),
        topics.FLIGHT_CONTROL: frozenset({"dji_bridge"}),
        topics.GIMBAL_ROTATION: frozenset({"dji_bridge"}),
        touchdown: frozenset({"hil_up"}),
    }
    assert denied_put(access_control()) is None
    assert denied_read(access_control()) is None


def test_each_role_reads_what_its_nodes_subscribe_the_recorder_and_launcher_all():
    ack = "/hil/clock_ack"
    assert dict(TOPIC_READERS) == {
        "camera": (topics.UAV_STATE, "/clock", ack),
        "runner": (
            topics.CAMERA_IMAGE,
            topics.CAMERA_IMAGE_RAW,
            topics.UAV_STATE,
            "/clock",
            ack,
        ),
        "bridge": (topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION, "/clock", ack),
        "recorder": None,
        "launcher": None,
    }
    # What a node must subscribe before a lockstep run is among what its role reads.
    for topic, nodes in SUBSCRIBERS.items():
        for name in nodes:
            reads = TOPIC_READERS[node_specs.node_spec(name).role]
            assert reads is None or topic in reads, (name, topic)


def test_the_launch_bounds_are_the_former_table_in_its_order():
    stall = Bound(0.05, 60.0, "s", "heartbeat silence; default 0.5 s")
    assert list(LAUNCH_BOUNDS.items()) == [
        ("[run] seed", SEED),
        ("[run] timeout_s", Bound(1.0, 3600.0, "s", "an hour of wall clock")),
        ("[run] ready_timeout_s", Bound(1.0, 600.0, "s", "")),
        ("[run] grace_s", Bound(0.1, 60.0, "s", "")),
        ("[run] join_timeout_s", Bound(1.0, 600.0, "s", "an external node's join; default 30 s")),
        (
            "[nodes.dji_bridge] state_hz",
            Bound(1, 1000, "Hz", "the bridge's --state-hz", integer=True),
        ),
        ("[nodes.dji_bridge] command_timeout_s", Bound(0.0, 60.0, "s", "DJI's is 0.5 s")),
        ("[nodes.dji_bridge] resend_hz", Bound(0.0, 25.0, "Hz", "0 off, else DJI's 5-25 Hz")),
        (
            "[nodes.virtual_camera] jpeg_quality",
            Bound(0, 100, "", "0: raw frames", integer=True),
        ),
        ("[nodes.virtual_camera] rate", Bound(0.001, 100.0, "x real time", "")),
        ("[nodes.jetson_runner] fps", Bound(1, 1000, "Hz", "the runner's --fps", integer=True)),
        ("[nodes.dji_bridge] stall_s", stall),
        ("[nodes.virtual_camera] stall_s", stall),
        ("[nodes.jetson_runner] stall_s", stall),
    ]


def test_a_launch_files_options_reach_the_command_line_typed_as_before():
    launch = parse_launch(
        "[nodes.dji_bridge]\nstate_hz = 50\nresend_hz = 0\ncommand_timeout_s = 1\n"
        "[nodes.virtual_camera]\njpeg_quality = 0\nrate = 2\n"
        '[nodes.jetson_runner]\nfps = 10\ndetector = "pkg.mod:factory"\n'
    )
    assert launch.node_options("dji_bridge") == [
        "--state-hz",
        "50",
        "--command-timeout",
        "1.0",
        "--resend-hz",
        "0.0",
    ]
    assert launch.node_options("virtual_camera") == ["--jpeg-quality", "0", "--rate", "2.0"]
    # A detector's spec string crosses as it is (the plugin loader checks it).
    assert launch.node_options("jetson_runner") == [
        *("--fps", "10", "--policy", DEFAULT_POLICY, "--geometry", DEFAULT_GEOMETRY),
        *("--detector", "pkg.mod:factory"),
    ]
    with pytest.raises(LaunchError, match=r"\[5, 25\] Hz"):
        parse_launch("[nodes.dji_bridge]\nresend_hz = 3\n")


def test_the_runner_gets_the_defaults_it_would_take_itself():
    # hil up passes the catalog's defaults; they are the runner's own, so a run with
    # them explicit is the run without them (the digests of hil land stay).
    assert Launch().node_options("jetson_runner") == [
        *("--policy", DEFAULT_POLICY, "--geometry", DEFAULT_GEOMETRY),
        *("--detector", DEFAULT_DETECTOR),
    ]
    common, runner = load_adapter("common"), load_adapter("jetson_runner")
    parser = common.NodeParser(prog="hil node jetson-runner")
    runner.add_arguments(parser)
    spec = node_specs.node_spec("jetson_runner")
    for option in spec.options:
        if option.default is not None:
            assert parser.get_default(option.key) == option.default, option.key


# --- a throwaway node: its adapter and one catalog entry --------------------------

#: The throwaway node's adapter: a module with ``cli(argv, prog)``, as every adapter.
THROWAWAY_ADAPTER = '''\
"""A throwaway node: it prints its name and its launch option, and exits."""

import argparse
import json


def cli(argv: list[str] | None = None, prog: str = "hil node throwaway") -> int:
    parser = argparse.ArgumentParser(prog=prog)
    parser.add_argument("--count", type=int, default=1)
    args = parser.parse_args(argv)
    print(json.dumps({"prog": prog, "count": args.count}))
    return 0
'''

#: Its catalog entry (the module is ``hil_adapters.throwaway`` in a real checkout).
THROWAWAY = NodeSpec(
    name="throwaway",
    role="throwaway",
    cli_name="throwaway",
    adapter="throwaway_pkg.node",
    peer_key_option="--throwaway-key",
    peer_key_gives="throwaway counts",
    heartbeat="/hil/throwaway",
    heartbeat_type="std_msgs/msg/String",
    stall_s=2.0,
    options=(LaunchOption("count", "--count", int, Bound(1, 10, "", "", integer=True)),),
    publishes=("/hil/throwaway",),
    trusts=("hil_up",),
    lockstep_subscribes=(topics.CLOCK,),
)


@pytest.fixture
def throwaway(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    (tmp_path / "throwaway_pkg").mkdir()
    (tmp_path / "throwaway_pkg" / "__init__.py").write_text("", encoding="utf-8")
    (tmp_path / "throwaway_pkg" / "node.py").write_text(THROWAWAY_ADAPTER, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    node_specs.register_node(THROWAWAY)
    try:
        yield tmp_path
    finally:
        node_specs.unregister_node(THROWAWAY.name)
        for module in ("throwaway_pkg.node", "throwaway_pkg"):
            sys.modules.pop(module, None)


def test_a_node_added_to_the_catalog_is_in_every_derived_table(throwaway: Path):
    assert NODES["throwaway"] == "throwaway_pkg.node"
    assert PEER_KEY_OPTIONS["throwaway"] == ("--throwaway-key", "throwaway counts")
    assert NODE_NAMES["throwaway"] == "throwaway"
    assert list(NODE_NAMES)[-1] == "throwaway"  # after the built-in nodes
    assert HEARTBEATS["throwaway"] == "/hil/throwaway"
    assert STALL_LIMITS_S["throwaway"] == 2.0
    assert StallWatch()._limits["throwaway"] == 2.0
    assert LAUNCH_BOUNDS["[nodes.throwaway] count"] == Bound(1, 10, "", "", integer=True)
    assert "[nodes.throwaway] stall_s" in LAUNCH_BOUNDS
    assert "throwaway" in SUBSCRIBERS[topics.CLOCK]
    assert "throwaway" in ROLES
    assert TOPIC_OWNERS["throwaway"] == ("/hil/throwaway",)
    section = access_control()
    assert {"id": "throwaway", "cert_common_names": ["throwaway"]} in section["subjects"]
    assert "throwaway" in section["subjects"][0]["cert_common_names"]
    assert denied_put(section) is None
    assert denied_read(section) is None
    assert TOPIC_READERS["throwaway"] == (topics.CLOCK,)  # its lockstep_subscribes
    # Its certificate: hil certs writes one per role, and the node's check finds it.
    make_certs(throwaway / "certs")
    assert (throwaway / "certs" / "throwaway.pem").is_file()
    check_secure_dir(throwaway / "certs", "throwaway")
    # The adapters' common options give every node the new peer's key option.
    common = load_adapter("common")
    parser = common.NodeParser(prog="hil node dji-bridge")
    common.add_common_arguments(parser)
    assert parser.parse_args(["--throwaway-key", "00" * 16]).peer_key_throwaway == bytes(16)


def test_a_node_added_to_the_catalog_reads_its_launch_table_and_runs(throwaway: Path, capsys):
    launch = parse_launch("[nodes.throwaway]\ncount = 3\nstall_s = 1.5\n")
    assert launch.node_options("throwaway") == ["--count", "3"]
    assert launch.stall_limits_s["throwaway"] == 1.5
    with pytest.raises(LaunchError, match=r"an integer in \[1, 10\]"):
        parse_launch("[nodes.throwaway]\ncount = 11\n")
    # hil node NAME, in process.
    assert main(["node", "throwaway", "--count", "2"]) == 0
    assert json.loads(capsys.readouterr().out) == {"prog": "hil node throwaway", "count": 2}
    # As hil up starts it: its own process, its command line from the catalog.
    cmd = THROWAWAY.start_command(sys.executable) + launch.node_options("throwaway")
    path = os.pathsep.join([str(throwaway), os.environ.get("PYTHONPATH", "")])
    proc = subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        env={**os.environ, "PYTHONPATH": path},
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == {"prog": "hil node throwaway", "count": 3}


def test_a_node_that_trusts_a_node_without_a_key_is_refused():
    with pytest.raises(ValueError, match="no peer-key option"):
        node_specs.register_node(NodeSpec(name="stray", role="stray", trusts=("hil_record",)))
    with pytest.raises(ValueError, match="cli_name 'dji-bridge'"):
        node_specs.register_node(NodeSpec(name="twin", role="bridge", cli_name="dji-bridge"))
    assert "stray" not in node_specs.NODE_SPECS
    assert "twin" not in node_specs.NODE_SPECS


def test_no_module_below_the_commands_imports_the_cli_or_the_adapter_loader():
    # hil.up used to import PEER_KEY_OPTIONS back from hil.nodes (the CLI module then):
    # the catalog is the one place below both.
    import ast

    root = Path(__file__).resolve().parents[1] / "hil"
    above = ("hil.cli", "hil.commands", "hil.nodes")
    found = []
    for path in root.rglob("*.py"):
        module = ".".join(path.relative_to(root.parent).with_suffix("").parts)
        if module.startswith(above) or module == "hil.__main__":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            found += [(module, name) for name in names if name.startswith(above)]
    assert found == []
