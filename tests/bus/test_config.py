"""Zenoh session settings of `hil.bus.config`."""

from __future__ import annotations

import json
import pickle

import pytest

from hil.bus import (
    BusConfigError,
    BusError,
    EndpointError,
    ZenohConfig,
    free_loopback_port,
    validate_endpoint,
)

from .cli_helpers import run_hil


def test_the_default_is_a_peer_on_loopback_with_multicast_off():
    config = ZenohConfig()
    assert config.mode == "peer"
    assert config.listen == ("tcp/127.0.0.1:0",)
    assert config.connect == ()
    assert config.multicast_scouting is False
    assert config.domain_id == 0


def test_the_zenoh_config_carries_mode_endpoints_and_scouting():
    zconfig = ZenohConfig.loopback(7447, connect=["tcp/127.0.0.1:7448"]).to_zenoh()
    assert json.loads(zconfig.get_json("mode")) == "peer"
    assert json.loads(zconfig.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(zconfig.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7448"]
    assert json.loads(zconfig.get_json("scouting/multicast/enabled")) is False


def test_a_client_needs_a_connect_endpoint_and_does_not_listen():
    with pytest.raises(BusConfigError, match="connect"):
        ZenohConfig(mode="client")
    config = ZenohConfig.from_options(mode="client", connect=["tcp/10.0.0.1:7447"])
    assert config.listen == ()
    assert json.loads(config.to_zenoh().get_json("mode")) == "client"


def test_options_without_listen_default_to_loopback():
    config = ZenohConfig.from_options(connect=["tcp/192.168.1.2:7447"])
    assert config.listen == ("tcp/127.0.0.1:0",)
    assert config.connect == ("tcp/192.168.1.2:7447",)


@pytest.mark.parametrize(
    "endpoint",
    [
        "tcp/127.0.0.1:7447",
        "tcp/127.0.0.1:0",
        "udp/10.0.0.2:7447",
        "tcp/[::1]:7447",
        "tcp/jetson.local:7447",
        "tls/example.com:443?iface=eth0",
        "unixsock-stream//tmp/zenoh.sock",
    ],
)
def test_well_formed_endpoints_are_accepted(endpoint):
    assert validate_endpoint(endpoint) == endpoint


@pytest.mark.parametrize(
    ("endpoint", "problem"),
    [
        ("tcp/nohost", "no <host>:<port>"),
        ("127.0.0.1:7447", "no '<protocol>/' prefix"),
        ("tcp/127.0.0.1:99999", "port '99999'"),
        ("tcp/127.0.0.1:http", "port 'http'"),
        ("tcp/300.1.1.1:7447", "host '300.1.1.1'"),
        ("tcp/[zz]:7447", "host '[zz]'"),
        ("carrier-pigeon/x:1", "unknown protocol"),
    ],
)
def test_a_malformed_endpoint_is_a_one_line_error(endpoint, problem):
    with pytest.raises(EndpointError) as info:
        ZenohConfig(connect=(endpoint,))
    message = str(info.value)
    assert problem in message
    assert repr(endpoint) in message
    assert "\n" not in message
    assert isinstance(info.value, BusError)
    assert str(pickle.loads(pickle.dumps(info.value))) == message


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mode": "router"}, "mode"),
        ({"domain_id": -1}, "domain_id"),
        ({"domain_id": True}, "domain_id"),
        ({"listen": "tcp/127.0.0.1:1"}, "listen"),
    ],
)
def test_bad_values_name_their_field(kwargs, field):
    with pytest.raises(BusConfigError, match=f"bad Zenoh config: {field}="):
        ZenohConfig(**kwargs)


def test_a_free_loopback_port_is_a_port_number():
    assert 0 < free_loopback_port() < 65536


def test_a_port_handed_out_and_not_bound_yet_is_not_handed_out_again():
    # The OS may return an unbound port twice: hil up once listened twice on one.
    picked: list[int] = []
    for _ in range(40):
        picked.append(free_loopback_port(picked))
    assert len(set(picked)) == len(picked)


# --- a Zenoh configuration file (--zenoh-config, ZENOH_SESSION_CONFIG_URI) --------------

REPO = __import__("pathlib").Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "docs" / "zenoh-config.json5"


def test_the_documented_example_config_opens_a_session(tmp_path):
    from hil.bus import ZenohTransport

    config = ZenohConfig.loopback(0)
    with_file = type(config)(listen=config.listen, file=str(EXAMPLE))
    z = with_file.to_zenoh()
    assert json.loads(z.get_json("queries_default_timeout")) == 10000  # the file's
    assert json.loads(z.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]  # hil's
    with ZenohTransport(with_file, node="example") as bus:
        assert bus.zid


def test_the_file_wins_where_it_speaks_and_hil_fills_in_where_it_is_silent(tmp_path):
    path = tmp_path / "z.json5"
    path.write_text('{ listen: { endpoints: ["tcp/127.0.0.1:7999"] }, /* c */ }')
    config = ZenohConfig(connect=("tcp/127.0.0.1:7001",), file=str(path))
    z = config.to_zenoh()
    assert json.loads(z.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7999"]
    assert json.loads(z.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7001"]
    assert json.loads(z.get_json("scouting/multicast/enabled")) is False
    assert json.loads(z.get_json("mode")) == "peer"
    assert "config " + str(path) in config.describe()


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        (None, "no such file"),
        ("{ mode: ", "line 1, column 9: expected"),
        ("{ nosuchkey: 1 }", "unknown field `nosuchkey`"),
    ],
)
def test_a_bad_config_file_is_a_one_line_error_naming_it(tmp_path, text, reason):
    from hil.bus.errors import ZenohConfigFileError

    path = tmp_path / "bad.json5"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ZenohConfigFileError) as info:
        ZenohConfig(file=str(path))
    message = str(info.value)
    assert message.startswith(f"Zenoh config {path}: ")
    assert reason in message
    assert "\n" not in message
    assert ".rs:" not in message  # no Rust source location
    assert pickle.loads(pickle.dumps(info.value)).path == str(path)


@pytest.mark.parametrize(
    "argv",
    [
        ["node", "dji-bridge", "--zenoh-config", "{bad}"],
        ["record", "-o", "{out}", "--zenoh-config", "{bad}"],
        ["up", "--scenario", "static", "--zenoh-config", "{bad}"],
        ["budget", "--live", "--zenoh-config", "{bad}"],
    ],
)
def test_every_command_that_opens_a_session_refuses_a_bad_file_in_one_line(tmp_path, argv):
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: ")
    args = [a.format(bad=bad, out=tmp_path / "o.mcap") for a in argv]
    proc = run_hil(*args)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"error: Zenoh config {bad}: line 1, column 9"), proc.stderr


def test_the_environment_names_the_file_when_no_option_does(monkeypatch, tmp_path):
    from hil.bus.config import CONFIG_ENV, config_file_from_env

    monkeypatch.delenv(CONFIG_ENV, raising=False)
    assert config_file_from_env() is None
    monkeypatch.setenv(CONFIG_ENV, str(EXAMPLE))
    assert config_file_from_env() == str(EXAMPLE)
