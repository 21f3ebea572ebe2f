"""A landing runner of your own, outside hil: zenoh-python, OpenCV and numpy only.

It joins a ``hil up --external jetson-runner`` run from the join file that hil up
writes (docs/external.md), takes the camera's frames, finds the red helipad with an
HSV mask, and flies a P-controller on the box: the gimbal keeps the box centred
vertically, the aircraft flies forward by the gimbal's tilt from straight down and
sideways by the box's horizontal offset, descends once the pad is below, and sets
the land flag once the pad fills the picture. Every message is CDR written here with
``struct``; every sample carries the rmw_zenoh attachment (sequence, stamp, GID).

    hil up --external jetson-runner --scenario linear --join-file join.json &
    python examples/external_runner.py join.json

In secure mode (``hil up --secure DIR``) it shows a certificate of the runner role,
issued by the run's CA (``hil certs DIR --issue team-a --role runner``):

    python examples/external_runner.py join.json --cert DIR/team-a.pem --key DIR/team-a.key
"""

from __future__ import annotations

import argparse
import json
import signal
import struct
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import zenoh

NODE = "jetson_runner"
FLIGHT, GIMBAL = "/dji/flight_control", "/dji/gimbal_rotation"
IMAGE, IMAGE_RAW = "/camera/image/compressed", "/camera/image"
DECISION_HZ = 8.0


# --- CDR (little endian, the 4-byte encapsulation header; alignment counts after it) ---
class Writer:
    """Builds one CDR message."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def put(self, fmt: str, *values: object) -> None:
        """Pack values of one struct format, aligned to its first item."""
        size = struct.calcsize("<" + fmt[0])
        self.buf += bytes(-len(self.buf) % size)  # align to the first item's size
        self.buf += struct.pack("<" + fmt, *values)

    def string(self, text: str) -> None:
        """A CDR string: length with the NUL, bytes, NUL."""
        data = text.encode() + b"\0"
        self.put("I", len(data))
        self.buf += data

    def header(self, stamp_ns: int, frame_id: str = "") -> None:
        """std_msgs/Header: stamp (sec, nanosec), frame_id."""
        self.put("iI", stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        self.string(frame_id)

    def done(self) -> bytes:
        """The message with its encapsulation header (CDR little endian)."""
        return b"\x00\x01\x00\x00" + bytes(self.buf)


class Reader:
    """Reads one CDR message."""

    def __init__(self, data: bytes) -> None:
        self.data, self.pos = memoryview(data)[4:], 0

    def get(self, fmt: str) -> tuple:
        """Unpack values of one struct format, aligned to its first item."""
        size = struct.calcsize("<" + fmt[0])
        self.pos += -self.pos % size
        values = struct.unpack_from("<" + fmt, self.data, self.pos)
        self.pos += struct.calcsize("<" + fmt)
        return values

    def string(self) -> str:
        """A CDR string."""
        (n,) = self.get("I")
        text = bytes(self.data[self.pos : self.pos + n - 1]).decode()
        self.pos += n
        return text

    def blob(self) -> bytes:
        """A uint8[] sequence."""
        (n,) = self.get("I")
        self.pos += n
        return bytes(self.data[self.pos - n : self.pos])


def decode_image(topic: str, data: bytes) -> tuple[int, np.ndarray | None]:
    """The capture stamp (ns) and BGR image of sensor_msgs/CompressedImage or Image."""
    r = Reader(data)
    sec, nsec = r.get("iI")  # header: stamp, frame_id
    r.string()
    stamp = sec * 1_000_000_000 + nsec
    if topic == IMAGE:
        r.string()  # format
        return stamp, cv2.imdecode(np.frombuffer(r.blob(), np.uint8), cv2.IMREAD_COLOR)
    height, width = r.get("II")
    encoding = r.string()
    r.get("B"), r.get("I")  # is_bigendian, step
    pixels = np.frombuffer(r.blob(), np.uint8).reshape(height, width, 3)
    return stamp, pixels if encoding == "bgr8" else cv2.cvtColor(pixels, cv2.COLOR_RGB2BGR)


def flight_cdr(stamp_ns: int, seq: int, right: float, fwd: float, up: float, land: bool) -> bytes:
    """hil_msgs/FlightControl: VELOCITY roll/pitch in BODY axes (DJI: pitch = right)."""
    w = Writer()
    w.header(stamp_ns)
    w.put("Q", seq)
    w.put("dddd", right, fwd, 0.0, up)  # pitch, roll, yaw rate, vertical
    w.put("BBBB", 1, 1, 0, 1)  # VELOCITY, ANGULAR_VELOCITY, VERTICAL_VELOCITY, BODY
    w.put("?B", land, 5 if land else 0)  # land, phase LANDING / TRACKING
    return w.done()


def gimbal_cdr(stamp_ns: int, seq: int, pitch_deg: float) -> bytes:
    """hil_msgs/GimbalRotation: ABSOLUTE_ANGLE."""
    w = Writer()
    w.header(stamp_ns)
    w.put("Q", seq)
    w.put("B", 1)
    w.put("d", pitch_deg)
    return w.done()


# --- detection and control ---
def red_box(bgr: np.ndarray) -> tuple[float, float, float] | None:
    """The largest red blob: its centre (-1..1 across, -1..1 down) and width (0..1)."""
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    mask = cv2.inRange(hsv, (0, 100, 60), (10, 255, 255))
    mask |= cv2.inRange(hsv, (170, 100, 60), (180, 255, 255))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    x, y, w, h = cv2.boundingRect(max(contours, key=cv2.contourArea))
    if w * h < 16:
        return None
    height, width = mask.shape
    return (2 * (x + w / 2) / width - 1, 2 * (y + h / 2) / height - 1, w / width)


class Controller:
    """P on the box: gimbal on its vertical offset, flight on the gimbal's tilt and the rest."""

    def __init__(self) -> None:
        self.gimbal = -60.0
        self.land = False

    def step(self, box: tuple[float, float, float] | None) -> tuple[float, float, float]:
        """One decision: (right, forward, up) in m/s; the gimbal angle is kept here."""
        if box is None:
            return 0.0, 0.0, 0.0  # lost: hover where we are
        ex, ey, size = box
        self.gimbal = float(np.clip(self.gimbal - 6.0 * ey, -90.0, -10.0))
        tilt = 90.0 + self.gimbal  # degrees from straight down
        near = min(1.0, 0.1 / max(size, 1e-3))  # slower as the pad grows
        fwd = 0.08 * tilt - (1.0 * ey * near if tilt < 2.0 else 0.0)
        right = 1.2 * ex * near
        centred = tilt < 8.0 and abs(ex) < 0.3 and abs(ey) < 0.4
        up = -0.6 if centred else 0.0
        self.land = self.land or (centred and size > 0.55)
        return float(np.clip(right, -3, 3)), float(np.clip(fwd, -3, 3)), up


# --- the node ---
class Publisher:
    """A Zenoh publisher that numbers its samples and attaches its GID (rmw_zenoh)."""

    def __init__(self, session: zenoh.Session, key: str, gid_hex: str) -> None:
        self.pub, self.gid, self.seq = session.declare_publisher(key), bytes.fromhex(gid_hex), 0

    def put(self, payload: bytes) -> None:
        """Send one sample with its attachment: sequence, stamp (ns), 0x10, GID."""
        self.seq += 1
        attachment = struct.pack("<qqB", self.seq, time.time_ns(), 16) + self.gid
        self.pub.put(payload, attachment=attachment)


def main() -> int:
    """Join the run, then decide at 8 Hz on the newest frame until the touchdown."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("join", type=Path, help="the join file hil up writes")
    parser.add_argument("--wait", type=float, default=60.0, help="for the join file, s")
    parser.add_argument("--cert", help="secure mode: this runner's certificate (PEM)")
    parser.add_argument("--key", help="secure mode: its private key (PEM)")
    parser.add_argument("--ca", help="secure mode: the CA (default: ca.pem of the run's DIR)")
    args = parser.parse_args()
    deadline = time.monotonic() + args.wait
    while not args.join.exists():
        if time.monotonic() > deadline:
            sys.exit(f"external_runner: no join file {args.join} after {args.wait:g} s")
        time.sleep(0.1)
    join = json.loads(args.join.read_text())
    me, keys = join["nodes"][NODE], join["topic_keys"]

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps(me["listen"]))
    conf.insert_json5("connect/endpoints", json.dumps(me["connect"]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if join.get("secure"):  # mutual TLS: our certificate both ways, theirs checked by the CA
        if not (args.cert and args.key):
            sys.exit("external_runner: the run is secure: give --cert and --key")
        ca = args.ca or str(Path(join["secure"]) / "ca.pem")
        tls = {"root_ca_certificate": ca, "enable_mtls": True}
        for side in ("listen", "connect"):
            tls |= {f"{side}_certificate": args.cert, f"{side}_private_key": args.key}
        conf.insert_json5("transport/link/tls", json.dumps(tls))
    session = zenoh.open(conf)
    zid = str(session.info.zid())
    token = session.liveliness().declare_token(f"@ros2_lv/0/{zid}/0/0/NN/%/%/{NODE}")

    newest: list[tuple[str, int, bytes]] = []  # one slot: the newest frame only
    stop = threading.Event()

    def on_frame(sample: zenoh.Sample) -> None:
        topic = IMAGE if "/compressed/" in str(sample.key_expr) else IMAGE_RAW
        att = sample.attachment  # its first 8 bytes: the camera's sequence number, from 1
        number = struct.unpack_from("<q", att.to_bytes())[0] - 1 if att else 0
        newest[:] = [(topic, number, sample.payload.to_bytes())]

    subs = [session.declare_subscriber(f"0{t}/*/*", on_frame) for t in (IMAGE, IMAGE_RAW)]
    subs.append(session.declare_subscriber("0/hil/touchdown/*/*", lambda s: stop.set()))
    gids = me["publisher_gids"]
    flight = Publisher(session, keys[FLIGHT], gids[FLIGHT])
    gimbal = Publisher(session, keys[GIMBAL], gids[GIMBAL])
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())

    control, frames, seen = Controller(), 0, 0
    last_frame = None  # in secure mode the runner's role is not sent the touchdown:
    stamp = number = 0
    while not stop.wait(1.0 / DECISION_HZ):  # the camera's silence ends the run too
        if last_frame is not None and time.monotonic() - last_frame > 5.0:
            break
        box = None
        if newest:
            last_frame = time.monotonic()
            topic, number, data = newest.pop()
            stamp, image = decode_image(topic, data)
            box = None if image is None else red_box(image)
            frames += 1
            seen += box is not None
        if last_frame is None:
            continue  # no frame yet: nothing to decide on (the bridge hovers)
        right, fwd, up = control.step(box)
        # Stamped as the frame it descends from (docs/wire.md §2): hil budget matches by it.
        flight.put(flight_cdr(stamp, number, right, fwd, up, control.land))
        gimbal.put(gimbal_cdr(stamp, number, control.gimbal))
    print(f"external_runner: {frames} frames, target in {seen}, {flight.seq} commands")
    token.undeclare()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
