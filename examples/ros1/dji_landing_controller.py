"""A ROS 1 landing controller written against the DJI Onboard SDK ROS wrapper (dji_sdk).

It knows nothing of hil: it talks to ``/dji_sdk`` as it would on the aircraft. It
asks for control authority (``sdk_control_authority``), sets the local position
reference, takes ``/dji_sdk/main_camera_images`` (raw rgb8), finds the red helipad
with an HSV mask, and flies a P-controller on the box with
``flight_control_setpoint_generic`` (Joy: body FLU velocity, yaw rate, the control
flag) and ``gimbal_angle_cmd``, down to the touch, and exits when ``flight_status``
reads on ground. It never calls ``drone_task_control`` LAND: DJI's auto-landing
descends on the spot, and a moving pad drives on from under it.

Needs only rospy (any ROS 1 Noetic install: no numpy, no OpenCV) and the ``dji_sdk``
Python classes, which ``hil up --ros1`` generates and names on its stderr with the
master it uses; start it as that line says:

    hil up --ros1 --external jetson-runner --scenario linear
    # hil up: --ros1: ROS_MASTER_URI=http://127.0.0.1:11311 PYTHONPATH=/.../ros1_py
    ROS_MASTER_URI=... PYTHONPATH=... python3 examples/ros1/dji_landing_controller.py

Under ``use_sim_time`` (``rosparam set /use_sim_time true`` before it starts, as for
``hil up --ros1 --lockstep``) it decides on each frame it gets, once it holds the
telemetry stamped at or after the frame's capture (``gimbal_angle``, and the height
from the stamped ``gps_position``, as message_filters pairs by header stamp:
``height_above_takeoff`` has no header), and answers it with one Joy and one gimbal
command, both stamped with the frame's capture stamp. Its inputs at a frame are then
fixed by stamps, not by which socket spoke first, and a lockstep run repeats.
Without it, it decides at 8 Hz of wall time on the newest frame.
"""

import math
import os
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import rospy
from dji_sdk.msg import Gimbal
from dji_sdk.srv import SDKControlAuthority, SetLocalPosRef
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import Image, Joy, NavSatFix
from std_msgs.msg import Float32, UInt8

# DJI control flag: horizontal velocity, vertical velocity, yaw rate, body frame, stable.
FLAG = 0x40 | 0x00 | 0x08 | 0x02 | 0x01
DECISION_HZ = 8.0
SILENCE_S = 10.0  # dji_sdk gone: give up rather than hover for ever
ON_GROUND = 1
GAIN_HEIGHT_M = 6.0  # below it, the gain on the pad's angle falls with the height
KI = 0.5  # /s: the integral's rate, on the P's output
SEARCH_DPS = 30.0  # the pad lost: the gimbal turns after it
LOST_COAST_S = 0.5  # a frame or two without the pad: keep the last command
#: The camera's vertical half field of view and horizontal (DJI Mavic Air live
#: view, 1280x720: 44.8 and 72.5 deg).
TAN_HALF_VFOV = math.tan(math.radians(44.8 / 2))
TAN_HALF_HFOV = math.tan(math.radians(72.5 / 2))
TRACE = bool(os.environ.get("DJI_LANDING_TRACE"))  # per decision, to stderr


def clip(value: float, low: float, high: float) -> float:
    """``value`` within ``[low, high]``."""
    return max(low, min(high, value))


def red_box(img: Image, step: int = 4) -> tuple[float, float, float] | None:
    """The red pixels' box: its centre (-1..1 across, -1..1 down) and width (0..1).

    Every ``step``-th pixel of every ``step``-th row of the rgb8 picture, in plain
    Python (bytes slices do the striding).
    """
    data, width, height = bytes(img.data), img.width, img.height
    xs: list[int] = []
    ys: list[int] = []
    for y in range(0, height, step):
        row = data[y * img.step : y * img.step + width * 3]
        reds, greens, blues = row[0 :: 3 * step], row[1 :: 3 * step], row[2 :: 3 * step]
        for i, (r, g, b) in enumerate(zip(reds, greens, blues, strict=False)):
            if r > 100 and r > 2 * g and r > 2 * b:
                xs.append(i * step)
                ys.append(y)
    if len(xs) < 4:
        return None
    x0, x1, y0, y1 = min(xs), max(xs) + step, min(ys), max(ys) + step
    return (x0 + x1) / width - 1, (y0 + y1) / height - 1, (x1 - x0) / width


class Controller:
    """PI on the pad's bearing: the gimbal points at it, flight closes on it.

    Each frame's bearing is the gimbal's *measured* pitch at that frame's capture stamp
    plus the box's angle in the picture, so a late or skipped frame moves the gimbal to
    where the pad was, not by a step per decision (which winds up when frames come late
    and loses the pad off the picture's edge). Over the pad, an integral on its
    forward offset, per second of frame time, learns the pad's own speed (a moving platform):
    without it a P controller trails the pad by speed / gain.
    """

    def __init__(self) -> None:
        self.gimbal = -60.0  # commanded pitch, deg
        self.follow = 0.0  # m/s: the pad's forward speed, as learned
        self.final = False  # the pad has filled the picture: down to the touch
        self.last: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.lost_s = 0.0  # frame time since the pad was last seen
        self.bearing: float | None = None  # the pad's, deg below the horizon (< 0)
        self.leaving = -1.0  # which way the pad was last going out of the picture

    def step(
        self,
        box: tuple[float, float, float] | None,
        pitch_deg: float,
        height_m: float,
        dt_s: float,
        age_s: float = 0.0,
    ) -> tuple[float, float, float]:
        """One decision on a new frame: (right, forward, up) in m/s; the gimbal kept here.

        Args:
            box: The pad's box in the frame, or None when it is not in it.
            pitch_deg: The gimbal's pitch when the frame was captured (deg, down < 0).
            height_m: Height above take-off (the pad's ground), m.
            dt_s: Simulation seconds since the previous frame decided on.
            age_s: The frame's age (simulation seconds) when decided on.
        """
        dt_s = clip(dt_s, 0.0, 0.5)
        if box is None:  # lost: coast a moment (one missed frame), then hover and look
            self.lost_s += dt_s
            if self.final:  # the last half metre: keep the pad's pace down to the touch
                return (0.0, self.follow, -0.6)
            # Turn the camera the way the pad went out of the picture.
            self.gimbal = clip(self.gimbal + self.leaving * SEARCH_DPS * dt_s, -90.0, -10.0)
            if self.lost_s < LOST_COAST_S:
                return self.last
            return (0.0, 0.0, 0.0)
        self.lost_s = 0.0
        ex, ey, size = box
        bearing = pitch_deg - math.degrees(math.atan(ey * TAN_HALF_VFOV))
        # The frame is old by age_s when decided on, and the gimbal needs time to get
        # there: lead by the bearing's own rate, or a fast pass leaves the picture.
        rate = 0.0 if self.bearing is None or dt_s <= 0 else (bearing - self.bearing) / dt_s
        self.bearing = bearing
        lead = clip(rate * (age_s + 1.0 / DECISION_HZ), -15.0, 15.0)
        self.gimbal = clip(bearing + lead, -90.0, -10.0)
        self.leaving = -1.0 if ey > 0 else 1.0  # down the picture: the gimbal down
        ahead = 90.0 + bearing  # deg from straight down, + ahead, - behind
        # A degree is h * 17 mm on the ground: the gain on angles falls with the height,
        # or near the ground (with the aircraft's lag and a loaded link's) it oscillates.
        gain = 0.08 * clip(height_m / GAIN_HEIGHT_M, 0.25, 1.0)
        near = min(1.0, 0.1 / max(size, 1e-3))  # slower sideways as the pad grows
        centred = abs(ahead) < 8.0 and abs(ex) < 0.3
        if abs(ahead) < 15.0:  # above the pad: the integral learns its speed
            self.follow = clip(self.follow + KI * gain * ahead * dt_s, -1.0, 1.0)
        # Filling the picture: the box is clipped at its edges, its centre no bearing.
        self.final = self.final or (size > 0.8 and abs(ahead) < 20.0)
        up = -0.6 if centred or self.final else 0.0
        fwd, right = self.follow + gain * ahead, 1.2 * ex * near
        self.last = (clip(right, -3, 3), clip(fwd, -3, 3), up)
        return self.last


class StampedLog:
    """A stamped topic's values by header stamp, the last 100 (2 s at 50 Hz).

    Args:
        value: The value kept of each message (``gimbal_angle``: x, the pitch in deg).
        wake: Set on each message (a decision may wait for it).
    """

    def __init__(
        self,
        value: Callable[[Any], float] = lambda msg: msg.vector.x,
        wake: threading.Event | None = None,
    ) -> None:
        self.samples: list[tuple[int, float]] = []
        self.lock = threading.Lock()
        self.value, self.wake = value, wake

    def add(self, msg: Any) -> None:
        """One message: its stamp and value."""
        with self.lock:
            self.samples.append((msg.header.stamp.to_nsec(), self.value(msg)))
            del self.samples[:-100]
        if self.wake is not None:
            self.wake.set()

    def at(self, stamp_ns: int, default: float) -> float:
        """The pitch last measured at or before ``stamp_ns`` (``default`` when none)."""
        with self.lock:
            before = [p for t, p in self.samples if t <= stamp_ns]
            if before:
                return before[-1]
            return self.samples[0][1] if self.samples else default

    def now_ns(self, default: int) -> int:
        """The simulation clock as last heard (the newest sample's stamp)."""
        with self.lock:
            return self.samples[-1][0] if self.samples else default


def main() -> int:
    """Take control, fly to the pad on the camera, land; 0 once on ground."""
    rospy.init_node("landing_controller")
    for name in ("sdk_control_authority", "set_local_pos_ref"):
        rospy.wait_for_service("/dji_sdk/" + name, timeout=60.0)
    authority = rospy.ServiceProxy("/dji_sdk/sdk_control_authority", SDKControlAuthority)
    newest: list[Image] = []
    status: list[int | None] = [None]
    heard = [time.monotonic()]  # when dji_sdk last spoke

    def on_image(msg: Image) -> None:
        newest[:] = [msg]
        wake.set()

    def on_status(msg: UInt8) -> None:
        status[0] = msg.data
        heard[0] = time.monotonic()

    rospy.Subscriber("/dji_sdk/main_camera_images", Image, on_image, queue_size=1)
    rospy.Subscriber("/dji_sdk/flight_status", UInt8, on_status, queue_size=1)
    sim_time = bool(rospy.get_param("/use_sim_time", False))
    wake = threading.Event()  # sim time: a frame or a sample came
    gimbal_log = StampedLog(wake=wake)
    gps_log = StampedLog(lambda m: m.altitude, wake)
    height: list[float | None] = [None]

    def on_height(msg: Float32) -> None:
        height[0] = msg.data
        wake.set()

    rospy.Subscriber("/dji_sdk/height_above_takeoff", Float32, on_height)
    rospy.Subscriber("/dji_sdk/gimbal_angle", Vector3Stamped, gimbal_log.add, queue_size=10)
    rospy.Subscriber("/dji_sdk/gps_position", NavSatFix, gps_log.add, queue_size=10)
    joy = rospy.Publisher("/dji_sdk/flight_control_setpoint_generic", Joy, queue_size=1)
    gimbal = rospy.Publisher("/dji_sdk/gimbal_angle_cmd", Gimbal, queue_size=1)
    if not authority(SDKControlAuthority._request_class.REQUEST_CONTROL).result:
        sys.exit("dji_landing_controller: control authority refused")
    rospy.ServiceProxy("/dji_sdk/set_local_pos_ref", SetLocalPosRef)()

    pilot = Pilot(gimbal_log, status)
    if sim_time:
        on_ground = fly_each_frame(pilot, newest, wake, gps_log, height, joy, gimbal, heard)
    else:
        on_ground = fly_at_rate(pilot, newest, height, joy, gimbal, heard)
    print(
        f"dji_landing_controller: {pilot.frames} frames, target in {pilot.seen}, landed {on_ground}"
    )
    return 0 if on_ground else 1


class Pilot:
    """The `Controller` on frames: one decision per frame, its Joy axes and gimbal pitch."""

    def __init__(self, gimbal_log: StampedLog, status: list[int | None]) -> None:
        self.control, self.gimbal_log, self.status = Controller(), gimbal_log, status
        self.frames, self.seen = 0, 0
        self.axes = [0.0, 0.0, 0.0, 0.0, float(FLAG)]
        self.last_ns: int | None = None
        self.answered = rospy.Time(0)

    def decide(self, img: Image, height_m: float) -> None:
        """Decide on ``img`` with the gimbal's pitch at its capture and ``height_m``."""
        control, gimbal_log = self.control, self.gimbal_log
        t0 = time.monotonic()
        box = red_box(img)
        ns = img.header.stamp.to_nsec()
        dt_s = 0.0 if self.last_ns is None else (ns - self.last_ns) / 1e9
        age_s = max(0.0, (gimbal_log.now_ns(ns) - ns) / 1e9)
        pitch = gimbal_log.at(ns, control.gimbal)
        right, fwd, up = control.step(box, pitch, height_m, dt_s, age_s)
        self.last_ns, self.answered = ns, img.header.stamp
        self.frames, self.seen = self.frames + 1, self.seen + bool(box)
        self.axes = [fwd, -right, up, 0.0, float(FLAG)]  # body FLU: x forward, y left
        if TRACE:
            print(
                f"frame {ns} dt {dt_s:.3f} age {age_s:.3f} mask {time.monotonic() - t0:.3f} "
                f"box {box} "
                f"gimbal {control.gimbal:.1f} cmd ({right:.2f},{fwd:.2f},{up:.2f}) "
                f"h {height_m:.1f} follow {control.follow:.2f} final {control.final} "
                f"status {self.status[0]}",
                file=sys.stderr,
            )

    def answer(self, joy: rospy.Publisher, gimbal: rospy.Publisher) -> None:
        """The last decision's Joy and gimbal command, stamped with the frame they answer."""
        header = rospy.Header(stamp=self.answered)  # the simulation clock, as the camera's
        joy.publish(Joy(header=header, axes=self.axes))
        gimbal.publish(Gimbal(header=header, mode=1, pitch=math.radians(self.control.gimbal)))

    def over(self, heard: list[float]) -> bool | None:
        """True once on ground after a decision, False when dji_sdk fell silent, else None."""
        if self.status[0] == ON_GROUND and self.frames > 0:
            return True  # flown down to the touch
        if time.monotonic() - heard[0] > SILENCE_S:
            print(f"dji_landing_controller: no flight_status for {SILENCE_S:g} s", file=sys.stderr)
            return False
        return None


def fly_at_rate(
    pilot: Pilot,
    newest: list[Image],
    height: list[float | None],
    joy: rospy.Publisher,
    gimbal: rospy.Publisher,
    heard: list[float],
) -> bool:
    """Wall time: at 8 Hz, decide on the newest frame; between frames the last setpoint stands."""
    rate = rospy.Rate(DECISION_HZ)
    while not rospy.is_shutdown():
        if newest:
            pilot.decide(newest.pop(), height[0] or 0.0)
        over = pilot.over(heard)
        if over is not None:
            return over
        pilot.answer(joy, gimbal)
        try:
            rate.sleep()
        except rospy.ROSInterruptException:
            break
    return False


def fly_each_frame(
    pilot: Pilot,
    newest: list[Image],
    wake: threading.Event,
    gps_log: StampedLog,
    height: list[float | None],
    joy: rospy.Publisher,
    gimbal: rospy.Publisher,
    heard: list[float],
) -> bool:
    """Sim time: each frame decided once its telemetry (stamped at or after it) is held.

    The height is the stamped ``gps_position``'s altitude over the take-off's, learned
    at the first frame from ``height_above_takeoff`` (before the first answer in
    lockstep only the first state has been sent: the pair is that state's).
    """
    takeoff_alt: float | None = None
    while not rospy.is_shutdown():
        over = pilot.over(heard)
        if over is not None:
            return over
        img = newest[0] if newest else None
        ns = None if img is None else img.header.stamp.to_nsec()
        held = ns is not None and min(pilot.gimbal_log.now_ns(-1), gps_log.now_ns(-1)) >= ns
        linked = joy.get_num_connections() > 0 and gimbal.get_num_connections() > 0
        if not (held and linked and height[0] is not None):
            wake.wait(0.05)
            wake.clear()
            continue
        newest.remove(img)
        alt = gps_log.at(ns, 0.0)
        if takeoff_alt is None:
            takeoff_alt = alt - height[0]
        pilot.decide(img, alt - takeoff_alt)
        pilot.answer(joy, gimbal)
    return False


if __name__ == "__main__":
    sys.exit(main())
