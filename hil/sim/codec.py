"""Frame codec: BGR frames to and from ``sensor_msgs/CompressedImage`` payloads.

``format`` strings: we write ``"jpeg"`` or ``"png"``. We read those, ``"jpg"``, and
the ``image_transport`` forms such as ``"bgr8; jpeg compressed bgr8"`` or
``"rgb8; png compressed bgr8"`` (the codec is the word before ``compressed``; the
stored image is BGR in every case we accept, as `compressed_image_transport`
writes it for colour images).

Decoding is strict so that a damaged frame is reported rather than detected on:
the bytes must carry the signature of the declared codec, a JPEG must end with its
end-of-image marker (libjpeg otherwise returns a grey-filled partial image with
only a warning), and the decoder must return an image.
"""

from __future__ import annotations

from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from hil.detect.errors import FrameDecodeError, FrameEncodeError
from hil.detect.protocol import check_frame

__all__ = ["JPEG_FORMAT", "PNG_FORMAT", "decode_frame", "encode_frame"]

#: ``format`` of JPEG frames.
JPEG_FORMAT = "jpeg"
#: ``format`` of lossless frames.
PNG_FORMAT = "png"
#: Lossless frames are for exact replay, so speed beats size: zlib level 1 with the
#: "up" filter and run-length matching encodes a noisy 1280x720 frame in ~25 ms and
#: decodes it in ~17 ms here (the default filter selection takes ~70 + 20 ms), at
#: 50-65 % of the raw size.
_PNG_PARAMS = [
    cv2.IMWRITE_PNG_COMPRESSION,
    1,
    cv2.IMWRITE_PNG_FILTER,
    cv2.IMWRITE_PNG_FILTER_UP,
    cv2.IMWRITE_PNG_STRATEGY,
    cv2.IMWRITE_PNG_STRATEGY_RLE,
]

_JPEG_MAGIC = b"\xff\xd8\xff"
_JPEG_EOI = b"\xff\xd9"
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def encode_frame(frame: NDArray[np.uint8], jpeg_quality: int) -> tuple[str, bytes]:
    """Compress a BGR frame for a CompressedImage message.

    Args:
        frame: (H, W, 3) BGR uint8 image.
        jpeg_quality: 1-100 for JPEG at that quality; 0 for lossless PNG.

    Returns:
        ``(format, data)``: ``("jpeg", ...)`` or ``("png", ...)``.

    Raises:
        FrameError: The frame is not an (H, W, 3) uint8 array.
        FrameEncodeError: The quality is not an integer in [0, 100], or OpenCV
            refused to encode.
    """
    img = check_frame(frame, "encode_frame")
    if isinstance(jpeg_quality, bool) or not isinstance(jpeg_quality, int | np.integer):
        raise FrameEncodeError("jpeg_quality", jpeg_quality, "an integer in [0, 100]")
    quality = int(jpeg_quality)
    if not 0 <= quality <= 100:
        raise FrameEncodeError("jpeg_quality", jpeg_quality, "an integer in [0, 100]")
    if quality == 0:
        fmt, ext, params = PNG_FORMAT, ".png", _PNG_PARAMS
    else:
        fmt, ext, params = JPEG_FORMAT, ".jpg", [cv2.IMWRITE_JPEG_QUALITY, quality]
    ok, buf = cv2.imencode(ext, img, params)
    if not ok:
        raise FrameEncodeError("frame", f"{img.shape} image", f"an image OpenCV can {fmt}-encode")
    return fmt, buf.tobytes()


def _codec_of(format: str) -> str | None:
    """The codec named by a CompressedImage format string, or None if unknown."""
    text = format.strip().lower()
    if ";" in text:
        # image_transport: "<orig encoding>; <codec> compressed <encoding>".
        text = text.split(";", 1)[1].strip().split(" ", 1)[0]
    if text in ("jpeg", "jpg"):
        return JPEG_FORMAT
    if text == "png":
        return PNG_FORMAT
    return None


def decode_frame(format: str, data: bytes) -> NDArray[np.uint8]:
    """Decompress a CompressedImage payload into a BGR frame.

    Args:
        format: The message's ``format`` string.
        data: The message's ``data`` bytes.

    Returns:
        A (H, W, 3) BGR uint8 image (greyscale images are expanded to three channels).

    Raises:
        FrameDecodeError: The format is unknown, or the bytes are not a whole image
            of that format.
    """
    codec = _codec_of(format)
    if codec is None:
        raise FrameDecodeError(format, "unknown format, expected 'jpeg' or 'png'")
    raw = bytes(data)
    if not raw:
        raise FrameDecodeError(format, "no data")
    if codec == JPEG_FORMAT:
        if not raw.startswith(_JPEG_MAGIC):
            raise FrameDecodeError(format, f"data does not start with a JPEG marker ({raw[:4]!r})")
        # Encoders may pad after the end-of-image marker; a cut file has no marker.
        if _JPEG_EOI not in raw[-64:]:
            raise FrameDecodeError(format, f"truncated JPEG: no end marker in {len(raw)} bytes")
    elif not raw.startswith(_PNG_MAGIC):
        raise FrameDecodeError(format, f"data does not start with the PNG signature ({raw[:4]!r})")
    img = cv2.imdecode(np.frombuffer(raw, dtype=np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise FrameDecodeError(format, f"OpenCV could not decode {len(raw)} bytes")
    return cast(NDArray[np.uint8], img)
