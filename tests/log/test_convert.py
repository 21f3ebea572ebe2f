"""`convert` and `hil convert`: every message, stamp and type; refusing to overwrite."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.cli import main
from hil.log import LogExistsError, convert, open_log
from hil.log.formats import output_format


def test_the_output_format_follows_the_output_path():
    assert output_format("x.mcap") == "mcap"
    assert output_format("x.bag") == "rosbag1"
    assert output_format("x") == "rosbag2-sqlite3"
    assert output_format("x", "mcap") == "rosbag2-mcap"


@pytest.mark.parametrize("out_name", ["b.bag", "b_sqlite", "b.mcap"])
def test_converting_keeps_every_message_stamp_and_type(corpus, tmp_path, out_name):
    out = tmp_path / out_name
    counts: list[int] = []
    report = convert(corpus["good"], out, on_progress=counts.append)
    # The progress callback counts every message, in steps, and ends at the total.
    assert counts == sorted(counts)
    assert counts[-1] == report.messages
    with open_log(corpus["good"]) as a, open_log(out) as b:
        assert report.messages == a.message_count
        assert b.topics == a.topics
        assert [(m.topic, m.typename, m.log_time_ns, m.data) for m in b.messages()] == [
            (m.topic, m.typename, m.log_time_ns, m.data) for m in a.messages()
        ]


def test_mcap_to_mcap_keeps_publish_times_and_sequences(corpus, tmp_path):
    out = tmp_path / "b.mcap"
    convert(corpus["good"], out)
    with open_log(corpus["good"]) as a, open_log(out) as b:
        assert [(m.publish_time_ns, m.sequence) for m in b.messages()] == [
            (m.publish_time_ns, m.sequence) for m in a.messages()
        ]


def test_converting_a_damaged_log_copies_what_reads_and_reports_the_rest(corpus, tmp_path):
    report = convert(corpus["schemas"], tmp_path / "s.mcap")
    assert report.messages == 6
    assert report.skipped == 6
    assert len(report.problems) == 2


def test_convert_refuses_to_overwrite_without_force(corpus, tmp_path, capsys):
    out = tmp_path / "b.bag"
    out.write_bytes(b"keep")
    with pytest.raises(LogExistsError):
        convert(corpus["good"], out)
    assert out.read_bytes() == b"keep"
    code = main(["convert", str(corpus["good"]), str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ")
    assert len(err.strip().splitlines()) == 1
    assert "--force" in err
    assert main(["convert", "--force", str(corpus["good"]), str(out)]) == 0
    assert "converted 48 messages on 4 topics from mcap to rosbag1" in capsys.readouterr().out
    with open_log(out) as r:
        assert r.message_count == 48


def test_convert_with_force_replaces_a_bag_folder_but_never_another_folder(corpus, tmp_path):
    bag = tmp_path / "bag"
    convert(corpus["good"], bag)
    convert(corpus["good"], bag, overwrite=True, storage="mcap")
    with open_log(bag) as r:
        assert r.format == "rosbag2-mcap"
    other = tmp_path / "other"
    other.mkdir()
    (other / "precious.txt").write_text("keep")
    with pytest.raises(LogExistsError):
        convert(corpus["good"], other, overwrite=True)
    assert (other / "precious.txt").read_text() == "keep"


def test_convert_refuses_to_write_over_its_input(corpus, tmp_path):
    src = tmp_path / "a.mcap"
    src.write_bytes(corpus["good"].read_bytes())
    with pytest.raises(LogExistsError):
        convert(src, src, overwrite=True)


def test_the_cli_converts_to_a_ros2_bag_with_mcap_storage(corpus, tmp_path, capsys):
    out = tmp_path / "bag"
    assert main(["convert", "--storage", "mcap", str(corpus["good"]), str(out)]) == 0
    assert "rosbag2-mcap" in capsys.readouterr().out
    assert main(["convert", "--storage", "zip", str(corpus["good"]), str(out)]) == 2


@pytest.mark.parametrize(
    ("out_name", "value", "fragment"),
    [("b.bag", "zip", "invalid choice: 'zip'"), ("b.mcap", "lz4", "only a ROS 1 .bag")],
)
def test_a_bad_compression_is_one_line_and_exit_2_before_any_work(
    tmp_path, capsys, out_name, value, fragment
):
    src = Path(__file__).resolve().parents[2] / "fixtures" / "logs" / "landing.mcap"
    code = main(["convert", str(src), str(tmp_path / out_name), "--compression", value])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: ")
    assert fragment in err
    assert not (tmp_path / out_name).exists()
