"""`recover` and `hil log recover`: what is saved, what is lost, exit 0/3/1."""

from __future__ import annotations

import pytest

from hil.cli import main
from hil.log import LogExistsError, NotALogError, open_log, recover


def test_recovering_a_whole_log_saves_everything_and_exits_0(corpus, tmp_path, kit, capsys):
    out = tmp_path / "r.mcap"
    report = recover(corpus["good"], out)
    assert (report.saved, report.lost, report.status, report.exit_code) == (
        kit.PER_TOPIC * len(kit.TOPICS),
        0,
        "ok",
        0,
    )
    with open_log(corpus["good"]) as a, open_log(out) as b:
        assert [
            (m.topic, m.log_time_ns, m.publish_time_ns, m.sequence, m.data) for m in a.messages()
        ] == [(m.topic, m.log_time_ns, m.publish_time_ns, m.sequence, m.data) for m in b.messages()]
        assert b.metadata == a.metadata
    assert main(["log", "recover", str(corpus["good"]), str(tmp_path / "r2.mcap")]) == 0
    assert "recovered 48 messages" in capsys.readouterr().out


def test_recovering_a_log_cut_inside_a_chunk_saves_the_whole_chunks_and_exits_3(
    corpus, tmp_path, capsys
):
    out = tmp_path / "r.mcap"
    report = recover(corpus["cut_chunk"], out)
    assert report.status == "lost"
    assert report.exit_code == 3
    assert report.truncated
    assert not report.exact
    assert report.lost >= 1
    with open_log(corpus["cut_chunk"]) as r:
        assert report.saved == r.message_count
    with open_log(out) as r:
        assert not r.truncated
        assert r.message_count == report.saved
    assert main(["log", "recover", str(corpus["cut_chunk"]), str(tmp_path / "r2.mcap")]) == 3
    assert "lost at least 1" in capsys.readouterr().out


def test_a_bad_crc_chunk_loses_what_its_message_indexes_counted(corpus, tmp_path, kit):
    report = recover(corpus["bad_crc"], tmp_path / "r.mcap")
    assert report.exact
    assert report.damaged_chunks == 1
    assert report.saved + report.lost == kit.PER_TOPIC * len(kit.TOPICS)
    assert report.exit_code == 3
    cut = recover(corpus["bad_crc_cut"], tmp_path / "r2.mcap")
    assert (cut.saved, cut.lost, cut.exact) == (report.saved, report.lost, True)


def test_a_cut_summary_loses_nothing(corpus, tmp_path, kit):
    report = recover(corpus["cut_summary"], tmp_path / "r.mcap")
    assert (report.saved, report.lost, report.exit_code) == (kit.PER_TOPIC * len(kit.TOPICS), 0, 0)


@pytest.mark.parametrize("name", ["cut_first", "magic_only"])
def test_recovering_a_log_with_nothing_readable_exits_1(corpus, tmp_path, name):
    report = recover(corpus[name], tmp_path / "r.mcap")
    assert report.saved == 0
    assert report.exit_code == 1
    assert main(["log", "recover", str(corpus[name]), str(tmp_path / "r2.mcap")]) == 1


def test_recover_refuses_an_existing_output_and_a_non_mcap_input(corpus, tmp_path, capsys):
    out = tmp_path / "r.mcap"
    out.write_bytes(b"keep")
    with pytest.raises(LogExistsError):
        recover(corpus["good"], out)
    assert out.read_bytes() == b"keep"
    assert main(["log", "recover", str(corpus["good"]), str(out)]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    assert main(["log", "recover", "--force", str(corpus["good"]), str(out)]) == 0
    with pytest.raises(NotALogError):
        recover(corpus["text"], tmp_path / "x.mcap")


def test_messages_whose_channel_record_was_lost_are_counted_lost_and_schemaless_ones_kept(
    corpus, tmp_path, kit
):
    with open_log(corpus["lost_channel"]) as r:
        kinds = [p.kind for p in r.problems]
        assert "bad-crc" in kinds
        assert any("no channel record" in p.detail for p in r.problems)
        readable = len(list(r.messages()))
    report = recover(corpus["lost_channel"], tmp_path / "r.mcap")
    # Recover also keeps messages whose schema (not channel) was lost, schemaless.
    assert report.saved >= readable
    assert report.saved + report.lost == kit.PER_TOPIC * len(kit.TOPICS)
    assert report.exit_code == 3
