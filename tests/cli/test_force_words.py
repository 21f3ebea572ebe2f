"""A command-line user is told the flag, not the keyword argument (issue 33)."""

import pytest

from hil.cli import main
from hil.log.conversion import convert
from hil.log.errors import LogExistsError

REPO_LOG = "fixtures/logs/landing.mcap"


def test_rewriting_an_existing_log_names_only_force_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "again.bag"
    out.write_bytes(b"")
    code = main(["convert", REPO_LOG, str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err == f"error: {out} already exists, expected a new path (--force replaces it)\n"
    assert "overwrite=True" not in err


def test_the_api_error_keeps_the_keyword_argument(tmp_path):
    out = tmp_path / "again.bag"
    out.write_bytes(b"")
    with pytest.raises(LogExistsError, match=r"pass overwrite=True"):
        convert(REPO_LOG, out)
