"""Can ``hil record`` keep up with a 30 FPS 1280x720 raw camera while a core is busy?

A publisher process puts raw ``sensor_msgs/msg/Image`` frames (1280x720 bgr8, 2.7 MB)
at 30 Hz over loopback Zenoh, with rmw_zenoh attachments; ``hil record`` records
them as a real process; a third process spins on one of the machine's cores. After
``--duration`` seconds the publisher stops, and the recorder is stopped with
SIGINT once its drain is over. The figures: frames published, frames in the file,
what the recorder itself reports lost (sequence gaps), and the difference, which
must be 0: every drop is either absent (kept up) or counted. ``--congestion`` is the
publisher's (default ``drop``, the live camera's, `hil.node_specs.congestion`;
``block`` is what it was before, and lockstep's): with ``block`` a recorder that
falls behind holds the publisher back, which the ``rate`` line shows.

Run: ``python tools/bench_record.py [--duration 10] [--no-load] [--congestion block]``.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

PUBLISHER = """
import sys, time
import numpy as np
from hil import topics
from hil.bus import ZenohConfig, ZenohTransport
from hil.bus.attachment import Attachment
from hil.msgs import encode, header, new

port, seconds, congestion = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
typename = topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW]
pixels = np.random.default_rng(1).integers(0, 255, 1280 * 720 * 3, dtype=np.uint8)
with ZenohTransport(ZenohConfig.loopback(port), node="bench_camera") as bus:
    pub = bus.publisher(topics.CAMERA_IMAGE_RAW, typename, congestion=congestion)
    pub.wait_matched(30.0)
    time.sleep(0.5)  # the recorder's subscription is declared: give it its first frame
    t0 = time.monotonic()
    n = 0
    while n < seconds * 30:
        msg = new(typename, header=header(n * 33_333_333, "camera"), height=720, width=1280,
                  encoding="bgr8", step=1280 * 3, data=pixels)
        pub.put(encode(msg, typename), Attachment(n + 1, time.time_ns(), pub.gid))
        n += 1
        time.sleep(max(0.0, t0 + n / 30 - time.monotonic()))
    print(n, time.monotonic() - t0, flush=True)
    sys.stdin.readline()  # the session stays open until the recorder has drained
"""


def main() -> int:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, metavar="S")
    parser.add_argument("--no-load", action="store_true", help="no busy core beside it")
    parser.add_argument("--congestion", choices=("drop", "block"), default="drop")
    args = parser.parse_args()
    from hil import topics
    from hil.bus import free_loopback_port
    from hil.log.reader import open_log

    port = free_loopback_port()
    load = None
    if not args.no_load:
        load = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    with tempfile.TemporaryDirectory(prefix="bench-record-") as tmp:
        out = Path(tmp) / "rec.mcap"
        recorder = subprocess.Popen(
            [
                *(sys.executable, "-P", "-m", "hil.cli", "record", "-o", str(out), "--json"),
                *("--connect", f"tcp/127.0.0.1:{port}", "--topics", topics.CAMERA_IMAGE_RAW),
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        time.sleep(1.0)  # the recorder's session opens (the publisher waits to be matched)
        pub = subprocess.Popen(
            [sys.executable, "-P", "-c", PUBLISHER, str(port), str(args.duration), args.congestion],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert pub.stdout is not None
            count, took = pub.stdout.readline().split()
            published, elapsed = int(count), float(took)
            done = time.monotonic()
            # The recorder has drained once its file stops growing for 2 s.
            size, still = -1, done
            while time.monotonic() - still < 2.0 and time.monotonic() - done < 120:
                now_size = out.stat().st_size if out.exists() else 0
                if now_size != size:
                    size, still = now_size, time.monotonic()
                time.sleep(0.1)
            lag_s = still - done
        finally:
            recorder.send_signal(signal.SIGINT)
            report_text, _ = recorder.communicate(timeout=60)
            if pub.stdin is not None:
                pub.stdin.close()
            pub.wait(30)
            if load is not None:
                load.kill()
        report = json.loads(report_text)
        with open_log(out) as log:
            in_file = sum(1 for _ in log.messages())
            problems = len(log.problems)
    # The raw image topic is numbered by frame: its gaps are frames_not_received.
    lost = int(report.get("lost", 0)) + int(report.get("frames_not_received", 0))
    unseen = published - in_file - lost
    print(
        f"bench_record: {args.duration:g} s of 1280x720 bgr8 at 30 FPS over loopback Zenoh, "
        f"{'no load' if args.no_load else 'one core kept busy by another process'}, "
        f"congestion {args.congestion}"
    )
    print(f"  published  {published} frames ({published * 1280 * 720 * 3 / 1e6:.0f} MB)")
    rate = published / elapsed
    print(
        f"  rate       {rate:.1f} FPS published (30 asked: {'held back' if rate < 27 else 'kept'})"
    )
    print(f"  recorded   {in_file} frames in the file, {problems} problems reading it")
    print(f"  counted    {lost} lost by the recorder's sequence-gap count")
    print(f"  lag        the file grew for {lag_s:.1f} s after the last frame was published")
    verdict = "ok" if unseen == 0 else "MISSED"
    print(f"  unseen     {unseen} dropped without being counted (target 0: {verdict})")
    kept = "kept up" if in_file == published else f"dropped {published - in_file}"
    print(f"  verdict    {kept}")
    print(reference_figure())
    return 0 if unseen == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
