"""The surface page in headless Chromium (Debian's, through Playwright) against a real teleop
process fed by test publishers on a real bus: camera frames, live telemetry, arm,
mission, lease and alerts; and the page server's refusals."""

from __future__ import annotations

import http.client
import json
import threading
import time

import cv2
import numpy as np
import pytest

from shared.messages import CompressedImage, Log, Time
from shared.messages.arm import ArmState
from shared.messages.mission import SequencerState
from shared.messages.vehicle import VehicleTelemetry
from shared.runtime.launchfile import free_port
from shared.topics import topic
from tests.foundation.stack import spawn_component, stop, wait_for

IMAGE = topic("camera/{camera}/image")


def jpeg(width: int, height: int, shade: int) -> bytes:
    img = np.full((height, width, 3), shade, np.uint8)
    cv2.putText(
        img, str(shade), (10, height // 2), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (255, 255, 255), 2
    )
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    return buf.tobytes()


class Publishers:
    """Cameras at 10 Hz and the vehicle, arm and mission at 10 Hz, until stopped."""

    def __init__(self, bus) -> None:
        self.bus = bus
        self.depth_m = 1.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.frames = {"side": jpeg(320, 240, 60), "top": jpeg(160, 120, 120)}

    def start(self) -> Publishers:
        self._thread.start()
        return self

    def _run(self) -> None:
        n = 0
        while not self._stop.is_set():
            n += 1
            stamp = time.time_ns()
            for cam, data in self.frames.items():
                msg = CompressedImage(
                    timestamp=Time.from_ns(stamp),
                    frame_id=f"camera_{cam}",
                    data=data,
                    format="jpeg",
                    sequence=n,
                )
                self.bus.publish(IMAGE, msg, camera=cam)
            self.depth_m += 0.01
            self.bus.publish(
                topic("vehicle/telemetry"),
                VehicleTelemetry(
                    stamp_ns=stamp,
                    link="connected",
                    armed=True,
                    mode="ALT_HOLD",
                    depth_m=self.depth_m,
                    heading_rad=1.0,
                    altitude_valid=True,
                    altitude_m=0.8,
                ),
            )
            self.bus.publish(
                topic("manipulator/state"),
                ArmState(
                    stamp_ns=stamp,
                    motion="holding",
                    link="connected",
                    tip_estimate_m=[0.01, 0.02, -0.28],
                    measured_pa=[41000.0, 42000.0, 43000.0, 20000.0, 60000.0],
                    gripper="closed",
                ),
            )
            self.bus.publish(
                topic("sequencer/state"),
                SequencerState(
                    stamp_ns=stamp, state="search", mission="missions/demo.py", detail="leg 2 of 4"
                ),
            )
            time.sleep(0.1)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)


@pytest.fixture
def page_station(router, child_env, bus_factory):
    port = free_port()
    proc = spawn_component(
        "services.teleop",
        "teleop-page",
        router,
        child_env,
        {"station": "page", "input": "none", "http_port": port, "lease_timeout_s": 0.5},
    )
    pubs = Publishers(bus_factory("publishers")).start()

    def up() -> bool:
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=1)
            c.request("GET", "/api/state")
            return c.getresponse().status == 200
        except OSError:
            return False

    wait_for(up, 20.0, interval=0.1, what="the page server")
    yield port, pubs
    pubs.stop()
    stop(proc)


def test_the_page_shows_both_cameras_and_live_telemetry(chromium, page_station):
    # how soon the frames show is a figure to measure, not assert: here a bound on the event
    port, pubs = page_station
    page = chromium.new_page()
    try:
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_function(
            "() => { const imgs = [...document.querySelectorAll('img.camera')];"
            " return imgs.length === 2 && imgs.every((i) => i.naturalWidth > 0); }",
            timeout=30000,
        )
        sizes = page.evaluate(
            "() => Object.fromEntries([...document.querySelectorAll('img.camera')].map((i) => [i.dataset.camera, i.naturalWidth]))"
        )
        assert sizes == {"side": 320, "top": 160}
        # telemetry updates: the depth moves on as the vehicle publishes
        first = page.inner_text("#depth")
        page.wait_for_function(
            f"() => document.getElementById('depth').textContent !== '{first}'", timeout=15000
        )
        assert float(page.inner_text("#depth")) > float(first)
        assert page.inner_text("#armed") == "ARMED"
        assert page.inner_text("#mode") == "ALT_HOLD"
        assert page.inner_text("#heading") == "57"
        assert page.inner_text("#mission-state").startswith("search")
        assert "10, 20, -280 mm" in page.inner_text("#arm-tip")
        assert page.inner_text("#arm-pressures").startswith("41 / 42 / 43")
        assert page.inner_text("#gripper") == "closed"
        page.wait_for_function(
            "() => document.getElementById('lease-holder').textContent.includes('page')",
            timeout=15000,
        )
        # an alert from another service shows up
        pubs.bus.publish(
            topic("{service}/log"),
            Log(
                timestamp=Time.from_ns(time.time_ns()),
                level=4,
                message="leak detected",
                name="vehicle",
            ),
            service="vehicle",
        )
        page.wait_for_function(
            "() => document.getElementById('alerts').textContent.includes('leak detected')",
            timeout=15000,
        )
        # the page's lease controls
        page.click("#release")
        page.wait_for_function(
            "() => document.getElementById('lease-holder').textContent === 'nobody'", timeout=15000
        )
        page.click("#take")
        page.wait_for_function(
            "() => document.getElementById('lease-holder').textContent.includes('this station')",
            timeout=15000,
        )
        # the camera switch makes the other camera the large one
        page.click(".thumbs .camera-slot")
        page.wait_for_function(
            "() => document.querySelector('#camera-main .camera-slot').dataset.camera === 'top'",
            timeout=15000,
        )
        page.evaluate("window.scrollTo(0, 0)")
        page.screenshot(path=str(_shot_dir() / "teleop-page.png"), full_page=True)
    finally:
        page.close()


def _shot_dir():
    import tempfile
    from pathlib import Path

    d = Path(tempfile.gettempdir()) / "seapick-teleop"
    d.mkdir(exist_ok=True)
    return d


def _request(
    port: int,
    method: str,
    path: str,
    headers: dict[str, str] | None = None,
    body: bytes | None = None,
):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    c.request(method, path, body=body, headers=headers or {})
    r = c.getresponse()
    return r.status, r.read()


def test_the_page_server_refuses_what_it_should(page_station):
    port, _ = page_station
    status, body = _request(port, "GET", "/api/state", {"Host": "evil.example:80"})
    assert status == 403 and b"not this server" in body  # DNS rebinding
    status, body = _request(port, "POST", "/api/lease/release")
    assert status == 403 and b"X-Seapick" in body  # a cross-site form cannot do this
    status, body = _request(port, "POST", "/api/camera", {"X-Seapick": "1"}, b'{"name": "bottom"}')
    assert status == 409 and b"no camera 'bottom'" in body
    status, body = _request(port, "POST", "/api/camera", {"X-Seapick": "1"}, b"[1, 2")
    assert status == 400
    status, _ = _request(port, "GET", "/static/../../__init__.py")
    assert status == 404
    status, _ = _request(port, "DELETE", "/api/state")
    assert status == 405
    wait_for(
        lambda: json.loads(_request(port, "GET", "/api/state")[1])["cameras"][1]["frames"] > 0,
        5.0,
        what="frames",
    )
    status, body = _request(port, "GET", "/camera/top.jpg")
    assert status == 200 and body[:2] == b"\xff\xd8"
    status, body = _request(port, "GET", "/camera/bottom.jpg")
    assert status == 404 and b"no frame" in body
    state = json.loads(_request(port, "GET", "/api/state")[1])
    assert [c["name"] for c in state["cameras"]] == ["side", "top"]
