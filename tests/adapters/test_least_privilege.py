"""Secure mode, least privilege: a peer of each role receives only what its role reads.

A lockstep ``hil up --secure`` run on loopback (real TLS Zenoh sessions, the run's
own certificates), and beside it one peer per certificate role, each connected to
every node and subscribed to every topic of the run. The generated access rules
(`hil.bus.access`) let a session send a put only to the roles that subscribe its
topic (the catalog's ``subscribes``), the recorder's and the launcher's roles
excepted: so the camera-certificate peer never sees a flight command, while the
runner still gets its frames (the run is step for step the one ``hil land`` flies)
and the recorder-certificate peer gets every topic.
"""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from hil import topics
from hil.bus import SessionError, ZenohConfig, ZenohTransport
from hil.bus.access import TOPIC_OWNERS, TOPIC_READERS
from hil.bus.certs import ROLES, check_secure_dir, make_certs
from hil.land import run_landing
from hil.sim.scenario import load_scenario
from hil.up import Launch, NodeLaunch, run_up

from .test_rogue import FIXTURE, _wait_listening, distinct_ports

#: Every topic a node of the run may put on.
ALL_TOPICS = tuple(dict.fromkeys(t for ts in TOPIC_OWNERS.values() for t in ts))


def _listen(
    role: str, certs: Path, endpoints: list[str], got: dict[str, int], ready: threading.Event
) -> ZenohTransport | None:
    """A peer with ``role``'s certificate subscribed to every topic, counting per topic."""
    config = ZenohConfig.from_options(connect=endpoints, secure=check_secure_dir(certs, role))
    try:
        bus = ZenohTransport(config, node=f"peer_{role}")
    except SessionError:
        return None
    lock = threading.Lock()

    def count(sample) -> None:
        with lock:
            got[sample.topic] = got.get(sample.topic, 0) + 1

    for topic in ALL_TOPICS:
        bus.subscribe(topic, None, count)  # no token: the run cannot wait for it
    ready.set()
    return bus


@pytest.fixture(scope="module")
def secure_run(tmp_path_factory):
    """One secure lockstep run with a listening peer of every role; what each got."""
    tmp_path = tmp_path_factory.mktemp("least_privilege")
    certs = tmp_path / "certs"
    make_certs(certs)
    ports = distinct_ports()
    endpoints = [f"tls/127.0.0.1:{p}" for p in ports.values()]
    launch = Launch(
        scenario=str(FIXTURE),
        secure=str(certs),
        nodes={name: NodeLaunch(listen=(f"tls/127.0.0.1:{port}",)) for name, port in ports.items()},
    )
    got: dict[str, dict[str, int]] = {role: {} for role in ROLES}
    peers: list[ZenohTransport] = []
    # The nodes' listeners come up with the run: each peer waits until every one accepts
    # (Zenoh's connect retries back off: a session opened early linked to a node late,
    # after the run in one CI run), then keeps trying until its session opens.
    stop = threading.Event()

    def join(role: str) -> None:
        ready = threading.Event()
        _wait_listening(endpoints, stop)
        while not stop.is_set():
            bus = _listen(role, certs, endpoints, got[role], ready)
            if bus is not None:
                peers.append(bus)
                return
            stop.wait(0.2)

    threads = [threading.Thread(target=join, args=(role,), daemon=True) for role in ROLES]
    for thread in threads:
        thread.start()
    try:
        (tmp_path / "run").mkdir()
        result, extras = run_up(launch, lockstep=True, work_dir=tmp_path / "run")
    finally:
        stop.set()
        for thread in threads:
            thread.join(10)
        for bus in peers:
            bus.close()
    return result, extras, {role: dict(counts) for role, counts in got.items()}


def test_the_run_is_the_in_process_one_with_every_role_listening(secure_run):
    result, extras, _ = secure_run
    land = run_landing(load_scenario(str(FIXTURE)))
    # The runner got its frames and the bridge its commands: the same run, bit for bit.
    assert result.frames_processed > 0
    assert result.digest == land.digest
    assert extras["frames_lost"] == 0


def test_a_camera_certificate_never_receives_a_command(secure_run):
    _, _, got = secure_run
    camera = got["camera"]
    assert camera.get(topics.UAV_STATE, 0) > 0, camera  # its link was up: it got its input
    assert camera.get(topics.FLIGHT_CONTROL, 0) == 0, camera
    assert camera.get(topics.GIMBAL_ROTATION, 0) == 0, camera


@pytest.mark.parametrize("role", [r for r in ROLES if TOPIC_READERS[r] is not None])
def test_each_role_receives_only_the_topics_it_subscribes(secure_run, role):
    _, _, got = secure_run
    reads = TOPIC_READERS[role]
    assert reads, role
    assert set(got[role]) <= set(reads), (role, got[role])
    assert got[role], f"the {role} peer received nothing: its link never came up"


@pytest.mark.parametrize("role", [r for r in ROLES if TOPIC_READERS[r] is None])
def test_the_recorder_and_launcher_roles_receive_every_topic(secure_run, role):
    _, _, got = secure_run
    # Every topic the run published on (the camera's raw frames are off in this run).
    for topic in (
        topics.FLIGHT_CONTROL,
        topics.GIMBAL_ROTATION,
        topics.UAV_STATE,
        topics.CAMERA_IMAGE,
        topics.CAMERA_INFO,
        topics.DETECTION,
        topics.TOUCHDOWN,
    ):
        assert got[role].get(topic, 0) > 0, (role, topic, got[role])
