"""ros/hil_msgs is what tools/make_hil_msgs.py writes from hil's definitions, file for file.

The real ROS 1 build of the package (catkin) and the MD5 sums it gives are checked in
tests/ros1/test_hil_msgs.py.
"""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from hil.msgs import HIL_TYPES

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "ros" / "hil_msgs"
DEFINITIONS = ROOT / "hil" / "msgs" / "definitions" / "hil_msgs" / "msg"


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_the_committed_package_is_what_the_generator_writes(tmp_path):
    out = tmp_path / "hil_msgs"
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "make_hil_msgs.py"), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert _files(out) == _files(PACKAGE), "run python tools/make_hil_msgs.py and commit"


def test_every_hil_type_has_its_definition_byte_for_byte():
    names = {t.rsplit("/", 1)[1] + ".msg" for t in HIL_TYPES}
    assert {p.name for p in (PACKAGE / "msg").glob("*.msg")} == names
    for name in names:
        assert (PACKAGE / "msg" / name).read_bytes() == (DEFINITIONS / name).read_bytes()


def test_package_xml_names_what_catkin_and_colcon_need():
    root = ET.parse(PACKAGE / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "hil_msgs"
    by_tag = {(e.tag, e.text, e.get("condition")) for e in root}
    assert ("buildtool_depend", "catkin", "$ROS_VERSION == 1") in by_tag
    assert ("buildtool_depend", "rosidl_default_generators", "$ROS_VERSION == 2") in by_tag
    assert ("member_of_group", "rosidl_interface_packages", "$ROS_VERSION == 2") in by_tag
    assert {t for tag, t, _ in by_tag if tag == "depend"} == {"geometry_msgs", "std_msgs"}
