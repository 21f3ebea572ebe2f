"""`hil.log.formats`: one row per format, and every choice of format reads the table."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

from hil.cli import main
from hil.log import convert, open_log
from hil.log.formats import FORMATS, LOG_FORMATS, STORAGES, LogFormat, detect_format, output_format
from hil.log.topic_presets import OWN_PRESET, PRESETS, field_presets


def _output(tmp_path: Path, fmt: LogFormat) -> Path:
    """A path `output_format` gives to ``fmt``: its suffix, or a bare folder name."""
    return tmp_path / (f"out{fmt.suffixes[0]}" if fmt.suffixes else "out")


@pytest.mark.parametrize("fmt", LOG_FORMATS, ids=FORMATS)
def test_each_row_writes_a_log_its_sniff_knows_and_its_reader_reads(corpus, tmp_path, fmt):
    out = _output(tmp_path, fmt)
    assert output_format(out, fmt.storage or STORAGES[0]) == fmt.name
    report = convert(corpus["good"], out, storage=fmt.storage or STORAGES[0])
    assert out.is_dir() == fmt.folder
    assert detect_format(out) == fmt.name
    with open_log(out) as reader:
        assert isinstance(reader, fmt.reader())
        assert reader.format == fmt.name
        assert reader.message_count == report.messages > 0


def test_the_table_names_each_format_magic_and_storage_once():
    assert len(set(FORMATS)) == len(FORMATS)
    magics = [f.magic for f in LOG_FORMATS if f.magic]
    assert len(set(magics)) == len(magics)
    assert all(bool(f.magic) != f.folder for f in LOG_FORMATS)
    assert len(set(STORAGES)) == len(STORAGES) >= 2


def test_hil_convert_offers_the_storages_of_the_table(corpus, tmp_path, capsys):
    out = str(tmp_path / "b")
    assert main(["convert", str(corpus["good"]), out, "--storage", "nope"]) == 2
    err = capsys.readouterr().err
    assert all(repr(storage) in err for storage in STORAGES)


def test_the_presets_are_the_toml_files_of_their_folder_own_last():
    folder = Path(str(resources.files("hil.log") / "presets"))
    stems = {p.stem for p in folder.glob("*.toml")}
    assert set(PRESETS) == stems
    assert PRESETS[-1] == OWN_PRESET
    assert field_presets() == tuple(sorted(stems - {OWN_PRESET}))
    assert {"dji-osdk", "mavros"} <= set(field_presets())
