"""The bad-input corpus: each file gives a one-line error or counted problems."""

from __future__ import annotations

import contextlib

import pytest

from hil.cli import main
from hil.log import LogError, NotALogError, log_info, open_log


def assert_one_line_error(code, err, *fragments):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("text", "a text file"),
        ("empty", "an empty file"),
        ("folder", "a folder without metadata.yaml"),
    ],
)
def test_a_file_that_is_not_a_log_is_a_one_line_error(corpus, name, reason, capsys):
    with pytest.raises(NotALogError, match=reason) as info:
        open_log(corpus[name])
    assert "\n" not in str(info.value)
    assert str(corpus[name]) in str(info.value)
    code = main(["info", str(corpus[name])])
    assert_one_line_error(code, capsys.readouterr().err, reason, str(corpus[name]))


def test_a_missing_path_is_a_one_line_error(tmp_path, capsys):
    code = main(["info", str(tmp_path / "nope.mcap")])
    assert_one_line_error(code, capsys.readouterr().err, "no such file")


def test_a_log_cut_inside_a_chunk_reads_up_to_its_last_whole_chunk(corpus, kit):
    with open_log(corpus["cut_chunk"]) as r:
        assert r.truncated
        assert [p.kind for p in r.problems] == ["truncated"]
        assert r.problems[0].messages is None  # the cut chunk's count is unknown
        messages = list(r.messages())
    assert 0 < len(messages) < kit.PER_TOPIC * len(kit.TOPICS)
    assert r.message_count == len(messages)
    # Whole chunks: every message up to some point, none after.
    times = [m.log_time_ns for m in messages]
    assert times == sorted(times)


def test_a_log_cut_inside_its_summary_loses_no_message(corpus, kit):
    with open_log(corpus["cut_summary"]) as r:
        assert r.truncated
        assert [(p.kind, p.messages) for p in r.problems] == [("truncated", 0)]
        assert len(list(r.messages())) == kit.PER_TOPIC * len(kit.TOPICS)


def test_info_on_a_truncated_log_reports_it_truncated_with_what_is_readable(corpus, capsys):
    info = log_info(corpus["cut_chunk"])
    assert info.truncated
    assert info.message_count > 0
    assert main(["info", str(corpus["cut_chunk"])]) == 0
    out = capsys.readouterr().out
    assert "TRUNCATED" in out
    assert main(["info", "--json", str(corpus["cut_chunk"])]) == 0
    assert '"truncated": true' in capsys.readouterr().out


def test_a_chunk_with_a_bad_crc_is_counted_and_the_others_still_read(corpus, kit):
    with open_log(corpus["bad_crc"]) as r:
        assert not r.truncated
        [problem] = r.problems
        assert problem.kind == "bad-crc"
        assert problem.messages  # counted from its message indexes
        n = len(list(r.messages()))
    assert n + problem.messages == kit.PER_TOPIC * len(kit.TOPICS)


def test_unknown_and_missing_schemas_are_counted_and_known_ones_learned(corpus):
    with open_log(corpus["schemas"]) as r:
        kinds = {(p.topic, p.kind, p.messages) for p in r.problems}
        assert kinds == {("/proto", "unknown-schema", 3), ("/noschema", "unknown-schema", 3)}
        got = {}
        for m in r.messages():
            got.setdefault(m.topic, []).append(m.decode())
    assert set(got) == {"/thing", "/hil/detection"}
    # corpus_msgs/msg/Thing came from the log's own schema text.
    assert got["/thing"][0].x == 2.5
    assert got["/thing"][0].name == "ab"
    assert len(got["/hil/detection"]) == 3


def test_a_message_whose_cdr_does_not_decode_is_counted_and_skipped(corpus):
    with open_log(corpus["undecodable"]) as r:
        frames = [m.decode().frame_seq for m in r.messages()]
        [problem] = r.problems
        assert problem.kind == "undecodable"
        assert problem.topic == "/hil/detection"
        assert problem.log_time_ns == 1
        # Reading again does not count it twice.
        assert len(list(r.messages())) == 2
        assert len(r.problems) == 1
    assert frames == [0, 8]


def test_problems_describe_themselves_on_one_line(corpus):
    for name in ("cut_chunk", "bad_crc", "schemas", "undecodable"):
        with open_log(corpus[name]) as r:
            list(r.messages())
            for problem in r.problems:
                text = problem.describe()
                assert "\n" not in text
                assert problem.kind in text


def test_every_corpus_error_is_a_log_error(corpus):
    for name in ("text", "empty", "folder"):
        with pytest.raises(LogError):
            open_log(corpus[name])


def test_a_truncated_ros1_bag_or_broken_ros2_database_is_a_one_line_error(corpus, tmp_path, capsys):
    from hil.log import LogReadError, convert

    bag = tmp_path / "a.bag"
    convert(corpus["good"], bag)
    cut = tmp_path / "cut.bag"
    cut.write_bytes(bag.read_bytes()[:-10])
    with pytest.raises(LogReadError, match="rosbag reindex"):
        open_log(cut)
    assert_one_line_error(main(["info", str(cut)]), capsys.readouterr().err, "cut.bag")
    folder = tmp_path / "bag2"
    convert(corpus["good"], folder)
    db = next(folder.glob("*.db3"))
    db.write_bytes(db.read_bytes()[:3000])
    with pytest.raises(LogReadError, match="malformed"):
        open_log(folder)


def all_messages(path):
    """Every message of a log with what a reader may not change: topic, type, times, bytes."""
    with open_log(path) as r:
        got = [
            (m.topic, m.typename, m.log_time_ns, m.publish_time_ns, bytes(m.data))
            for m in r.messages()
        ]
        return got, len(r.problems)


def test_any_cut_or_flipped_bytes_raise_report_a_problem_or_lose_nothing(corpus, tmp_path):
    """Never silent loss: each damaged copy raises a `LogError`, reports at least one
    problem, or reads back every message of the healthy log unchanged."""
    import random

    from hil.log import recover

    raw = corpus["good"].read_bytes()
    reference, problems = all_messages(corpus["good"])
    assert problems == 0
    assert len(reference) == 48
    rng = random.Random(3)
    variants = [raw[: rng.randrange(len(raw))] for _ in range(25)]
    for _ in range(25):
        flipped = bytearray(raw)
        flipped[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)
        variants.append(bytes(flipped))
    variants += [raw[:5], b"\x00" + raw[1:]]  # no longer an MCAP file at all: raises
    outcomes = {"raised": 0, "reported": 0, "whole": 0}
    for i, data in enumerate(variants):
        path = tmp_path / f"v{i}.mcap"
        path.write_bytes(data)
        try:
            got, problems = all_messages(path)
        except LogError:
            outcomes["raised"] += 1
            continue
        if problems:
            outcomes["reported"] += 1
        else:
            assert got == reference, f"variant {i}: messages changed or lost, no problem reported"
            outcomes["whole"] += 1
        # Recovering a readable copy never crashes either.
        with contextlib.suppress(LogError):
            recover(path, tmp_path / f"r{i}.mcap")
    # The variants reach every outcome, so each branch above is exercised.
    assert all(outcomes.values()), outcomes
