"""The Foxglove layout and the live bridge (``seapick foxglove``) over a real WebSocket."""

from __future__ import annotations

import json
import os
import re
import struct
import subprocess
import threading
import time

import zenoh

from services.logger.channels import ChannelCatalog, schema_bytes
from services.logger.layout import layout, panel_ids
from shared.messages import CompressedImage, Time, VehicleTelemetry, encode
from shared.runtime.launchfile import free_port
from shared.topics import TOPICS
from tests.foundation.stack import REPO, wait_for
from tests.logger.conftest import SEAPICK, seapick
from tests.logger.dive import IMAGE, TELEMETRY, jpeg
from tests.logger.wsclient import WebSocket

PANEL_SCHEMAS = {
    "Image": "foxglove.CompressedImage",
    "3D": ("foxglove.SceneUpdate", "foxglove.FrameTransforms"),
}
_PATH = re.compile(r"^(?P<topic>[A-Za-z0-9_/-]+?)(?P<fields>(\.[A-Za-z0-9_]+(\[\d+\])?)+)$")


def topic_type(key: str) -> type:
    rel = key.split("/", 2)[2]
    for t in TOPICS:
        pat = t.pattern().split("/")
        parts = rel.split("/")
        if len(pat) == len(parts) and all(p in ("*", r) for p, r in zip(pat, parts, strict=True)):
            return t.type
    raise AssertionError(f"{key} is not in the topic table")


def resolve(schema: dict, fields: str) -> dict:
    """Walk a message path's fields through a Foxglove-readable schema (as Foxglove would)."""
    node = schema
    for name, index in re.findall(r"\.([A-Za-z0-9_]+)(\[\d+\])?", fields):
        node = node["properties"][name]  # KeyError: Foxglove would not know the field
        if index:
            assert node["type"] == "array", name
            node = node["items"]
    return node


def test_the_deployed_layout_is_the_generated_one_and_every_panel_resolves():
    deployed = json.loads((REPO / "deploy" / "foxglove" / "seapick.json").read_text())
    assert deployed == layout("rov1")
    config = deployed["configById"]
    assert sorted(panel_ids(deployed["layout"])) == sorted(config)
    kinds = {pid.split("!")[0] for pid in config}
    assert {"Image", "3D", "Plot", "StateTransitions", "RosOut"} <= kinds
    for pid, cfg in config.items():
        kind = pid.split("!")[0]
        if kind == "Image":
            assert (
                topic_type(cfg["imageMode"]["imageTopic"]).__schema__ == "foxglove.CompressedImage"
            )
            assert (
                topic_type(cfg["imageMode"]["calibrationTopic"]).__schema__
                == "foxglove.CameraCalibration"
            )
        elif kind == "3D":
            for key in cfg["topics"]:
                assert topic_type(key).__schema__ in PANEL_SCHEMAS["3D"], key
        elif kind in ("Plot", "StateTransitions"):
            for path in cfg["paths"]:
                m = _PATH.match(path["value"])
                assert m, path["value"]
                schema = json.loads(schema_bytes(topic_type(m["topic"])))
                leaf = resolve(schema, m["fields"])
                want = ("number", "integer") if kind == "Plot" else ("string", "boolean", "integer")
                assert leaf["type"] in want, (path["value"], leaf)
        elif kind == "RosOut":
            assert topic_type(cfg["topicToRender"]).__schema__ == "foxglove.Log"


def test_write_layout_for_another_vehicle(tmp_path):
    out = seapick("foxglove", "--vehicle", "rov7", "--write-layout", str(tmp_path / "l.json"))
    assert out.returncode == 0, out.stderr
    text = (tmp_path / "l.json").read_text()
    assert "seapick/rov7/camera/top/image" in text and "rov1" not in text


def test_live_bridge_serves_the_topics_with_the_logs_schemas(router, bus_factory):
    port = free_port()
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(
        [*SEAPICK, "foxglove", "--port", str(port), "--connect", router, "--duration", "60"],
        env=env,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    bus = bus_factory("pub")
    stop = threading.Event()
    frame = jpeg(64, 48, 1)
    sent: dict[str, set[bytes]] = {"telemetry": set(), "image": set()}

    def publish() -> None:
        n = 0
        while not stop.is_set():
            n += 1
            t = VehicleTelemetry(stamp_ns=time.time_ns(), depth_m=1.0 + n, armed=True)
            img = CompressedImage(
                timestamp=Time.from_ns(time.time_ns()),
                frame_id="c",
                data=frame,
                format="jpeg",
                sequence=n,
            )
            # Noted before publishing: the bridge may forward a sample before put() returns.
            sent["telemetry"].add(encode(t))
            sent["image"].add(encode(img))
            bus.publish(TELEMETRY, t)
            bus.publish(IMAGE, img, camera="top")
            bus.session.put(
                "seapick/rov1/test/raw", b"\x00\x01", encoding=zenoh.Encoding("application/cdr;x.Y")
            )
            time.sleep(0.05)

    pub = threading.Thread(target=publish, daemon=True)
    pub.start()
    ws = None
    try:
        line = proc.stdout.readline()
        assert f"ws://127.0.0.1:{port}" in line, line
        ws = wait_for(lambda: _connect(port), 10, what="the WebSocket server")
        assert ws.protocol == "foxglove.sdk.v1"
        channels: dict[str, dict] = {}

        def advertised() -> bool:
            op, data = ws.recv()
            if op == 1:
                msg = json.loads(data)
                if msg.get("op") == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            return {"seapick/rov1/vehicle/telemetry", "seapick/rov1/camera/top/image"} <= set(
                channels
            )

        wait_for(advertised, 10, interval=0, what="the channels advertised")
        cat = ChannelCatalog()
        for key, kind in (
            ("seapick/rov1/vehicle/telemetry", VehicleTelemetry),
            ("seapick/rov1/camera/top/image", CompressedImage),
        ):
            ch = channels[key]
            assert ch["encoding"] == "json" and ch["schemaEncoding"] == "jsonschema"
            assert ch["schemaName"] == kind.__schema__
            assert json.loads(ch["schema"]) == json.loads(
                cat.spec(key, f"application/json;{kind.__schema__}").schema_data
            )
        ids = {
            channels[k]["id"]: k
            for k in ("seapick/rov1/vehicle/telemetry", "seapick/rov1/camera/top/image")
        }
        ws.send_json(
            {
                "op": "subscribe",
                "subscriptions": [{"id": i, "channelId": c} for i, c in enumerate(ids, 1)],
            }
        )
        subs = dict(enumerate(ids.values(), 1))
        got: dict[str, list[bytes]] = {"telemetry": [], "image": []}

        def received() -> bool:
            op, data = ws.recv()
            if op == 2 and data[0] == 0x01:
                sub_id, _t = struct.unpack_from("<IQ", data, 1)
                got["telemetry" if subs[sub_id].endswith("telemetry") else "image"].append(
                    data[13:]
                )
            return len(got["telemetry"]) >= 5 and len(got["image"]) >= 5

        wait_for(received, 15, interval=0, what="messages over the WebSocket")
        assert all(p in sent["telemetry"] for p in got["telemetry"])  # byte for byte
        assert all(p in sent["image"] for p in got["image"])
        assert "seapick/rov1/test/raw" not in channels  # not JSON: not bridged
    finally:
        stop.set()
        if ws is not None:
            ws.close()
        proc.terminate()
        out, _ = proc.communicate(timeout=15)
    assert proc.returncode == 0, out
    assert "forwarded" in out and "skipped" in out


def _connect(port: int) -> WebSocket | None:
    try:
        return WebSocket("127.0.0.1", port)
    except OSError:
        return None
