"""`hil up` says what it joined and whether TLS was on (issue 33)."""

from __future__ import annotations

import json
import textwrap
import time

import pytest

from hil.bus import ZenohConfig, ZenohTransport, free_loopback_port
from hil.bus.certs import make_certs
from hil.bus.zenoh_transport import unreachable
from hil.commands.up import _links

from .cli_helpers import run_hil

SHORT = """
name = "short"
[platform]
motion = "static"
[run]
timeout_s = 2.0
"""


def test_unreachable_is_none_for_a_listening_peer_and_a_line_for_nothing():
    port = free_loopback_port()
    with ZenohTransport(ZenohConfig.loopback(port)):
        assert unreachable(f"tcp/127.0.0.1:{port}") is None
    why = unreachable(f"tcp/127.0.0.1:{free_loopback_port()}")
    assert why is not None
    assert "\n" not in why


def test_a_connect_that_reaches_nothing_is_one_line_exit_2_before_any_node(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"  # nothing listens there
    started = time.monotonic()
    proc = run_hil("up", "--scenario", "static", "--connect", endpoint, "--json")
    took = time.monotonic() - started
    assert proc.returncode == 2, proc.stdout[-500:]
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(
        f"error: hil up: --connect {endpoint}: no Zenoh router or peer answers there ("
    )
    assert took < 10.0  # the probe is bounded (3 s) and no node was started


def test_the_summary_names_tls_and_what_was_joined():
    assert _links({"tls": True, "certs": "certs/", "connect": []}) == (
        "mutual TLS on every link (certificates of certs/)"
    )
    assert _links({"tls": False, "connect": ["tcp/localhost:7447"]}) == (
        "TCP without TLS (no --secure), joined tcp/localhost:7447"
    )


@pytest.mark.slow
def test_a_secure_run_says_tls_in_its_json(tmp_path):
    certs = tmp_path / "certs"
    make_certs(certs)
    scenario = tmp_path / "short.toml"
    scenario.write_text(textwrap.dedent(SHORT))
    proc = run_hil("up", "--scenario", str(scenario), "--secure", str(certs), "--json",
                   timeout_s=120.0)  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr
    body = json.loads(proc.stdout)
    assert body["links"] == {"tls": True, "certs": str(certs), "connect": []}
