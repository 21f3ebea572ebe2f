from __future__ import annotations

import cv2
import numpy as np
import pytest

from hil.core.camera import MAVIC_AIR_LIVE
from hil.detect.errors import FrameDecodeError, FrameEncodeError, FrameError
from hil.errors import HilError
from hil.sim.codec import decode_frame, encode_frame
from hil.sim.render import PlatformPose, Renderer
from hil.sim.render_options import RenderOptions


@pytest.fixture(scope="module")
def frame() -> np.ndarray:
    renderer = Renderer(MAVIC_AIR_LIVE, RenderOptions(noise_std=3.0), seed=1)
    return renderer.render(
        (0.0, 0.0, 8.0), 10.0, -70.0, PlatformPose(2.0, 1.0, 30.0), np.random.default_rng(0)
    )


def test_png_round_trip_is_exact(frame):
    fmt, data = encode_frame(frame, 0)
    assert fmt == "png"
    assert data.startswith(b"\x89PNG")
    assert np.array_equal(decode_frame(fmt, data), frame)


@pytest.mark.parametrize("quality", [50, 85, 95])
def test_jpeg_round_trip_is_close(frame, quality):
    fmt, data = encode_frame(frame, quality)
    assert fmt == "jpeg"
    out = decode_frame(fmt, data)
    assert out.shape == frame.shape
    assert out.dtype == np.uint8
    assert np.abs(out.astype(int) - frame.astype(int)).mean() < 6.0


def test_higher_jpeg_quality_is_larger_and_closer(frame):
    low = encode_frame(frame, 50)[1]
    high = encode_frame(frame, 95)[1]
    assert len(high) > len(low)
    err_low = np.abs(decode_frame("jpeg", low).astype(int) - frame).mean()
    err_high = np.abs(decode_frame("jpeg", high).astype(int) - frame).mean()
    assert err_high < err_low


@pytest.mark.parametrize(
    "fmt", ["jpg", "JPEG", "bgr8; jpeg compressed bgr8", "rgb8; jpeg compressed bgr8"]
)
def test_image_transport_format_strings_decode(frame, fmt):
    data = encode_frame(frame, 90)[1]
    assert decode_frame(fmt, data).shape == frame.shape


def test_png_format_string_of_image_transport_decodes(frame):
    data = encode_frame(frame, 0)[1]
    assert np.array_equal(decode_frame("bgr8; png compressed bgr8", data), frame)


def test_greyscale_png_is_expanded_to_three_channels():
    ok, buf = cv2.imencode(".png", np.full((20, 30), 77, np.uint8))
    assert ok
    out = decode_frame("png", buf.tobytes())
    assert out.shape == (20, 30, 3)
    assert np.all(out == 77)


@pytest.mark.parametrize(
    ("fmt", "data", "reason"),
    [
        ("tiff", b"II*\x00", "unknown format"),
        ("h264", b"\x00\x00\x00\x01", "unknown format"),
        ("jpeg", b"", "no data"),
        ("jpeg", b"not an image at all", "JPEG marker"),
        ("png", b"\xff\xd8\xff\xe0 jpeg bytes", "PNG signature"),
    ],
)
def test_bad_bytes_or_unknown_format_raise(fmt, data, reason):
    with pytest.raises(FrameDecodeError, match=reason) as info:
        decode_frame(fmt, data)
    assert isinstance(info.value, HilError)
    assert info.value.format == fmt
    assert "\n" not in str(info.value)


def test_truncated_jpeg_raises(frame):
    data = encode_frame(frame, 85)[1]
    with pytest.raises(FrameDecodeError, match="truncated"):
        decode_frame("jpeg", data[: len(data) // 2])


def test_truncated_png_raises(frame):
    data = encode_frame(frame, 0)[1]
    with pytest.raises(FrameDecodeError, match="could not decode"):
        decode_frame("png", data[: len(data) // 2])


def test_jpeg_declared_as_png_raises(frame):
    data = encode_frame(frame, 85)[1]
    with pytest.raises(FrameDecodeError, match="PNG signature"):
        decode_frame("png", data)


@pytest.mark.parametrize("quality", [-1, 101, 85.0, True, "85"])
def test_bad_quality_raises(frame, quality):
    with pytest.raises(FrameEncodeError, match="jpeg_quality"):
        encode_frame(frame, quality)


@pytest.mark.parametrize(
    "bad", [np.zeros((10, 10), np.uint8), np.zeros((10, 10, 4), np.uint8), np.zeros((10, 10, 3))]
)
def test_bad_frames_are_refused_by_the_encoder(bad):
    with pytest.raises(FrameError, match="encode_frame"):
        encode_frame(bad, 85)
