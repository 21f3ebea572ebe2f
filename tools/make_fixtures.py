"""Regenerate the committed logs under fixtures/logs/ and their golden digests.

Usage: python tools/make_fixtures.py

Flies fixtures/scenarios/fixture-landing.toml with `hil land --record`, converts the
MCAP to a ROS 1 bag and a ROS 2 bag (sqlite3), replays each, and writes
fixtures/golden.toml: the manifest of (log, expected digest) that the tests and
`hil regress --golden` check. Run it when a release changes the pipeline's outputs
on purpose, and say so in the CHANGELOG.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from hil.cli import main as hil
from hil.defaults import DEFAULT_DETECTOR
from hil.log.conversion import convert
from hil.replay import replay

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "fixtures" / "scenarios" / "fixture-landing.toml"
LOGS = ROOT / "fixtures" / "logs"
MANIFEST = ROOT / "fixtures" / "golden.toml"
#: ROS 1 bags carry no metadata records, so their replay names the speed and the detector.
SPEED_MPS = 1.0


def main() -> int:
    LOGS.mkdir(parents=True, exist_ok=True)
    mcap = LOGS / "landing.mcap"
    bag = LOGS / "landing.bag"
    ros2 = LOGS / "landing_ros2"
    for path in (mcap, bag):
        path.unlink(missing_ok=True)
    shutil.rmtree(ros2, ignore_errors=True)
    # Relative to the repository, as the metadata then names it: a committed log must
    # not carry the path of the machine that made it.
    os.chdir(ROOT)
    code = hil(["land", "--scenario", str(SCENARIO.relative_to(ROOT)), "--record", str(mcap)])
    if code != 0:
        print(f"error: the fixture landing did not land inside the target (exit {code})")
        return 1
    convert(mcap, bag)
    convert(mcap, ros2)
    entries = []
    for path, speed in ((mcap, None), (bag, SPEED_MPS), (ros2, None)):
        # The detector the landing flew (the default): a bag without metadata would
        # otherwise replay with whatever the default is when it is checked.
        detector = DEFAULT_DETECTOR if speed is not None else None
        result = replay(path, speed_mps=speed, detector=detector)
        size = (
            sum(f.stat().st_size for f in path.rglob("*")) if path.is_dir() else path.stat().st_size
        )
        print(
            f"{path.relative_to(ROOT)}: {size / 1e6:.2f} MB, {result.frames} frames, "
            f"{result.digest}"
        )
        if size >= 2_000_000:
            print(f"error: {path} is {size} bytes, over the 2 MB fixture limit")
            return 1
        entry = f'[[log]]\npath = "logs/{path.name}"\ndigest = "{result.digest}"\n'
        if speed is not None:
            entry += f'speed_mps = {speed}\ndetector = "{detector}"\n'
        entries.append(entry)
    header = (
        "# Golden logs: replaying each must give its digest. Made by tools/make_fixtures.py.\n\n"
    )
    MANIFEST.write_text(header + "\n".join(entries))
    print(f"wrote {MANIFEST.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
