"""Real media for the camera tests: JPEG sequences, H.264 made with PyAV, and loopback servers
that stream them (HTTP MJPEG as IP cameras send it, RTSP as BlueOS's camera manager does)."""

from __future__ import annotations

import http.server
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from shared.video.h264 import H264Encoder
from shared.video.mp4 import Mp4Writer


def pattern(i: int, size: tuple[int, int]) -> np.ndarray:
    """Frame ``i``: noise that changes every frame and its number (never two alike)."""
    w, h = size
    img = np.random.default_rng(i).integers(0, 255, (h, w, 3), np.uint8)
    cv2.putText(img, str(i), (10, h // 2), cv2.FONT_HERSHEY_SIMPLEX, 1.5, (255, 255, 255), 3)
    return img


def make_jpegs(n: int = 12, size: tuple[int, int] = (160, 120)) -> list[bytes]:
    return [cv2.imencode(".jpg", pattern(i, size))[1].tobytes() for i in range(n)]


def make_h264(
    n: int = 60, size: tuple[int, int] = (320, 240), fps: float = 30.0, gop: int = 15
) -> list[tuple[bytes, bool, int]]:
    """(access unit, keyframe, pts ns) of ``n`` frames encoded with PyAV's libx264."""
    enc = H264Encoder(size[0], size[1], fps, gop=gop)
    units = []
    for i in range(n):
        for u in enc.encode(pattern(i, size), int(i * 1e9 / fps)):
            units.append((u.data, u.keyframe, u.pts_ns))
    for u in enc.flush():
        units.append((u.data, u.keyframe, u.pts_ns))
    return units


def write_h264_file(path: Path, units: list[tuple[bytes, bool, int]]) -> Path:
    path.write_bytes(b"".join(u for u, _, _ in units))
    return path


class HttpMjpeg:
    """``multipart/x-mixed-replace`` JPEGs at ``fps`` on 127.0.0.1, looping, until ``close``."""

    def __init__(self, jpegs: list[bytes], fps: float = 20.0) -> None:
        stop = self._stop = threading.Event()
        sent_at = self.sent_at = {}  # JPEG index -> when it was last sent (monotonic)

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                i = 0
                try:
                    while not stop.is_set():
                        j = jpegs[i % len(jpegs)]
                        sent_at[i % len(jpegs)] = time.monotonic()
                        head = f"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {len(j)}"
                        self.wfile.write(head.encode() + b"\r\n\r\n" + j + b"\r\n")
                        self.wfile.flush()
                        i += 1
                        stop.wait(1.0 / fps)
                except OSError:
                    pass  # the client went away

            def log_message(self, *args: object) -> None:
                pass

        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/stream.mjpg"
        self._thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self.server.shutdown()
        self.server.server_close()


def write_mp4(path: Path, units: list[tuple[bytes, bool, int]], fps: float = 30.0) -> Path:
    """The access units in an MP4 (length-prefixed NAL units, SPS/PPS in avcC), not re-encoded."""
    with Mp4Writer(path, fps) as out:
        for data, key, pts_ns in units:
            out.add(data, key, pts_ns)
    return path


def keyframe_run(msgs: list) -> list:
    """The longest run of consecutive ``sequence`` numbers that starts at a keyframe (video is
    DROP: a loaded machine may lose a unit between the camera and a test's subscriber)."""
    from shared.video.annexb import is_keyframe

    best: list = []
    i = 0
    while i < len(msgs):
        if not is_keyframe(msgs[i].data):
            i += 1
            continue
        j = i + 1
        while j < len(msgs) and msgs[j].sequence == msgs[j - 1].sequence + 1:
            j += 1
        if j - i > len(best):
            best = msgs[i:j]
        i = j
    return best
