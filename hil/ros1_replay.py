"""``hil replay --ros1``: a ROS 1 bag played to the user's ROS controller, its setpoints compared.

The open-loop replay of a field log through the controller that flew it, unchanged:
hil stands where the ``dji_sdk`` wrapper stood (`hil_adapters.ros1_player`, under
Debian's Python), plays the bag's telemetry and frames to the ROS controller on the
simulation clock, frame by frame, and compares each setpoint it answers with the one
the log's controller sent for the same frame (``[telemetry.commands]`` of the topic
map, within its tolerance, as `hil.replay.compare.axes_difference`). The frames
played are those the log's controller answered: a controller that decided at 8 Hz of
wall time on the newest frame is given the frames it decided on, in order, each once
the telemetry stamped up to it is out.

The user starts the controller once the line ``hil replay: --ros1:
ROS_MASTER_URI=... PYTHONPATH=...`` is printed (``use_sim_time`` is set on the master
before it). Nothing the controller sends flies anything: the replay is open loop.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from hil.errors import UsageError
from hil.log.reader import open_log
from hil.log.telemetry import TelemetryTrack
from hil.log.topic_map import load_topic_map
from hil.replay.compare import axes_difference
from hil.replay.result import ReplayError
from hil.replay.sources import first_frame_stamp, read_commands, resolve_streams
from hil.up.errors import UpError
from hil.up.ros1 import (
    check_ros1,
    generate_types,
    master_answers,
    master_uri,
    ros1_env,
    ros1_line,
    ros_python,
)

__all__ = ["PROG", "replay_ros1"]

PROG = "hil replay"
#: Whose setpoints the replay compared (``decided_by`` in the JSON).
DECIDED_BY = "ROS 1 controller (external)"


def _log_setpoints(
    log: Path, topic_map: str
) -> tuple[str, str, float, dict[int, tuple[float, ...]]]:
    """The camera topic, the commands topic, its tolerance and the log's setpoints by frame."""
    tmap = load_topic_map(topic_map)
    section = tmap.telemetry_spec
    commands = section.fields.get("commands") if section is not None else None
    if commands is None or commands.topic is None:
        raise UsageError(
            f"{PROG}: --ros1: the topic map {tmap.source} names no [telemetry.commands] "
            "topic: nothing to compare the controller's setpoints with"
        )
    track = TelemetryTrack(section) if section is not None else None
    with open_log(log) as reader:
        streams = resolve_streams(
            log, tmap, reader, track, only_topics=None, start_s=None, end_s=None
        )
        _, stamp_to_log = first_frame_stamp(reader, streams.camera)
        by_frame = read_commands(reader, streams, commands.topic, stamp_to_log).by_frame
    if not by_frame:
        raise ReplayError(
            f"{log}: no setpoint on {commands.topic} answers a frame on {streams.camera}: "
            "nothing to compare"
        )
    return streams.camera, commands.topic, commands.tolerance, by_frame


def _check_log(log: Path) -> None:
    if not log.exists():
        raise UsageError(f"{PROG}: --ros1: {log}: no such file")
    if log.suffix != ".bag" or not log.is_file():
        raise UsageError(f"{PROG}: --ros1 plays a ROS 1 bag (a .bag file): {log} is not one")


def _play(work: Path, plan: dict[str, Any], start_master: bool) -> dict[str, Any]:
    """Run the player until it is done; its report."""
    env = ros1_env(work)
    types_dir = work / "ros1_py"
    generate_types(types_dir, env, PROG)
    plan_path, report = work / "plan.json", work / "player.json"
    plan_path.write_text(json.dumps(plan), encoding="utf-8")
    args = ["--plan", str(plan_path), "--report", str(report), "--types-dir", str(types_dir)]
    args += ["--exit-with", str(os.getpid()), *(["--start-master"] if start_master else [])]
    err_path = work / "player.stderr"
    with err_path.open("wb") as err:
        proc = subprocess.Popen(
            ros_python("hil_adapters.ros1_player", *args, first=("rosbag",)),
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        )
    try:
        assert proc.stdout is not None
        ready = proc.stdout.readline().strip() == "ready"
        if ready:  # the master is up and use_sim_time set: the controller may start
            print(ros1_line(PROG, types_dir), file=sys.stderr, flush=True)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if proc.returncode != 0 or not report.exists():
        last = (err_path.read_text(errors="replace").strip().splitlines() or ["?"])[-1]
        raise UpError(f"{PROG}: --ros1: the player failed (exit {proc.returncode}): {last}")
    loaded: dict[str, Any] = json.loads(report.read_text(encoding="utf-8"))
    return loaded


def replay_ros1(
    log_path: str | Path,
    topic_map: str,
    *,
    join_timeout_s: float = 60.0,
    answer_timeout_s: float = 10.0,
) -> dict[str, Any]:
    """Play ``log_path`` to the ROS controller that joins the master; the comparison.

    Args:
        log_path: A ROS 1 bag holding the controller's setpoints.
        topic_map: The log's topic map (a preset name or a file), with
            ``[telemetry.commands]``.
        join_timeout_s: How long to wait for the controller (wall time).
        answer_timeout_s: How long to wait for each frame's answer (wall time).

    Returns:
        ``hil replay --ros1 --json``'s body (``hil-replay-ros1``, docs/json.md).

    Raises:
        UsageError: Not a bag, no commands topic, or no ROS 1 here.
        ReplayError: The log holds no setpoint answering a frame.
        UpError: The player failed, or no controller joined in time.
    """
    log = Path(log_path)
    _check_log(log)
    check_ros1(PROG)
    camera, commands_topic, tolerance, recorded = _log_setpoints(log, topic_map)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hil-replay-ros1-") as tmp:
        plan = {
            "bag": str(log.resolve()),
            "camera": camera,
            "frames": sorted(recorded),
            "join_timeout_s": join_timeout_s,
            "answer_timeout_s": answer_timeout_s,
        }
        report = _play(Path(tmp), plan, start_master=not master_answers(master_uri()))
    if not report.get("joined"):
        raise UpError(
            f"{PROG}: --ros1: no ROS controller subscribed {camera.removesuffix('/compressed')}"
            f" and linked a setpoint publisher within {join_timeout_s:g} s"
        )
    answers = {int(ns): tuple(axes) for ns, axes in report["answers"]}
    divergences: list[dict[str, Any]] = []
    unanswered = 0
    for ns, logged in sorted(recorded.items()):
        mine = answers.get(ns)
        if mine is None or len(mine) < 5:
            unanswered += 1
            diff: tuple[str, object, object] | None = ("(no answer)", list(logged), None)
        else:
            diff = axes_difference(mine, logged, tolerance)
        if diff is not None:
            field, old, new = diff
            divergences.append(
                {
                    "stamp_ns": ns,
                    "topic": commands_topic,
                    "field": field,
                    "recorded": old,
                    "replayed": new,
                }
            )
    return {
        "log": str(log),
        "decided_by": DECIDED_BY,
        "compared_frames": len(recorded),
        "divergent_frames": len(divergences),
        "divergent_by_topic": {commands_topic: len(divergences)},
        "unanswered_frames": unanswered,
        "tolerance": tolerance,
        "first_divergence": divergences[0] if divergences else None,
        "divergences": divergences,
        "player": {k: v for k, v in report.items() if k != "answers"},
        "wall_s": round(time.perf_counter() - started, 3),
    }
