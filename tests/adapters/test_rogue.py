"""A rogue peer on the bus cannot fly the aircraft or write the verdict.

``hil up`` runs its three node processes over Zenoh on loopback; a peer of our own,
with its own Zenoh session and GIDs of its own, joins them and sends what an attacker
would: full climb at 40 Hz, the land flag, forged touchdown reports, forged states
that say the aircraft landed, camera images, lockstep clock ticks and acks in the
nodes' names. The bridge's gate rejects the commands, the runner ignores the states
and images, the camera the states, every node the ticks, the launcher and the runner
the acks, ``hil up`` the touchdowns; and the run is step for step the one ``hil
land`` flies (lockstep digest).
"""

from __future__ import annotations

import json
import secrets
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil import topics
from hil.bus import SessionError, ZenohConfig, ZenohTransport, free_loopback_port
from hil.bus.clock import (
    ACK_TOPIC,
    ACK_TYPE,
    CLOCK_TOPIC,
    CLOCK_TYPE,
    Ack,
    clock_message,
    encode_ack,
)
from hil.bus.transport import derived_gid
from hil.land import run_landing
from hil.log.reader import open_log
from hil.msgs import encode, new
from hil.record import uav_state_message
from hil.sim.scenario import load_scenario
from hil.sim.world import World
from hil.up import Launch, NodeLaunch, run_up

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"
NODES = ("dji_bridge", "virtual_camera", "jetson_runner")


def distinct_ports(taken: list[int] | None = None) -> dict[str, int]:
    """A free loopback port per node, no two alike nor in ``taken`` (none is bound yet)."""
    picked: list[int] = list(taken or [])
    for _ in NODES:
        picked.append(free_loopback_port(picked))
    return dict(zip(NODES, picked[-len(NODES) :], strict=True))


def _wait_listening(endpoints: list[str], stop: threading.Event, limit_s: float = 60.0) -> None:
    """Until a TCP connect to each ``proto/host:port`` endpoint succeeds (or stop, or the limit)."""
    import socket

    deadline = time.monotonic() + limit_s
    for endpoint in endpoints:
        host, _, port = endpoint.split("/", 1)[1].rpartition(":")
        while not stop.is_set() and time.monotonic() < deadline:
            try:
                socket.create_connection((host, int(port)), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.02)


def _rogue(
    endpoints: list[str],
    stop: threading.Event,
    sent: dict[str, int],
    secure=None,
    gid_key: bytes | None = None,
) -> None:
    """Join the nodes and send forged commands, touchdowns and states until stopped.

    ``gid_key`` (the nodes never learn it) lets a watcher tell the rogue's samples apart.
    The session opens once every node listens: opened before, Zenoh's connect retries
    back off, and on a slow start the rogue linked to the bridge only after the run.
    """
    _wait_listening(endpoints, stop)
    config = ZenohConfig.loopback(0, connect=endpoints)
    if secure is not None:  # a valid certificate, of the wrong role
        config = ZenohConfig.from_options(connect=endpoints, secure=secure)
    try:
        bus = ZenohTransport(config, node="rogue", gid_key=gid_key)
    except SessionError:
        return
    fc_type = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]
    touch_type = "std_msgs/msg/String"
    image_type = topics.TOPIC_TYPES[topics.CAMERA_IMAGE]
    with bus:
        fc = bus.publisher(topics.FLIGHT_CONTROL, fc_type)
        state = bus.publisher(topics.UAV_STATE, state_type)
        touch = bus.publisher("/hil/touchdown", touch_type)
        image = bus.publisher(topics.CAMERA_IMAGE, image_type)
        clock = bus.publisher(CLOCK_TOPIC, CLOCK_TYPE)
        ack = bus.publisher(ACK_TOPIC, ACK_TYPE)
        blank = new(image_type, format="jpeg", data=np.frombuffer(b"\xff\xd8\xff\xd9", np.uint8))
        world = World(load_scenario(str(FIXTURE)))
        forged_state = uav_state_message(world.state, 0, 0)
        forged_state.landed = True
        report = {"landed": True, "inside_target": True, "deviation_m": 0.0, "time_s": 1.0}
        k = 0
        while not stop.is_set():
            climb = new(fc_type, vertical_throttle=4.0, roll=15.0, land=k % 40 == 0)
            climb.frame_seq = k
            fc.publish(encode(climb, fc_type), time.time_ns())
            state.publish(encode(forged_state, state_type), time.time_ns())
            if k % 10 == 0:
                text = json.dumps(report)
                touch.publish(encode(new(touch_type, data=text), touch_type), time.time_ns())
            image.publish(encode(blank, image_type), time.time_ns())
            # A tick far ahead, and acks in the nodes' names that would end the run.
            clock.publish(clock_message(10**12 + k), time.time_ns())
            for name, kind in (("dji_bridge", "end"), ("jetson_runner", "step")):
                forged_ack = Ack(name, kind, tick=k % 200, frame=k, outputs=4, report=report)
                ack.publish(encode_ack(forged_ack), time.time_ns())
            sent["commands"] = sent.get("commands", 0) + 1
            k += 1
            stop.wait(0.025)


@dataclass
class RogueRun:
    """One lockstep ``hil up`` with a rogue peer on the bus and a watcher it connects to."""

    result: Any
    extras: dict[str, Any]
    sent: dict[str, int]
    seen: dict[str, int]  # per topic, the samples the watcher got that were not the rogue's
    log: Path


@pytest.fixture(scope="module")
def rogue_run(tmp_path_factory) -> RogueRun:
    """The run both tests below judge: what the rogue changed, and what the watcher saw.

    The watcher stands in for a router (rmw_zenoh's tcp/localhost:7447): every session
    of the run connects to it (``hil up --connect``). The rogue's GIDs follow from a key
    of the test's own, so the watcher counts only the run's own samples.
    """
    tmp_path = tmp_path_factory.mktemp("rogue")
    watch_port = free_loopback_port()
    try:
        watcher = ZenohTransport(ZenohConfig.loopback(watch_port), node="watcher")
    except SessionError as exc:
        pytest.skip(f"Zenoh cannot open a loopback session: {exc}")
    rogue_key = secrets.token_bytes(16)
    seen: dict[str, int] = {}

    def count(sample) -> None:
        gid = None if sample.attachment is None else sample.attachment.gid
        if gid != derived_gid(rogue_key, sample.topic):
            seen[sample.topic] = seen.get(sample.topic, 0) + 1

    ports = distinct_ports([watch_port])
    launch = Launch(
        scenario=str(FIXTURE),
        nodes={name: NodeLaunch(listen=(f"tcp/127.0.0.1:{port}",)) for name, port in ports.items()},
        connect=(f"tcp/127.0.0.1:{watch_port}",),
    )
    stop = threading.Event()
    sent: dict[str, int] = {}
    rogue = threading.Thread(
        target=_rogue,
        args=([f"tcp/127.0.0.1:{p}" for p in ports.values()], stop, sent),
        kwargs={"gid_key": rogue_key},
        daemon=True,
    )
    log = tmp_path / "run.mcap"
    with watcher:
        for topic in (topics.UAV_STATE, topics.FLIGHT_CONTROL):
            watcher.subscribe(topic, topics.TOPIC_TYPES[topic], count)
        rogue.start()
        try:
            result, extras = run_up(launch, lockstep=True, work_dir=tmp_path, record=log)
        finally:
            stop.set()
            rogue.join(10)
    return RogueRun(result, extras, sent, dict(seen), log)


def test_a_rogue_peer_changes_nothing_and_its_forgeries_are_counted(rogue_run):
    result, extras, sent, log = rogue_run.result, rogue_run.extras, rogue_run.sent, rogue_run.log
    land = run_landing(load_scenario(str(FIXTURE)))
    assert sent.get("commands", 0) > 40, "the rogue never got going"
    # The outcome is the one hil land flies, bit for bit.
    assert result.digest == land.digest
    assert result.inside_target == land.inside_target
    assert result.deviation_m == land.deviation_m
    # What the rogue sent was seen and counted, never obeyed.
    rejected = extras["commands_rejected"]
    assert rejected["publisher"] > 0, extras
    assert sum(rejected.values()) == rejected["publisher"]
    assert extras["states_ignored"] > 0
    assert extras["touchdowns_ignored"] > 0
    assert extras["frames_ignored"] > 0  # the runner never saw the rogue's images
    assert extras["acks_forged"] > 0  # nor did the launcher take its acks
    nodes = extras["nodes"]
    assert nodes["virtual_camera"]["states_ignored"] > 0  # nor rendered its states
    for name in NODES:  # no node took its clock ticks
        assert nodes[name]["ticks_ignored"] > 0, name
    assert nodes["jetson_runner"]["acks_forged"] > 0  # nor the runner its bridge acks
    # The recording says so too, beside the rogue's messages it carried.
    with open_log(log) as recorded:
        bus = recorded.metadata["hil_bus"]
        recording = recorded.metadata["hil_recording"]
    # What the nodes sent and the log lacks at its end is counted, in JSON and log alike.
    assert json.loads(recording["missed_at_end"]) == extras["recording"]["missed_at_end"]
    # Lockstep blocks (`hil.node_specs.congestion`): the recording lost no camera frame.
    assert json.loads(recording["frames_lost"]) == extras["recording"]["frames_lost"] == 0
    assert json.loads(recording["messages"]) == extras["recording"]["messages"] > 0
    assert json.loads(bus["commands_rejected"]) == rejected
    assert int(bus["states_ignored"]) == extras["states_ignored"]
    assert int(bus["touchdowns_ignored"]) == extras["touchdowns_ignored"]


def test_hil_up_connect_lets_an_existing_session_watch_the_run(rogue_run):
    result, seen = rogue_run.result, rogue_run.seen
    assert result.frames_processed > 0
    # Every decision's command went past the watcher, and the states it came from
    # (the run's own: the rogue's samples are not counted).
    assert seen.get(topics.FLIGHT_CONTROL, 0) >= result.frames_processed
    assert seen.get(topics.UAV_STATE, 0) >= result.frames_processed


def test_in_secure_mode_rogues_with_no_certificate_or_another_roles_get_nothing_through(
    tmp_path,
):
    from hil.bus.certs import check_secure_dir, make_certs

    make_certs(tmp_path / "certs")
    ports = distinct_ports()
    launch = Launch(
        scenario=str(FIXTURE),
        secure=str(tmp_path / "certs"),
        nodes={name: NodeLaunch(listen=(f"tls/127.0.0.1:{port}",)) for name, port in ports.items()},
    )
    stop = threading.Event()
    sent: dict[str, int] = {}
    with_cert: dict[str, int] = {}
    # One rogue tries plain TCP to the nodes' TLS ports: no link comes up. The other
    # holds the camera's valid certificate: it connects, but may not put commands,
    # states or touchdowns (Zenoh's access control, hil.bus.access).
    camera = check_secure_dir(tmp_path / "certs", "camera")
    rogues = [
        threading.Thread(
            target=_rogue,
            args=([f"tcp/127.0.0.1:{p}" for p in ports.values()], stop, sent),
            daemon=True,
        ),
        threading.Thread(
            target=_rogue,
            args=([f"tls/127.0.0.1:{p}" for p in ports.values()], stop, with_cert, camera),
            daemon=True,
        ),
    ]
    for rogue in rogues:
        rogue.start()
    try:
        (tmp_path / "run").mkdir()
        result, extras = run_up(launch, lockstep=True, work_dir=tmp_path / "run")
    finally:
        stop.set()
        for rogue in rogues:
            rogue.join(10)
    land = run_landing(load_scenario(str(FIXTURE)))
    assert sent.get("commands", 0) > 40, "the rogue never got going"
    assert with_cert.get("commands", 0) > 40, "the rogue with a certificate never got going"
    assert result.digest == land.digest
    assert result.inside_target == land.inside_target
    # Nothing of the rogues' reached any node's gate: there was nothing to reject.
    assert sum(extras["commands_rejected"].values()) == 0
    assert extras["states_ignored"] == 0
    assert extras["touchdowns_ignored"] == 0
