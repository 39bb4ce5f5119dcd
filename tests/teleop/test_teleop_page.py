"""The surface page in headless Chromium (Debian's, through Playwright) against a real teleop
process fed by test publishers on a real bus: camera frames, live telemetry, arm,
mission, lease and alerts; and the page server's refusals."""

from __future__ import annotations

import http.client
import json
import time

from shared.messages import Log, Time
from shared.topics import topic
from tests.foundation.stack import wait_for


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
