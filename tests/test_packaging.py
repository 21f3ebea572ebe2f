"""The package list in pyproject.toml stays complete, and adapters install as hil_adapters."""

import tomllib
from pathlib import Path

from setuptools import find_packages

ROOT = Path(__file__).resolve().parent.parent


def test_every_hil_subpackage_and_the_adapters_are_listed_in_pyproject():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    assert set(find_packages(str(ROOT), include=["hil", "hil.*"])) <= listed
    assert "hil_adapters" in listed
    assert config["package-dir"]["hil_adapters"] == "adapters"
    assert "adapters" not in listed  # never shadow the PyPI package of that name


def test_the_adapters_import_as_hil_adapters():
    import hil_adapters.dji_bridge

    assert Path(hil_adapters.dji_bridge.__file__).resolve().parent == ROOT / "adapters"
