"""`hil budget` over logs whose stage timings are malformed: each one is counted, never
judged, and never silently dropped (docs/architecture.md §9, §10)."""

from __future__ import annotations

import json

import pytest

from hil import topics
from hil.budget import budget_from_log
from hil.cli import main
from hil.log.writer import McapWriter
from hil.msgs import encode, header, new

TIMING = topics.TOPIC_TYPES[topics.STAGE_TIMING]
MS = 1_000_000
#: A healthy frame: 30 ms end to end, well inside the 125 ms period.
GOOD = {"decode": 5 * MS, "detect": 20 * MS, "control": 5 * MS}


def timing(n: int, stages: list[str], durations: list[int]) -> bytes:
    msg = new(
        TIMING,
        header=header(n * 125 * MS, "camera_optical"),
        frame_seq=n,
        capture_ns=n * 125 * MS,
        stage=stages,
        start_ns=[0] * len(durations),
        duration_ns=durations,
    )
    return encode(msg, TIMING)


def write_log(path, payloads: list[bytes]):
    with McapWriter(path) as w:
        for n, data in enumerate(payloads):
            t = n * 125 * MS
            w.write_message(topics.STAGE_TIMING, TIMING, data, t, t)
    return path


def good(n: int) -> bytes:
    return timing(n, list(GOOD), list(GOOD.values()))


@pytest.fixture
def malformed_log(tmp_path):
    """Ten good frames and three bad ones that, judged, would each hide a deadline miss.

    A negative duration: 200 ms of detection minus 150 ms of "transport" sums to 50 ms.
    Lists of different lengths: a 200 ms detection whose stage name is missing. And a
    message that does not decode at all (the reader counts it as a problem).
    """
    payloads = [good(n) for n in range(10)]
    payloads.append(timing(10, ["transport", "detect"], [-150 * MS, 200 * MS]))
    payloads.append(timing(11, ["decode"], [5 * MS, 200 * MS]))
    payloads.append(good(12)[:4] + b"\xff\xff\xff\x7f")
    return write_log(tmp_path / "malformed.mcap", payloads)


def test_malformed_timings_are_counted_and_left_out_of_the_verdict(malformed_log):
    report, skipped = budget_from_log(malformed_log)
    assert skipped == 3
    assert report.e2e.count == 10
    assert report.e2e.max_ns == 30 * MS  # none of the bad frames was judged
    assert report.deadline_misses == 0
    assert set(report.stages) == set(GOOD)  # the "transport" of the bad frame is not kept


def test_the_count_of_malformed_timings_is_printed_and_in_the_json(malformed_log, capsys):
    assert main(["budget", str(malformed_log), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["skipped_messages"] == 3
    assert main(["budget", str(malformed_log)]) == 0
    out = capsys.readouterr().out
    assert "skipped   3 malformed timing messages" in out


def test_a_log_whose_every_timing_is_malformed_is_a_one_line_error(tmp_path, capsys):
    log = write_log(tmp_path / "bad.mcap", [timing(0, ["detect"], [-1])])
    code = main(["budget", str(log)])
    _, err = capsys.readouterr()
    assert code == 2
    assert err.count("\n") == 1
    assert err.startswith(f"error: {log}: no {topics.STAGE_TIMING} messages to judge")


def test_a_frame_over_the_period_fails_the_verdict_next_to_malformed_ones(tmp_path, capsys):
    slow = timing(3, list(GOOD), [5 * MS, 130 * MS, 5 * MS])
    payloads = [good(0), good(1), timing(2, ["detect"], [-5]), slow]
    log = write_log(tmp_path / "slow.mcap", payloads)
    report, skipped = budget_from_log(log)
    assert (skipped, report.deadline_misses, report.passed) == (1, 1, False)
    assert main(["budget", str(log)]) == 1
    assert "verdict FAIL: deadline misses" in capsys.readouterr().out


def test_a_damaged_chunk_of_timings_is_counted_not_dropped_in_silence(tmp_path):
    from hil.log.mcap_scan import scan_mcap

    log = tmp_path / "chunks.mcap"
    with McapWriter(log, chunk_size=600, compression="none") as w:
        for n in range(40):
            w.write_message(topics.STAGE_TIMING, TIMING, good(n), n * 125 * MS, n * 125 * MS)
    with log.open("rb") as f:
        chunks = [u.offset for u in scan_mcap(log, f).units if u.chunk]
    raw = bytearray(log.read_bytes())
    raw[chunks[len(chunks) // 2] + 100] ^= 0xFF  # its CRC no longer matches
    log.write_bytes(bytes(raw))
    report, skipped = budget_from_log(log)
    assert report.e2e.count < 40
    assert skipped == 1
