"""hil's ROS 1 definitions are Noetic's: the shipped copies, and the full texts built from them.

`hil.msgs.ros1.full_text` must give, for every standard type hil ships, exactly the
``_full_text`` of Debian's generated class (what ``rosbag check`` compares), and the
shipped ``.msg`` files must equal the install's.
"""

from __future__ import annotations

import json
from importlib.resources import files
from pathlib import Path

from hil.msgs.ros1 import dependencies, full_text, shipped_text
from tests.ros1.support import require_ros1, run_ros_python

SHARE = Path("/usr/share")
SHIPPED = files("hil.msgs").joinpath("ros1")


def _shipped() -> list[str]:
    return sorted(
        f"{pkg.name}/{path.name.removesuffix('.msg')}"
        for pkg in SHIPPED.iterdir()
        if pkg.joinpath("msg").is_dir()
        for path in pkg.joinpath("msg").iterdir()
        if path.name.endswith(".msg")
    )


def _never(name: str) -> str:
    raise AssertionError(f"{name} is not shipped")


def test_the_shipped_packages_hold_the_types_hil_writes():
    names = _shipped()
    for typename in ("sensor_msgs/CameraInfo", "sensor_msgs/CompressedImage", "std_msgs/Header"):
        assert typename in names
    assert len(names) > 90
    # hil's own types are read from their one definition, ROS 2 builtins made ROS 1's.
    stamp = shipped_text("foxglove_msgs/CircleAnnotation") or ""
    assert "\ntime timestamp" in stamp
    assert "builtin_interfaces" not in stamp


def test_dependencies_follow_the_fields_and_skip_builtins_and_constants():
    text = "# c\nHeader header\nuint8 A=1\nPoint[] p  # x\ngeometry_msgs/Vector3 v\ntime t\n"
    assert dependencies(text, "geometry_msgs") == [
        "std_msgs/Header",
        "geometry_msgs/Point",
        "geometry_msgs/Vector3",
    ]


def test_the_shipped_files_equal_the_installed_ones():
    require_ros1()
    for typename in _shipped():
        pkg, name = typename.split("/")
        installed = SHARE / pkg / "msg" / f"{name}.msg"
        assert installed.is_file(), installed
        assert shipped_text(typename) == installed.read_text(encoding="utf-8"), typename


_FULL_TEXTS = """
import importlib, json, sys
out = {}
for name in sys.argv[1:]:
    pkg, base = name.split('/')
    out[name] = getattr(importlib.import_module(pkg + '.msg'), base)._full_text
print(json.dumps(out))
"""


def test_full_text_is_the_installed_classes_full_text():
    require_ros1()
    names = _shipped()
    done = run_ros_python(_FULL_TEXTS, *names)
    assert done.returncode == 0, done.stderr
    installed = json.loads(done.stdout)
    for name in names:
        assert full_text(name, _never) == installed[name], name
