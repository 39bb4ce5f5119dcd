"""The sim.camera component: render at ``fps`` (sim time), publish JPEG frames and calibration.

Rendering runs on a worker thread (OpenCV and numpy release the GIL) so the loop keeps serving
the bus; a frame that is not done when the next is due is simply skipped (clock.every skips
late ticks), so a slow machine lowers the frame rate, never the simulation's pace.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import cv2
import msgspec

from shared.messages import ArmTruth, CompressedImage, CompressedVideo, SimVehicleTruth, Time
from shared.topics import topic
from sim.camera import DEFAULT_HFOV_DEG
from sim.camera.geometry import CameraRig
from sim.camera.inputs import Scene, arm_view, vehicle_pose
from sim.camera.renderer import Renderer, encode_jpeg
from sim.world import generate

log = logging.getLogger("seapick.sim.camera")

FRAME = topic("sim/camera/{camera}/frame")
VIDEO = topic("sim/camera/{camera}/video")
CALIBRATION = topic("sim/camera/{camera}/calibration")
VEHICLE = topic("sim/vehicle/truth")
ARM = topic("sim/arm/truth")
STATE = topic("sim/world/state")
POSE_STAMP_MAX_S = 2.0  # sim s


async def run(config, bus, clock, health) -> None:
    cv2.setNumThreads(1)  # one camera per process, two processes on two cores
    name = config.name
    world = generate(dict(config))
    hfov = math.radians(config.hfov_deg or DEFAULT_HFOV_DEG[name])
    rig = CameraRig.of(name, config.width, config.height, hfov)
    loop = asyncio.get_running_loop()
    pool = ThreadPoolExecutor(1, thread_name_prefix=f"render-{name}")
    renderer = await loop.run_in_executor(
        pool, lambda: Renderer(world, rig, noise=config.noise, snow=config.marine_snow)
    )
    encoder = None
    if config.codec == "h264":
        from shared.video.h264 import H264Encoder

        gop = max(round(config.fps * config.keyframe_s), 1)
        encoder = H264Encoder(rig.width, rig.height, config.fps, gop=gop)
    scene = Scene(world)
    health.figures.update(animals=len(world.animals), width=rig.width, height=rig.height)

    def guarded(what: str, apply):
        def handler(msg) -> None:
            try:
                apply(msg)
            except ValueError as exc:
                health.count(f"bad_{what}")
                log.warning("ignored %s: %s", what, exc)

        return handler

    def apply_vehicle(msg: SimVehicleTruth) -> None:
        scene.pose = vehicle_pose(msg)
        scene.pose_stamp_ns = msg.stamp_ns or clock.now_ns()

    def apply_arm(msg: ArmTruth) -> None:
        view = arm_view(msg)
        if view is not None:
            scene.arm = view

    # The truths arrive 10-20 times per frame: each is kept as it comes and only the newest
    # is turned into the scene, just before a frame is drawn (a bad one is counted then).
    appliers = {
        "vehicle truth": guarded("vehicle truth", apply_vehicle),
        "arm truth": guarded("arm truth", apply_arm),
        "world state": guarded("world state", scene.on_state),
    }
    pending: dict[str, Any] = {}

    def apply_pending() -> None:
        for what, apply in appliers.items():
            msg = pending.pop(what, None)
            if msg is not None:
                apply(msg)

    for what, key in (("vehicle truth", VEHICLE), ("arm truth", ARM), ("world state", STATE)):
        bus.subscribe(key, lambda msg, what=what: pending.__setitem__(what, msg), latest=True)

    async def publish_calibration() -> None:
        async for _ in clock.every(1.0 / config.calibration_hz):
            cal = msgspec.structs.replace(rig.calibration, timestamp=Time.from_ns(clock.now_ns()))
            bus.publish(CALIBRATION, cal, camera=name)

    cal_task = asyncio.create_task(publish_calibration())
    seq = 0
    wall_period = 1.0 / config.max_wall_fps if config.max_wall_fps > 0 else 0.0
    last_wall = 0.0
    window: list[float] = []
    try:
        async for _ in clock.every(1.0 / config.fps):
            now_wall = time.monotonic()
            if wall_period and now_wall - last_wall < wall_period:
                health.count("skipped")
                continue
            last_wall = now_wall
            apply_pending()
            pose, arm, state = scene.pose, scene.arm, scene.state
            # the frame shows the vehicle where its newest truth put it: stamped with that
            # truth's time, not now (a loaded machine delivers truths late, and at 0.3 m/s a
            # second of sim time is 30 cm between the pose drawn and the pose at the stamp)
            # (a truth older than POSE_STAMP_MAX_S: none is coming, the camera says so)
            now_ns = clock.now_ns()
            fresh = 0 < now_ns - scene.pose_stamp_ns <= POSE_STAMP_MAX_S * 1e9
            stamp = scene.pose_stamp_ns if fresh else now_ns
            jpeg, render_ms, encode_ms = await loop.run_in_executor(
                pool, _render_frame, renderer, pose, state, arm, seq, config.jpeg_quality, encoder
            )
            fields = dict(timestamp=Time.from_ns(stamp), frame_id=f"camera_{name}", sequence=seq)
            if encoder is None:
                bus.publish(FRAME, CompressedImage(data=jpeg, format="jpeg", **fields), camera=name)
            elif jpeg:
                bus.publish(VIDEO, CompressedVideo(data=jpeg, format="h264", **fields), camera=name)
            seq += 1
            health.count("frames")
            health.figures.update(
                render_ms=round(render_ms, 2),
                encode_ms=round(encode_ms, 2),
                jpeg_kb=round(len(jpeg) / 1024, 1),
            )
            window = [t for t in window if now_wall - t < 2.0] + [now_wall]
            if len(window) > 1:
                health.figures["fps_wall"] = round(
                    (len(window) - 1) / max(window[-1] - window[0], 1e-6), 2
                )
            _check_inputs(scene, clock, config, health)
    finally:
        cal_task.cancel()
        pool.shutdown(wait=False, cancel_futures=True)


def _render_frame(
    renderer: Renderer, pose, state, arm, seq: int, quality: int, encoder=None
) -> tuple[bytes, float, float]:
    """The frame as JPEG, or (``encoder``) as one H.264 access unit (b"" if it gave none)."""
    t0 = time.perf_counter()
    img = renderer.render(pose, state, arm, seq)
    t1 = time.perf_counter()
    if encoder is not None:
        units = encoder.encode(img, int(seq * 1e9 / encoder.fps))
        return b"".join(u.data for u in units), (t1 - t0) * 1e3, (time.perf_counter() - t1) * 1e3
    jpeg = encode_jpeg(img, quality)
    return jpeg, (t1 - t0) * 1e3, (time.perf_counter() - t1) * 1e3


def _check_inputs(scene: Scene, clock, config, health) -> None:
    if not scene.pose_stamp_ns:
        health.degraded("no sim/vehicle/truth yet: rendering the dive start")
        return
    age = (clock.now_ns() - scene.pose_stamp_ns) / 1e9
    if age > config.pose_timeout_s:
        health.degraded(f"no sim/vehicle/truth for {age:.1f} s: rendering the last pose")
    else:
        health.ok()
