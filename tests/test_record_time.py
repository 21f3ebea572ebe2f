"""A recording's clock: log times from the scenario's start time, header stamps in
stream time, the digest untouched; metadata names the scenario as it was given."""

import datetime
import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.reader import make_reader

from hil import topics
from hil.cli import main
from hil.errors import HilError
from hil.msgs.cdr import decode, stamp_ns
from hil.replay import REPLAY_PREFIX
from hil.sim.scenario import DEFAULT_START_TIME, DEFAULT_START_TIME_NS, epoch_ns, parse_scenario

SHORT = """
[uav]
start_m = [-0.6, 0.3, 2.2]
gimbal_pitch_deg = -80.0
start_jitter_m = 0.0
[render]
jpeg_quality = 40
[run]
timeout_s = 1.0
"""


def _messages(path):
    with Path(path).open("rb") as f:
        reader = make_reader(f)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        rows = [
            (channel.topic, schema.name, message.log_time, message.publish_time, message.data)
            for schema, channel, message in reader.iter_messages()
        ]
    return rows, meta


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same short landing recorded with the default start time and with another."""
    tmp = tmp_path_factory.mktemp("clock")
    out = {}
    for name, text in (
        ("default", SHORT),
        ("dated", SHORT + "start_time = 2031-07-04T09:30:00.25-04:00\n"),
    ):
        scenario = tmp / f"{name}.toml"
        scenario.write_text(text)
        log = tmp / f"{name}.mcap"
        assert main(["land", "--scenario", str(scenario), "--record", str(log)]) in (0, 1)
        out[name] = log
    return out


def test_log_times_start_at_the_start_time_and_header_stamps_at_0(runs):
    rows, meta = _messages(runs["default"])
    first_log = min(r[2] for r in rows)
    assert first_log == DEFAULT_START_TIME_NS  # the first frame is captured at stream time 0
    assert datetime.datetime.fromtimestamp(first_log / 1e9, datetime.UTC).year == 2025
    for topic, typename, log_ns, pub_ns, data in rows:
        msg = decode(bytes(data), typename)
        if hasattr(msg, "header"):
            # Stream time plus the start: the message's own stamp stays the sim clock.
            assert pub_ns - DEFAULT_START_TIME_NS >= stamp_ns(msg.header) >= 0, topic
            assert log_ns >= pub_ns
    assert meta["hil"]["start_time"] == "2025-01-01T12:00:00Z"
    assert meta["hil"]["start_time_ns"] == str(DEFAULT_START_TIME_NS)


def test_the_start_time_moves_only_the_log_times_not_the_digest(runs):
    default, _ = _messages(runs["default"])
    dated, meta = _messages(runs["dated"])
    start = epoch_ns(datetime.datetime(2031, 7, 4, 13, 30, 0, 250000, tzinfo=datetime.UTC))
    assert meta["hil"]["start_time"] == "2031-07-04T13:30:00.250000Z"
    assert len(default) == len(dated)
    for a, b in zip(default, dated, strict=True):
        assert a[0] == b[0]
        assert b[2] - start == a[2] - DEFAULT_START_TIME_NS
        if a[0] in topics.DIGEST_TOPICS:
            assert bytes(a[4]) == bytes(b[4])  # the digested bytes are the same
    _, default_meta = _messages(runs["default"])
    assert meta["hil.result"]["digest"] == default_meta["hil.result"]["digest"]


def test_a_replay_of_a_dated_log_keeps_its_window_and_its_timeline(runs, tmp_path, capsys):
    log = runs["dated"]
    _, meta = _messages(log)
    recorded = meta["hil.result"]["digest"]
    out = tmp_path / "side.mcap"
    assert main(["replay", str(log), "--out", str(out), "--json"]) == 0
    whole = json.loads(capsys.readouterr().out)
    assert whole["digest"] == recorded
    assert whole["divergent_frames"] == 0
    rows, _ = _messages(out)
    recorded_times = [r[2] for r in rows if r[0] == topics.FLIGHT_CONTROL]
    replayed_times = [r[2] for r in rows if r[0] == REPLAY_PREFIX + topics.FLIGHT_CONTROL]
    # On the recording's own timeline, each at or before the command it replays.
    assert len(replayed_times) == len(recorded_times) > 0
    assert all(r <= c for r, c in zip(replayed_times, recorded_times, strict=True))
    assert min(replayed_times) >= min(r[2] for r in rows if r[0] == topics.CAMERA_IMAGE)
    # A window in seconds from the log's start still holds frames and misses none.
    assert main(["replay", str(log), "--start", "0.25", "--end", "0.75", "--json"]) == 0
    window = json.loads(capsys.readouterr().out)
    assert 0 < window["frames_processed"] < whole["frames_processed"]
    assert window["recorded_not_replayed"] == 0


def test_metadata_names_the_scenario_by_the_path_given_never_resolved(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    Path("mine.toml").write_text(SHORT)
    main(["land", "--scenario", "mine.toml", "--record", "a.mcap"])
    capsys.readouterr()
    _, meta = _messages(tmp_path / "a.mcap")
    assert meta["hil"]["scenario"] == "mine"
    assert meta["hil"]["scenario_source"] == "mine.toml"
    assert str(tmp_path) not in json.dumps(meta)


@given(
    st.datetimes(
        min_value=datetime.datetime(1970, 1, 1),
        max_value=datetime.datetime(2199, 12, 31),
        timezones=st.just(datetime.UTC),
    )
)
def test_start_time_reads_any_instant_to_the_exact_nanosecond(instant):
    text = f"[run]\nstart_time = {instant.isoformat()}\n"
    got = parse_scenario(text).start_time_ns
    assert got == epoch_ns(instant)
    back = datetime.datetime(1970, 1, 1, tzinfo=datetime.UTC) + datetime.timedelta(
        microseconds=got // 1000
    )
    assert back == instant


@pytest.mark.parametrize(
    "value",
    ["2024-06-01T10:00:00", "2024-06-01", "10:00:00", "1969-12-31T23:59:59Z", "'noon'", "1"],
)
def test_a_start_time_without_offset_or_out_of_range_is_refused(value):
    with pytest.raises(HilError, match=r"\[run\] start_time: expected a TOML date-time"):
        parse_scenario(f"[run]\nstart_time = {value}\n", "x.toml")


def test_the_default_start_time_is_fixed():
    assert parse_scenario("").start_time_ns == DEFAULT_START_TIME_NS == epoch_ns(DEFAULT_START_TIME)
