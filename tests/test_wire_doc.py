"""docs/wire.md is what tools/make_wire_doc.py writes from hil's definitions.

The hashes it prints are checked against Jazzy's own in tests/msgs/test_typestore.py;
the bridge's handling of ``TypeHashNotSupported`` and of another hash, with a real
Zenoh publisher on loopback, in tests/adapters/test_bridge_report.py.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from hil import topics
from hil.bus.attachment import encode_attachment
from hil.bus.command_gate import REASONS
from hil.bus.keys import topic_key
from hil.msgs import rihs01

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "wire.md"


def test_the_committed_page_is_what_the_generator_writes(tmp_path):
    out = tmp_path / "wire.md"
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "make_wire_doc.py"), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert out.read_text() == PAGE.read_text(), "run python tools/make_wire_doc.py and commit"


def test_the_page_names_every_key_hash_reason_and_field_in_order():
    text = PAGE.read_text()
    for topic, typename in topics.TOPIC_TYPES.items():
        assert f"`{topic_key(topic, typename)}`" in text
        assert f"type hash `{rihs01(typename)}`" in text
    for reason in REASONS:
        assert f"| `{reason}` |" in text
    section = text.split("### `hil_msgs/msg/FlightControl`", 1)[1].split("###", 1)[0]
    fields = re.findall(r"^\| \d+ \| `([a-z_]+)` \|", section, re.M)
    assert fields[:3] == ["header", "frame_seq", "pitch"]
    assert fields[-2:] == ["land", "phase"]
    assert encode_attachment(1, 1_700_000_000_123_456_789, bytes(range(16))).hex(" ") in text
