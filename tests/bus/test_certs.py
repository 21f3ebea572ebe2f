"""Secure mode: `hil certs` makes the CA and role certificates; only their holders talk."""

from __future__ import annotations

import json
import shutil
import time

import pytest

from hil import topics
from hil.bus import ZenohConfig, ZenohTransport, free_loopback_port
from hil.bus.certs import ROLES, check_secure_dir, make_certs
from hil.bus.errors import BusConfigError, SecureDirError, ZenohConfigFileError
from hil.msgs import encode, new

from .cli_helpers import run_hil

FLIGHT = "hil_msgs/msg/FlightControl"


@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("certs")
    make_certs(folder)
    return folder


def test_hil_certs_writes_a_ca_and_a_checked_pair_per_role(tmp_path):
    proc = run_hil("certs", str(tmp_path / "c"))
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in (tmp_path / "c").iterdir())
    names_expected = ["ca.pem", "ca.key", *(f"{r}.{e}" for r in ROLES for e in ("pem", "key"))]
    assert names == sorted(names_expected)
    assert (tmp_path / "c" / "ca.key").stat().st_mode & 0o077 == 0
    for role in ROLES:
        files = check_secure_dir(tmp_path / "c", role)
        assert files.role == role
        assert (tmp_path / "c" / f"{role}.key").stat().st_mode & 0o077 == 0
    again = run_hil("certs", str(tmp_path / "c"))
    assert again.returncode == 2
    assert again.stderr.count("\n") == 1
    assert "already holds ca.pem" in again.stderr


def test_hil_certs_issues_a_party_certificate_from_the_kept_ca(tmp_path):
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    folder = tmp_path / "c"
    assert run_hil("certs", str(folder)).returncode == 0
    proc = run_hil("certs", str(folder), "--issue", "team-a", "--role", "runner")
    assert proc.returncode == 0, proc.stderr
    cert = x509.load_pem_x509_certificate((folder / "team-a.pem").read_bytes())
    ca = x509.load_pem_x509_certificate((folder / "ca.pem").read_bytes())
    cert.verify_directly_issued_by(ca)
    assert [a.value for a in cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)] == ["runner"]
    assert (folder / "team-a.key").stat().st_mode & 0o077 == 0
    # Used as the runner's files, it passes the same check as hil's own.
    shutil.copy(folder / "team-a.pem", folder / "runner.pem")
    shutil.copy(folder / "team-a.key", folder / "runner.key")
    assert check_secure_dir(folder, "runner").role == "runner"
    for argv, says in [
        (("--issue", "team-a", "--role", "runner"), "already holds team-a.pem"),
        (("--issue", "x", "--role", "pilot"), "--role: expected one of"),
        (("--issue", "x", "--role", "launcher"), "--role: expected one of"),
        (("--issue", "x"), "--role is required"),
        (("--issue", "ca", "--role", "camera"), "--issue: expected a name"),
        (("--role", "camera"), "--role goes with --issue"),
    ]:
        bad = run_hil("certs", str(folder), *argv)
        assert bad.returncode == 2, (argv, bad.stderr)
        assert bad.stderr.count("\n") == 1, bad.stderr
        assert says in bad.stderr, bad.stderr
    (folder / "ca.key").unlink()
    gone = run_hil("certs", str(folder), "--issue", "y", "--role", "camera")
    assert gone.returncode == 2
    assert "no ca.key" in gone.stderr
    assert (
        run_hil("certs", str(folder), "--issue", "team-a", "--role", "camera", "--force").returncode
        == 2
    )


def test_a_bad_secure_dir_is_one_line_naming_what_is_wrong(tmp_path, certs):
    with pytest.raises(SecureDirError, match="not a directory"):
        check_secure_dir(tmp_path / "none", "runner")
    partial = tmp_path / "partial"
    shutil.copytree(certs, partial)
    (partial / "runner.key").unlink()
    with pytest.raises(SecureDirError, match=r"no runner\.key"):
        check_secure_dir(partial, "runner")
    # A certificate of another role under this role's name.
    swapped = tmp_path / "swapped"
    shutil.copytree(certs, swapped)
    shutil.copy(certs / "camera.pem", swapped / "bridge.pem")
    with pytest.raises(SecureDirError, match="common name"):
        check_secure_dir(swapped, "bridge")
    # A certificate from another CA.
    other = tmp_path / "other"
    make_certs(other)
    foreign = tmp_path / "foreign"
    shutil.copytree(certs, foreign)
    shutil.copy(other / "runner.pem", foreign / "runner.pem")
    with pytest.raises(SecureDirError, match="not signed by"):
        check_secure_dir(foreign, "runner")
    # Expired: valid for 0 days.
    expired = tmp_path / "expired"
    make_certs(expired, days=0)
    time.sleep(0.01)
    with pytest.raises(SecureDirError, match="not valid now") as info:
        check_secure_dir(expired, "runner")
    assert "\n" not in str(info.value)


def test_secure_mode_refuses_plain_tcp_endpoints(certs):
    files = check_secure_dir(certs, "runner")
    with pytest.raises(BusConfigError, match="tls/ endpoints only"):
        ZenohConfig(listen=("tcp/127.0.0.1:0",), secure=files)
    # A tcp/ endpoint given with --secure is refused as docs/nodes.md says (it was
    # quietly turned into tls/), naming the option and the endpoint.
    for option in ("listen", "connect"):
        with pytest.raises(
            BusConfigError, match=rf"--{option}='tcp/127.0.0.1:7447', expected tls/"
        ):
            ZenohConfig.from_options(**{option: ["tcp/127.0.0.1:7447"]}, secure=files)
    config = ZenohConfig.from_options(connect=["tls/127.0.0.1:7447"], secure=files)
    assert config.listen == ("tls/127.0.0.1:0",)  # the default listener is TLS
    assert config.connect == ("tls/127.0.0.1:7447",)


def _delivered(listener: ZenohConfig, talker: ZenohConfig) -> int:
    """How many of 5 flight commands the talker's session gets to the listener's."""
    got: list[object] = []
    with ZenohTransport(listener, node="listener") as a:
        a.subscribe("/dji/flight_control", FLIGHT, got.append)
        try:
            b = ZenohTransport(talker, node="talker")
        except Exception:
            return 0
        with b:
            pub = b.publisher("/dji/flight_control", FLIGHT)
            pub.wait_matched(2.0)
            for i in range(5):
                pub.publish(encode(new(FLIGHT, frame_seq=i), FLIGHT), i)
            time.sleep(0.5)
    return len(got)


def test_only_a_holder_of_the_cas_certificate_gets_through(tmp_path, certs):
    port = free_loopback_port()
    bridge = check_secure_dir(certs, "bridge")
    listener = ZenohConfig(listen=(f"tls/127.0.0.1:{port}",), secure=bridge)
    ours = ZenohConfig(
        listen=("tls/127.0.0.1:0",),
        connect=(f"tls/127.0.0.1:{port}",),
        secure=check_secure_dir(certs, "runner"),
    )
    assert _delivered(listener, ours) == 5
    # No certificate at all: plain TCP cannot reach a TLS listener, nor TLS without one.
    plain = ZenohConfig(connect=(f"tcp/127.0.0.1:{port}",))
    assert _delivered(listener, plain) == 0
    # A certificate from another CA.
    make_certs(tmp_path / "other")
    stranger = ZenohConfig(
        listen=("tls/127.0.0.1:0",),
        connect=(f"tls/127.0.0.1:{port}",),
        secure=check_secure_dir(tmp_path / "other", "runner"),
    )
    assert _delivered(listener, stranger) == 0


@pytest.mark.parametrize(
    "argv",
    [
        ["up", "--scenario", "static", "--secure", "{dir}"],
        ["node", "jetson-runner", "--secure", "{dir}"],
        ["record", "-o", "{out}", "--secure", "{dir}"],
    ],
)
def test_every_command_refuses_an_unusable_secure_dir_in_one_line(tmp_path, argv):
    empty = tmp_path / "empty"
    empty.mkdir()
    args = [a.format(dir=empty, out=tmp_path / "o.mcap") for a in argv]
    proc = run_hil(*args)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"error: secure mode {empty}: no "), proc.stderr


def test_access_control_lets_only_a_topics_owner_put_on_it(certs):
    port = free_loopback_port()
    bridge = ZenohConfig(
        listen=(f"tls/127.0.0.1:{port}",), secure=check_secure_dir(certs, "bridge")
    )

    def from_role(role: str, topic: str) -> int:
        talker = ZenohConfig(
            listen=("tls/127.0.0.1:0",),
            connect=(f"tls/127.0.0.1:{port}",),
            secure=check_secure_dir(certs, role),
        )
        got: list[object] = []
        with ZenohTransport(bridge, node="dji_bridge") as a:
            a.subscribe(topic, FLIGHT, got.append)
            with ZenohTransport(talker, node=role) as b:
                pub = b.publisher(topic, FLIGHT)
                pub.wait_matched(2.0)
                for i in range(5):
                    pub.publish(encode(new(FLIGHT, frame_seq=i), FLIGHT), i)
                time.sleep(0.5)
        return len(got)

    assert from_role("runner", "/dji/flight_control") == 5
    # A valid certificate of another role: it connects, but its puts are denied.
    assert from_role("camera", "/dji/flight_control") == 0
    assert from_role("recorder", "/dji/flight_control") == 0
    # Nobody owns a topic outside the table.
    assert from_role("runner", "/dji/other") == 0


def test_the_rules_name_every_topic_a_node_publishes():
    from hil import topics
    from hil.bus.access import TOPIC_OWNERS, access_control

    owned = {t for ts in TOPIC_OWNERS.values() for t in ts}
    assert set(topics.TOPIC_TYPES) <= owned
    acl = access_control(3)
    keys = {k for rule in acl["rules"] for k in rule["key_exprs"]}
    assert "3/dji/flight_control/*/*" in keys
    assert acl["default_permission"] == "deny"


def _acl_file(tmp_path, section) -> str:
    path = tmp_path / "acl.json5"
    path.write_text(json.dumps({"access_control": section}))
    return str(path)


def test_a_files_own_access_control_is_checked_against_every_roles_topics(tmp_path, certs):
    from hil.bus.access import access_control, denied_put

    ours = access_control()
    assert denied_put(ours) is None
    secure = check_secure_dir(certs, "runner")
    ZenohConfig(listen=("tls/127.0.0.1:0",), file=_acl_file(tmp_path, ours), secure=secure)
    # Without the runner's policy its commands would vanish at every receiver.
    no_runner = {**ours, "policies": [p for p in ours["policies"] if p["subjects"] != ["runner"]]}
    assert denied_put(no_runner) == ("runner", topics.FLIGHT_CONTROL)
    # Default allow: only a deny rule that reaches a topic's owner is a problem.
    deny_state = {
        "enabled": True,
        "default_permission": "allow",
        "rules": [
            {
                "id": "no-state",
                "messages": ["put"],
                "flows": ["ingress"],
                "permission": "deny",
                "key_exprs": ["0/uav/state/**"],
            }
        ],
        "subjects": [{"id": "everyone"}],
        "policies": [{"rules": ["no-state"], "subjects": ["everyone"]}],
    }
    assert denied_put(deny_state) == ("bridge", "/uav/state")
    assert denied_put({**deny_state, "enabled": False}) is None
    with pytest.raises(ZenohConfigFileError, match="denies the bridge its own topic /uav/state"):
        ZenohConfig(
            listen=("tls/127.0.0.1:0",), file=_acl_file(tmp_path, deny_state), secure=secure
        )
    # Outside secure mode hil adds no rules and checks none.
    ZenohConfig(file=_acl_file(tmp_path, deny_state))


def test_a_files_access_control_must_let_each_role_receive_what_it_subscribes(tmp_path, certs):
    from hil.bus.access import access_control, denied_read

    ours = access_control()
    assert denied_read(ours) is None
    # Without the runner's read rule no session would send it a frame.
    no_reads = {**ours, "rules": [r for r in ours["rules"] if r["id"] != "runner-reads"]}
    assert denied_read(no_reads) == ("runner", topics.CAMERA_IMAGE)
    secure = check_secure_dir(certs, "runner")
    kept = "keeps /camera/image/compressed from the runner"
    with pytest.raises(ZenohConfigFileError, match=kept):
        ZenohConfig(listen=("tls/127.0.0.1:0",), file=_acl_file(tmp_path, no_reads), secure=secure)
    # The recorder reads every topic: one denied egress rule is enough to refuse.
    deny_commands = {
        "enabled": True,
        "default_permission": "allow",
        "rules": [
            {
                "id": "no-commands-out",
                "messages": ["put"],
                "flows": ["egress"],
                "permission": "deny",
                "key_exprs": ["0/dji/**"],
            }
        ],
        "subjects": [{"id": "recorder", "cert_common_names": ["recorder"]}],
        "policies": [{"rules": ["no-commands-out"], "subjects": ["recorder"]}],
    }
    assert denied_read(deny_commands) == ("recorder", topics.FLIGHT_CONTROL)
    # A rule on the way in only does not keep anything from a reader.
    inbound = {**deny_commands, "rules": [{**deny_commands["rules"][0], "flows": ["ingress"]}]}
    assert denied_read(inbound) is None


def test_hil_up_refuses_an_acl_that_denies_a_node_in_one_line(tmp_path, certs):
    from hil.bus.access import access_control

    ours = access_control()
    no_camera = {**ours, "policies": [p for p in ours["policies"] if p["subjects"] != ["camera"]]}
    acl = _acl_file(tmp_path, no_camera)
    proc = run_hil("up", "--scenario", "static", "--secure", str(certs), "--zenoh-config", acl)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"error: Zenoh config {acl}: access_control denies the camera")
