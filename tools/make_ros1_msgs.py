"""Copy ROS 1 Noetic's standard ``.msg`` files, comments and all, into hil/msgs/ros1/.

Usage: python tools/make_ros1_msgs.py [SHARE]

SHARE is where a ROS 1 install keeps its message packages (``<SHARE>/<pkg>/msg``),
``/usr/share`` by default (Debian's ``ros-*-msgs`` packages). hil's ROS 1 bag
writer (`hil.msgs.ros1`) writes these texts into each connection's
``message_definition``, so that ``rosbag check`` finds them equal to the
system's own. tests/ros1/test_ros1_definitions.py checks the copies against the
install when one is present. Run it when a new standard package is wanted (add
it to `PACKAGES`).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEST = ROOT / "hil" / "msgs" / "ros1"
#: The standard packages hil ships: those of hil's own types, the camera, and what
#: the field-log presets read (MAVROS odometry, NavSatFix, Joy...), and what they need.
PACKAGES = ("std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs", "actionlib_msgs")


def main(argv: list[str]) -> int:
    share = Path(argv[0]) if argv else Path("/usr/share")
    for package in PACKAGES:
        src = share / package / "msg"
        if not src.is_dir():
            print(f"error: {src} not found (install the ROS 1 message packages)")
            return 1
        out = DEST / package / "msg"
        out.mkdir(parents=True, exist_ok=True)
        for old in out.glob("*.msg"):
            old.unlink()
        for path in sorted(src.glob("*.msg")):
            # Bytes as they are: genmsg's full text is the file's text, unchanged.
            (out / path.name).write_bytes(path.read_bytes())
        print(f"{package}: {len(list(out.glob('*.msg')))} definitions")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
