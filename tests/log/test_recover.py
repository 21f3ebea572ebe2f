"""`recover` and `hil log recover`: what is saved, what is lost, exit 0/3/1."""

from __future__ import annotations

import pytest

from hil.cli import main
from hil.log import LogExistsError, NotALogError, open_log, recover
from hil.log.mcap_scan import scan_mcap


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


# --- cut files: what a killed recorder leaves -----------------------------------------


def test_a_file_cut_between_records_before_its_data_end_is_exit_3_not_lost_0(
    corpus, tmp_path, kit, capsys
):
    raw = corpus["good"].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: kit.chunk_offsets(corpus["good"])[3]])  # three whole chunks
    report = recover(cut, tmp_path / "r.mcap")
    assert report.truncated
    assert not report.data_complete
    assert report.open_chunk_lost
    assert (report.cut_offset, report.lost_bytes, report.cut_record) == (cut.stat().st_size, 0, "")
    assert report.exit_code == 3
    assert not report.exact
    with open_log(tmp_path / "r.mcap") as r:
        kept = list(r.messages())
    assert report.saved == len(kept) > 0
    last = max(kept, key=lambda m: m.log_time_ns)
    assert report.last is not None
    assert (report.last.topic, report.last.log_time_ns) == (last.topic, last.log_time_ns)
    assert main(["log", "recover", str(cut), str(tmp_path / "r2.mcap")]) == 3
    out = capsys.readouterr().out
    # Nothing records the open chunk: it counts as one like the whole ones before it.
    assert report.open_chunk_messages == 1  # the corpus has one message per chunk
    assert report.lost == report.open_chunk_messages
    assert f"lost about {report.lost}" in out
    assert "lost 0" not in out
    assert "open chunk" in out
    secs, ns = divmod(last.log_time_ns, 10**9)
    assert f"last message kept: log_time {secs}.{ns:09d} s" in out


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_a_cut_chunk_counts_the_whole_messages_of_its_readable_part(tmp_path, kit, compression):
    path = tmp_path / "one.mcap"
    total = kit.write_good(path, chunk_size=1 << 20, compression=compression)
    with path.open("rb") as f:
        *whole, unit = scan_mcap(path, f).units  # the log-time bound made two chunks
    offset, end = unit.offset, unit.offset + 9 + unit.length
    raw = path.read_bytes()
    losses = []
    for fraction in (0.3, 0.6, 0.95):
        cut = tmp_path / f"cut{fraction}.mcap"
        cut.write_bytes(raw[: offset + int((end - offset) * fraction)])
        report = recover(cut, tmp_path / f"r{fraction}.mcap")
        assert report.saved == sum(u.count for u in whole)
        assert report.exit_code == 3
        assert report.cut_record == "chunk"
        assert report.lost_bytes > 0
        assert not report.exact
        losses.append(report.lost)
    assert 1 <= losses[0] <= losses[1] <= losses[2] <= unit.count < total
    if compression == "none":
        assert losses[0] < losses[2]


def test_a_cut_inside_the_summary_loses_nothing_and_says_so(corpus, tmp_path, capsys):
    report = recover(corpus["cut_summary"], tmp_path / "r.mcap")
    assert report.truncated
    assert report.data_complete
    assert not report.open_chunk_lost
    assert report.exit_code == 0
    assert main(["log", "recover", str(corpus["cut_summary"]), str(tmp_path / "r2.mcap")]) == 0
    assert "none to the cut" in capsys.readouterr().out


# --- salvage: damaged magic, header, records --------------------------------------------


def test_a_damaged_magic_and_header_are_scanned_past_for_the_chunks(corpus, tmp_path, kit):
    raw = bytearray(corpus["good"].read_bytes())
    first = kit.chunk_offsets(corpus["good"])[0]
    raw[:first] = bytes(first)  # magic, header and metadata zeroed
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(raw))
    with pytest.raises(NotALogError):
        open_log(broken)  # readers still refuse it; recover salvages
    report = recover(broken, tmp_path / "r.mcap")
    # The summary survived, so its statistics say nothing was lost.
    assert (report.saved, report.lost, report.exact) == (kit.PER_TOPIC * len(kit.TOPICS), 0, True)
    assert report.skipped_bytes == first - 8
    with open_log(corpus["good"]) as a, open_log(tmp_path / "r.mcap") as b:
        assert [(m.topic, m.log_time_ns, m.data) for m in a.messages()] == [
            (m.topic, m.log_time_ns, m.data) for m in b.messages()
        ]


def test_a_damaged_record_head_mid_file_skips_to_the_next_chunk(corpus, tmp_path, kit):
    raw = bytearray(corpus["good"].read_bytes())
    chunks = kit.chunk_offsets(corpus["good"])
    raw[chunks[1] : chunks[1] + 9] = b"\xee" * 9  # an opcode 0xee with a huge length
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(raw))
    report = recover(broken, tmp_path / "r.mcap")
    with broken.open("rb") as f:
        units = scan_mcap(broken, f).units  # a reader stops at the damage
    assert report.saved > sum(u.count for u in units)  # salvage read on past it
    assert report.skipped_bytes > 0
    assert report.exact  # the statistics say what the skipped chunk held
    assert report.saved + report.lost == kit.PER_TOPIC * len(kit.TOPICS)
    assert report.lost > 0
    assert report.exit_code == 3


def test_junk_with_a_chunk_inside_is_salvaged_and_junk_alone_is_not_a_log(corpus, tmp_path, kit):
    raw = corpus["good"].read_bytes()
    first, second = kit.chunk_offsets(corpus["good"])[:2]
    junk = bytes(range(256)) * 20
    path = tmp_path / "junk.mcap"
    path.write_bytes(junk + raw[first:second] + junk)
    report = recover(path, tmp_path / "r.mcap")
    assert report.saved > 0
    assert report.exit_code == 3
    (tmp_path / "only.mcap").write_bytes(junk * 10)
    with pytest.raises(NotALogError):
        recover(tmp_path / "only.mcap", tmp_path / "r2.mcap")
