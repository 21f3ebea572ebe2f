"""The hil.log package: its exports, and a CLI that stays light to start."""

from __future__ import annotations

import subprocess
import sys

import pytest

import hil.log


def test_every_exported_name_resolves_and_the_list_is_sorted():
    assert hil.log.__all__ == sorted(hil.log.__all__, key=lambda n: (not n.isupper(), n))
    for name in hil.log.__all__:
        assert getattr(hil.log, name) is not None
    with pytest.raises(AttributeError):
        _ = hil.log.nope  # type: ignore[attr-defined]


def test_importing_the_log_commands_does_not_import_mcap_or_rosbags():
    code = (
        "import sys, hil.commands.info, hil.commands.convert, hil.commands.log; "
        "print(any(m.split('.')[0] in ('mcap', 'rosbags', 'numpy') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
