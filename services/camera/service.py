"""The camera service: frames from the source to ``camera/<name>/image``, never in control's way.

Frames reach the loop as "the newest one" (a capture thread or a latest-only subscription), so
a slow loop drops frames instead of queueing them; they are published with the video QoS
(DROP, low priority), so a slow subscriber loses frames without delaying this publisher or
anybody's commands. JPEGs of the right size pass through untouched, and so does H.264
(``camera/<name>/video``): every access unit, in order (only a loop far behind drops, and then
up to the next keyframe); a decoder thread (services/camera/pixels.py) makes JPEGs from it at
``image_fps`` for the consumers that need pixels.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from concurrent.futures import ThreadPoolExecutor

from services.camera import calibration as calib
from services.camera import jpeg
from services.camera.blueos import BlueOsVideo
from services.camera.capture import CaptureSettings, CaptureWorker, Frame, LatestSlot, VideoFrame
from services.camera.meter import FrameMeter
from services.camera.pixels import PixelTap
from services.camera.source import SourceSpec, parse_source
from shared.bus import Reject
from shared.messages import (
    CameraCalibration,
    CameraInfo,
    CompressedImage,
    CompressedVideo,
    Empty,
    Time,
)
from shared.topics import topic
from shared.video.annexb import BitstreamError, is_keyframe

log = logging.getLogger("seapick.camera")

IMAGE = topic("camera/{camera}/image")
VIDEO = topic("camera/{camera}/video")
CALIBRATION = topic("camera/{camera}/calibration")
INFO = topic("camera/{camera}/info")
SNAPSHOT = topic("camera/{camera}/snapshot")
SIM_FRAME = topic("sim/camera/{camera}/frame")
SIM_VIDEO = topic("sim/camera/{camera}/video")
SIM_CALIBRATION = topic("sim/camera/{camera}/calibration")


class CameraState:
    """What the service knows: the newest frame, the calibration, connection, counters."""

    def __init__(self, name: str, instance: str, spec: SourceSpec, config) -> None:
        self.name, self.instance, self.spec, self.config = name, instance, spec, config
        self.frame_id = config.frame_id or f"camera_{name}"
        self.meter = FrameMeter()
        self.seq = 0
        self.video_seq = 0
        self.video = False  # the source sends H.264
        self.last: CompressedImage | None = None
        self.size = (0, 0)
        self.connected = spec.kind == "sim"
        self.reason = "" if self.connected else "opening it"
        self.reconnects = 0
        self.base_calibration: CameraCalibration | None = None
        self.sim_seq: int | None = None

    def info(self, health, clock) -> CameraInfo:
        now = clock.now()
        return CameraInfo(
            stamp_ns=clock.now_ns(),
            camera=self.name,
            instance=self.instance,
            source=self.spec.describe(),
            source_kind=self.spec.kind,
            connected=self.connected,
            state=health.state,
            last_error=health.last_error,
            width=self.size[0],
            height=self.size[1],
            fps_target=self.config.fps,
            fps=round(self.meter.fps(now), 2),
            frames=self.meter.frames,
            drops=self.meter.drops,
            reconnects=self.reconnects,
            encode_ms=round(self.meter.encode_ms(), 3),
        )

    def calibration(self, stamp_ns: int) -> CameraCalibration | None:
        if not self.size[0]:
            return None
        if self.spec.kind == "sim" and self.base_calibration is None:
            return None  # the simulator's own is the truth: wait for it
        cal = calib.for_output(
            self.size[0],
            self.size[1],
            self.frame_id,
            math.radians(self.config.hfov_deg),
            self.base_calibration,
        )
        cal.timestamp = Time.from_ns(stamp_ns)
        return cal


async def run(config, bus, clock, health) -> None:
    name = config.name
    try:
        IMAGE.relative(camera=name)
        spec = parse_source(config.source)
    except ValueError as exc:
        raise ValueError(f"camera {name!r}: {exc}") from None
    if config.reconnect_min_s > config.reconnect_max_s:
        raise ValueError(
            f"camera {name!r}: reconnect_min_s {config.reconnect_min_s} > reconnect_max_s {config.reconnect_max_s}"
        )
    cam = CameraState(name, bus.service, spec, config)
    if config.calibration_file:
        cam.base_calibration = calib.load_file(config.calibration_file, cam.frame_id)
    loop = asyncio.get_running_loop()
    health.figures.update(fps=0.0, drops=0, encode_ms=0.0)
    health.count("frames", 0)  # the key exists before the capture thread counts in it
    worker = None
    pool = ThreadPoolExecutor(1, thread_name_prefix=f"camera-{name}")
    blueos = BlueOsVideo(bus.session, config.blueos_name or name) if config.blueos_video else None

    def publish(frame: Frame, stamp: Time | None = None, decoded: bool = False) -> None:
        msg = CompressedImage(
            timestamp=stamp or Time.from_ns(frame.stamp_ns),
            frame_id=cam.frame_id,
            data=frame.data,
            format="jpeg",
            sequence=cam.seq,
        )
        bus.publish(IMAGE, msg, camera=name)
        cam.seq += 1
        cam.last = msg
        cam.size = (frame.width, frame.height)
        if decoded:  # a JPEG made from the video: the video's frames are the camera's
            health.count("images")
            return
        cam.meter.frame(clock.now(), frame.encode_ms)
        health.count("frames")

    post_image = _latest_poster(loop, cam, lambda f: publish(f, decoded=True))
    tap = None
    if config.image_fps > 0:
        tap = PixelTap(name, config.image_fps, config.jpeg_quality, post_image)
        if spec.kind != "sim":
            tap.start()
    decode_in_pool = _pool_decoder(loop, pool, tap, lambda f: publish(f, decoded=True), health)

    def publish_video(frame: VideoFrame, stamp: Time | None = None) -> None:
        msg = CompressedVideo(
            timestamp=stamp or Time.from_ns(frame.stamp_ns),
            frame_id=cam.frame_id,
            data=frame.data,
            format="h264",
            sequence=cam.video_seq,
        )
        bus.publish(VIDEO, msg, camera=name)
        if blueos is not None:
            blueos.publish(msg)
        cam.video = True
        cam.video_seq += 1
        if worker is not None and worker.source_size[0]:
            cam.size = worker.source_size
        elif cam.base_calibration is not None:
            cam.size = (cam.base_calibration.width, cam.base_calibration.height)
        cam.meter.frame(clock.now(), 0.0)
        health.count("frames")
        if tap is not None and spec.kind == "sim":
            decode_in_pool(frame)
        elif tap is not None:
            tap.feed(frame)

    bus.serve(INFO, lambda _req: cam.info(health, clock), camera=name)

    def on_snapshot(_req: Empty) -> CompressedImage:
        if cam.last is None:
            why = "image_fps = 0: the video is not decoded" if cam.video else ""
            raise Reject(
                f"camera {name} has no frame yet ({why or cam.reason or 'waiting for the source'})"
            )
        return cam.last

    bus.serve(SNAPSHOT, on_snapshot, camera=name)
    if spec.kind == "sim":
        _follow_simulator(bus, cam, config, loop, pool, publish, health)
        bus.subscribe(SIM_VIDEO, lambda m: publish_video(_video_frame(m), m.timestamp), camera=name)
    else:
        worker = _start_capture(spec, config, clock, loop, cam, publish, publish_video)
    try:
        await _supervise(bus, cam, config, clock, health, worker)
    finally:
        if worker is not None:
            worker.stop()
        if tap is not None:
            tap.stop()
        if blueos is not None:
            blueos.close()
        pool.shutdown(wait=False, cancel_futures=True)


def _video_frame(msg: CompressedVideo) -> VideoFrame:
    try:
        key = is_keyframe(msg.data)
    except BitstreamError:
        key = False
    return VideoFrame(msg.stamp_ns, msg.data, key)


def _pool_decoder(loop, pool, tap: PixelTap | None, publish, health):
    """Decode the simulator's video on the service's pool (one job per unit, in order)."""

    def on_done(fut: asyncio.Future) -> None:
        tap.gate.done()
        if fut.cancelled():
            return
        if fut.exception() is not None:
            health.count("bad_frames")
            log.warning("cannot decode a video frame: %s", fut.exception())
        elif fut.result() is not None:
            publish(fut.result())

    def decode(frame: VideoFrame) -> None:
        if tap.gate.admit(frame.keyframe):
            loop.run_in_executor(pool, tap.process, frame).add_done_callback(on_done)

    return decode


def _latest_poster(loop, cam: CameraState, publish):
    """A thread-safe ``on_frame``: the newest frame waits for the loop, an older one is dropped."""
    slot = LatestSlot()

    def flush() -> None:
        frame = slot.take()
        if frame is not None:
            publish(frame)

    def on_frame(frame: Frame) -> None:  # another thread
        first, replaced = slot.put(frame)
        if replaced:
            cam.meter.dropped()  # the loop is behind: the older frame is never sent
        if first:
            with contextlib.suppress(RuntimeError):  # loop closed while stopping
                loop.call_soon_threadsafe(flush)

    return on_frame


def _start_capture(
    spec, config, clock, loop, cam: CameraState, publish, publish_video
) -> CaptureWorker:
    on_frame = _latest_poster(loop, cam, publish)

    def on_state(connected: bool, reason: str) -> None:  # capture thread
        def apply() -> None:
            cam.connected, cam.reason = connected, reason
            cam.reconnects = worker.reconnects
            if not connected:
                log.warning("camera %s: %s", cam.name, reason)

        with contextlib.suppress(RuntimeError):
            loop.call_soon_threadsafe(apply)

    settings = CaptureSettings(
        width=config.width,
        height=config.height,
        fps=config.fps,
        quality=config.jpeg_quality,
        loop=config.loop,
        timeout_s=config.open_timeout_s,
        backoff_first_s=config.reconnect_min_s,
        backoff_max_s=config.reconnect_max_s,
        codec=config.codec,
        rtsp_transport=config.rtsp_transport,
    )
    # every unit published on the capture thread as it comes, in order: no hop through the
    # loop (a wake-up and a thread switch per unit were a third of the passthrough's CPU);
    # Zenoh's DROP congestion control never blocks the put, the pixel tap has its own gate
    worker = CaptureWorker(spec, settings, clock, on_frame, on_state, publish_video)
    worker.start()
    return worker


def _follow_simulator(bus, cam: CameraState, config, loop, pool, publish, health) -> None:
    busy = [False]

    def on_calibration(msg: CameraCalibration) -> None:
        cam.base_calibration = msg

    last_sent = [-1.0]

    def on_frame(msg: CompressedImage) -> None:
        if cam.sim_seq is not None and msg.sequence > cam.sim_seq + 1:
            cam.meter.dropped(msg.sequence - cam.sim_seq - 1)  # lost between sim.camera and here
        cam.sim_seq = msg.sequence
        stamp_s = msg.stamp_ns / 1e9
        if config.fps > 0 and 0 <= stamp_s - last_sent[0] < 0.98 / config.fps:
            return  # the simulator renders faster than this camera is asked to send
        last_sent[0] = stamp_s
        try:
            w, h = jpeg.jpeg_size(msg.data)
        except jpeg.JpegError as exc:
            health.count("bad_frames")
            log.warning("camera %s: bad frame from the simulator: %s", cam.name, exc)
            return
        target = jpeg.target_size(config.width, config.height, w, h)
        if target == (w, h):
            publish(Frame(msg.stamp_ns, msg.data, w, h, 0.0), msg.timestamp)
            return
        if busy[0]:
            cam.meter.dropped()  # still resizing the previous one
            return
        busy[0] = True
        fut = loop.run_in_executor(
            pool, _resize, msg, config.width, config.height, config.jpeg_quality
        )

        def done(f: asyncio.Future) -> None:
            busy[0] = False
            if f.cancelled():
                return
            if f.exception() is not None:
                health.count("bad_frames")
                log.warning("camera %s: cannot resize a frame: %s", cam.name, f.exception())
                return
            publish(f.result(), msg.timestamp)

        fut.add_done_callback(done)

    bus.subscribe(SIM_FRAME, on_frame, latest=True, camera=cam.name)
    bus.subscribe(SIM_CALIBRATION, on_calibration, latest=True, camera=cam.name)


def _resize(msg: CompressedImage, width: int, height: int, quality: int) -> Frame:
    t0 = time.perf_counter()
    img = jpeg.fit(jpeg.decode(msg.data), width, height)
    data = jpeg.encode(img, quality)
    return Frame(msg.stamp_ns, data, img.shape[1], img.shape[0], (time.perf_counter() - t0) * 1e3)


async def _supervise(bus, cam: CameraState, config, clock, health, worker) -> None:
    """Health four times a second; calibration at calibration_hz (service time)."""
    next_cal = clock.now()
    while True:
        now = clock.now()
        age = cam.meter.last_frame_age(now)
        health.figures.update(
            fps=round(cam.meter.fps(now), 2),
            drops=cam.meter.drops,
            encode_ms=round(cam.meter.encode_ms(), 3),
            reconnects=cam.reconnects,
            width=cam.size[0],
            height=cam.size[1],
        )
        health.counters["drops"] = cam.meter.drops
        if worker is not None:
            health.counters["reconnects"] = worker.reconnects
            health.counters["bad_frames"] = worker.bad_frames
        if not cam.connected:
            health.degraded(f"{cam.spec.describe()} unavailable: {cam.reason}")
        elif age is None:
            health.degraded(f"waiting for the first frame from {cam.spec.describe()}")
        elif age > config.stale_s:
            health.degraded(f"no frame from {cam.spec.describe()} for {age:.1f} s")
        else:
            health.ok()
        if config.calibration_hz > 0 and now >= next_cal:
            cal = cam.calibration(clock.now_ns())
            if cal is not None:
                bus.publish(CALIBRATION, cal, camera=cam.name)
                next_cal = now + 1.0 / config.calibration_hz
        await clock.sleep(0.25)
