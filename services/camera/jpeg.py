"""JPEG in and out: encode a frame, read a JPEG's size without decoding it (pure).

Reading the size from the header lets the service pass a JPEG through untouched (the
simulator's frames, JPEG files in a folder) when it already has the size asked for.
"""

from __future__ import annotations

import cv2
import numpy as np

# Start-of-frame markers (baseline, extended, progressive, lossless, ...), not DHT/JPG/DAC.
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}
_STANDALONE = {0x01, *range(0xD0, 0xD8)}  # TEM, RSTn: no length


class JpegError(ValueError):
    """Bytes that are not a JPEG this code can read."""


def jpeg_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a JPEG's start-of-frame header."""
    if len(data) < 4 or data[0] != 0xFF or data[1] != 0xD8:
        raise JpegError("not a JPEG (no start-of-image marker)")
    i = 2
    n = len(data)
    while i + 4 <= n:
        if data[i] != 0xFF:
            raise JpegError(f"corrupt JPEG: expected a marker at byte {i}")
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in _STANDALONE:
            i += 2
            continue
        if marker in (0xD9, 0xDA):  # end of image / start of scan before any frame header
            break
        length = (data[i + 2] << 8) | data[i + 3]
        if length < 2:
            raise JpegError(f"corrupt JPEG: segment length {length} at byte {i}")
        if marker in _SOF:
            if i + 9 > n:
                break
            height = (data[i + 5] << 8) | data[i + 6]
            width = (data[i + 7] << 8) | data[i + 8]
            if width == 0 or height == 0:
                raise JpegError(f"JPEG frame header gives {width}x{height}")
            return width, height
        i += 2 + length
    raise JpegError("corrupt or truncated JPEG: no frame header")


def encode(img: np.ndarray, quality: int) -> bytes:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise JpegError(f"OpenCV could not encode a {img.shape} frame as JPEG")
    return buf.tobytes()


def decode(data: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise JpegError("OpenCV could not decode the image")
    return img


def fit(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """The frame at width x height (0: keep that side; one 0 keeps the aspect ratio)."""
    h, w = img.shape[:2]
    width, height = target_size(width, height, w, h)
    if (w, h) == (width, height):
        return img
    interp = cv2.INTER_AREA if width < w else cv2.INTER_LINEAR
    return cv2.resize(img, (width, height), interpolation=interp)


def target_size(width: int, height: int, src_w: int, src_h: int) -> tuple[int, int]:
    """The output size ``fit`` gives for a source of src_w x src_h."""
    if width <= 0 and height <= 0:
        return src_w, src_h
    if width <= 0:
        return max(round(src_w * height / src_h), 1), height
    if height <= 0:
        return width, max(round(src_h * width / src_w), 1)
    return width, height
