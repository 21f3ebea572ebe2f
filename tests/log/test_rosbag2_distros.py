"""The ROS 2 bag folders hil writes open in Humble's and Jazzy's rosbag2.

Humble's reader takes each topic's ``offered_qos_profiles`` as a string and its
player decodes integer policies; Jazzy's reads versions 4-8 as such a string and 9
as a YAML list (`rosbag2_rules` follows both sources: github.com/ros2/rosbag2,
branches ``humble`` and ``jazzy``). hil's default, version 8, is read by both;
``--ros-distro jazzy`` writes Jazzy's own version 9, which Humble refuses. The real
reader that installs from PyPI, ``rosbags``, reads every output too.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader as Reader2

from hil.cli import main
from hil.log import convert, open_log
from hil.log.qos import HIL_PROFILE
from tests.log.rosbag2_rules import (
    RefusedError,
    read_humble,
    read_humble_qos,
    read_jazzy,
    read_jazzy_qos,
)

ROOT = Path(__file__).resolve().parents[2]
LANDING = ROOT / "fixtures" / "logs" / "landing.mcap"
COMMITTED = ROOT / "fixtures" / "logs" / "landing_ros2"

# HIL_PROFILE as rmw's enums: keep_last 1, reliable 1, volatile 2, automatic 1.
INF = (9_223_372_036, 854_775_807)
HIL_QOS = {
    "history": 1,
    "reliability": 1,
    "durability": 2,
    "liveliness": 1,
    "depth": HIL_PROFILE.depth,
    "deadline": INF,
    "lifespan": INF,
    "liveliness_lease_duration": INF,
    "avoid_ros_namespace_conventions": False,
}


def _storage_qos(folder: Path) -> dict[str, str]:
    """Each topic's QoS text as the storage holds it (a .db3's topics, MCAP channels)."""
    for db3 in folder.glob("*.db3"):
        with sqlite3.connect(db3) as db:
            return dict(db.execute("SELECT name, offered_qos_profiles FROM topics"))
    (mcap,) = folder.glob("*.mcap")
    with mcap.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return {c.topic: c.metadata["offered_qos_profiles"] for c in summary.channels.values()}


@pytest.fixture(scope="module")
def landing_counts() -> dict[str, int]:
    with open_log(LANDING) as log:
        return dict(log.message_counts)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_the_default_bag_opens_in_humble_and_jazzy_with_every_topic_and_its_qos(
    tmp_path, storage, landing_counts
):
    out = tmp_path / "out"
    convert(LANDING, out, storage=storage)
    text = (out / "metadata.yaml").read_text()
    humble, jazzy = read_humble(text), read_jazzy(text)
    assert humble["version"] == jazzy["version"] == 8
    assert humble["storage_identifier"] == storage
    for seen in (humble, jazzy):
        counts = {name: topic[3] for name, topic in seen["topics"].items()}
        assert counts == landing_counts
        assert all(topic[2] == [HIL_QOS] for topic in seen["topics"].values())
        assert seen["message_count"] == sum(landing_counts.values())
    assert jazzy["custom_data"]["hil.result/final_phase"] == "LANDED"
    # What the player reads when it asks the storage (a bag file opened alone).
    for qos in _storage_qos(out).values():
        assert read_humble_qos(qos) == read_jazzy_qos(qos) == [HIL_QOS]
    with Reader2(out) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == landing_counts


def test_jazzys_own_version_9_is_what_humble_refuses_and_jazzy_reads(tmp_path):
    out = tmp_path / "out"
    assert main(["convert", str(LANDING), str(out), "--ros-distro", "jazzy", "--quiet"]) == 0
    text = (out / "metadata.yaml").read_text()
    with pytest.raises(RefusedError, match="string of a SequenceNode"):
        read_humble(text)
    jazzy = read_jazzy(text)
    assert jazzy["version"] == 9
    assert all(topic[2] == [HIL_QOS] for topic in jazzy["topics"].values())
    with Reader2(out) as reader:
        assert reader.message_count == jazzy["message_count"]


def _without(text: str, field: str) -> str:
    data = yaml.safe_load(text)
    del data["rosbag2_bagfile_information"][field]
    return yaml.safe_dump(data)


def test_the_rules_refuse_what_the_sources_refuse():
    good = (COMMITTED / "metadata.yaml").read_text()
    assert read_humble(good)["version"] == 8
    # Humble's player needs integer policies; Jazzy's tells names from integers.
    named = "- history: keep_last\n  depth: 1\n  reliability: reliable\n"
    with pytest.raises(RefusedError, match="integer of 'keep_last'"):
        read_humble_qos(named)
    for field in ("version", "files", "relative_file_paths", "message_count"):
        with pytest.raises(RefusedError, match=field):
            read_humble(_without(good, field))
    no_distro = _without(good, "ros_distro")
    read_humble(no_distro)  # Humble never reads it
    with pytest.raises(RefusedError, match="ros_distro"):
        read_jazzy(no_distro)


def test_the_committed_ros2_fixture_opens_in_both():
    text = (COMMITTED / "metadata.yaml").read_text()
    assert read_humble(text)["topics"] == read_jazzy(text)["topics"]


def test_a_bad_distro_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["convert", str(LANDING), str(tmp_path / "out"), "--ros-distro", "foxy"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "--ros-distro" in err
    assert "foxy" in err
    assert not (tmp_path / "out").exists()


def test_a_bare_hil_mcap_offers_humble_integer_policies(tmp_path):
    # A hil MCAP is what `ros2 bag play` opens directly: Humble's player reads the
    # channel's offered_qos_profiles as integers (a name throws), like a folder's.
    with LANDING.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    for channel in summary.channels.values():
        qos = channel.metadata["offered_qos_profiles"]
        assert read_humble_qos(qos) == read_jazzy_qos(qos) == [HIL_QOS], channel.topic
    out = tmp_path / "copy.mcap"
    convert(LANDING, out)
    with out.open("rb") as f:
        copied = make_reader(f).get_summary()
    assert copied is not None
    for channel in copied.channels.values():
        assert read_humble_qos(channel.metadata["offered_qos_profiles"]), channel.topic
