"""Replay speed on a 30 FPS 1280x720 log, against bare JPEG decoding, and recording.

Usage: python tools/bench_replay.py [--scenario fixtures/scenarios/fixture-landing.toml]

Records the scenario's landing with every 30 FPS camera frame (`hil land --record
--all-frames`), checks that no frame was dropped, then replays the log (lockstep)
and decodes every JPEG frame of it alone, and prints: replay frames per second of
log, real-time factor, the decode-only frames per second measured in the same run,
and their ratio. Targets (issue 3): replay >= 20x real time and >= 80% of the
decode-only rate; recording keeps up with 30 FPS with zero dropped frames.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil import topics
from hil.core.camera import profile_by_name
from hil.land import run_landing
from hil.log.reader import open_log
from hil.log.writer import McapWriter
from hil.msgs.cdr import decode
from hil.record import LandingRecorder, recording_metadata
from hil.replay import replay
from hil.sim.codec import decode_frame
from hil.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenario", default=str(ROOT / "fixtures" / "scenarios" / "fixture-landing.toml")
    )
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    if scenario.render.jpeg_quality == 0:
        print("error: the scenario must send JPEG frames ([render] jpeg_quality > 0)")
        return 2

    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "run.mcap"
        written = 0
        write_s = 0.0
        meta = recording_metadata(
            scenario.name,
            args.scenario,
            scenario.seed,
            "baseline",
            "linear",
            scenario.uav.speed_mps,
            scenario.camera_profile,
        )
        with McapWriter(log, metadata=meta) as writer:
            recorder = LandingRecorder(
                writer, profile_by_name(scenario.camera_profile), all_frames=True
            )

            def on_camera(frame: object, state: object) -> None:
                nonlocal written, write_s
                t0 = time.perf_counter()
                recorder.record_camera(frame, state)  # type: ignore[arg-type]
                write_s += time.perf_counter() - t0
                written += 1

            t0 = time.perf_counter()
            result = run_landing(scenario, on_frame=recorder.record, on_camera=on_camera)
            record_wall = time.perf_counter() - t0
        expected = int(result.time_s * 30)
        with open_log(log) as reader:
            recorded = reader.message_counts[topics.CAMERA_IMAGE]
            jpegs = [
                decode(m.data, m.typename) for m in reader.messages(topics=[topics.CAMERA_IMAGE])
            ]
        size = log.stat().st_size
        print(
            f"record: {result.time_s:.1f} s simulated, {recorded} camera frames in the log of "
            f"{written} captured (about {expected} expected at 30 FPS), dropped "
            f"{written - recorded}; {size / 1e6:.1f} MB"
        )
        print(
            f"  writing {written} frames took {write_s:.2f} s = {written / write_s:.0f} frames/s "
            f"(the 30 FPS camera needs 30); whole run incl. rendering {record_wall:.2f} s"
        )

        walls = []
        for _ in range(args.repeat):
            r = replay(log)
            walls.append(r.wall_s)
            assert r.digest == result.digest, "replay digest differs from the recorded run"
        wall = statistics.median(walls)
        replay_fps = r.frames / wall
        print(
            f"replay: {r.frames} log frames ({r.frames_processed} processed) in {wall:.3f} s "
            f"median of {args.repeat} = {replay_fps:.0f} frames/s = "
            f"{result.time_s / wall:.1f}x real time (target >= 20x); digest matches the run"
        )

        payloads = [(m.format, bytes(m.data)) for m in jpegs]
        decode_walls = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            for fmt, data in payloads:
                decode_frame(fmt, data)
            decode_walls.append(time.perf_counter() - t0)
        decode_fps = len(payloads) / statistics.median(decode_walls)
        print(
            f"decode only: {len(payloads)} JPEG frames, {decode_fps:.0f} frames/s; replay is "
            f"{100 * replay_fps / decode_fps:.0f}% of it (target >= 80%)"
        )
    print(reference_figure())
    return 0


if __name__ == "__main__":
    sys.exit(main())
