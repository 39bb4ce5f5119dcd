"""The simulated ArduSub over real MAVLink (pymavlink clients, TCP and UDP sockets)."""

from __future__ import annotations

import math
import random
import socket
import time

import pytest
from pymavlink import mavutil

from shared.runtime.launchfile import free_port
from sim.vehicle import modes
from tests.sim_vehicle.helpers import MavClient, RunningSim

M = mavutil.mavlink
SPEED = 10.0  # sim seconds per wall second


def wall(sim_s: float) -> float:
    return sim_s / SPEED


@pytest.fixture
def tcp_sim():
    port = free_port()
    # A long GCS timeout: a test thread stalled on a loaded machine must not trip the failsafe
    running = RunningSim(f"tcpin:127.0.0.1:{port}", SPEED, ardusub={"FS_GCS_TIMEOUT": 30.0})
    client = MavClient(f"tcp:127.0.0.1:{port}")
    yield running, client
    client.close()
    running.close()


def ready(running: RunningSim, client: MavClient) -> None:
    """Heartbeats flow and the AHRS has started (1 s of sim time after boot)."""
    client.wait("HEARTBEAT")
    deadline = time.monotonic() + 5.0
    while running.sim.elapsed_s < 1.2 and time.monotonic() < deadline:
        time.sleep(0.01)


def stream(
    client: MavClient,
    sim_s: float,
    depth_m: float | None = None,
    x: int = 0,
    heading_deg: float | None = None,
    until=None,
) -> bool:
    """Act as the vehicle service for ``sim_s``: heartbeat, depth and heading targets at 4 Hz
    and MANUAL_CONTROL at 25 Hz (sim time). Returns True as soon as ``until()`` holds."""
    end = time.monotonic() + wall(sim_s)
    n = 0
    while time.monotonic() < end:
        client.manual(x=x)
        if n % 6 == 0:
            client.heartbeat()
            if depth_m is not None:
                client.depth_target(depth_m)
            if heading_deg is not None:
                client.heading_target(heading_deg)
        n += 1
        if until is not None and until():
            return True
        time.sleep(wall(0.04))
    return until is None


def test_identity_arming_and_modes_over_tcp():
    port = free_port()
    running = RunningSim(
        f"tcpin:127.0.0.1:{port}", SPEED, ahrs_init_s=60.0
    )  # not ready in this test
    c = MavClient(f"tcp:127.0.0.1:{port}")
    try:
        _identity_arming_and_modes(running, c)
    finally:
        c.close()
        running.close()


def _identity_arming_and_modes(running: RunningSim, c: MavClient) -> None:
    hb = c.wait("HEARTBEAT")
    assert (hb.type, hb.autopilot, hb.base_mode, hb.custom_mode, hb.system_status) == (
        12,
        3,
        81,
        19,
        3,
    )
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert c.arm() == M.MAV_RESULT_FAILED
    assert c.wait_text("PreArm: AHRS not healthy")
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 2989) == M.MAV_RESULT_ACCEPTED, "forced"
    assert (
        c.wait(
            "HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=3.0
        ).base_mode
        == 209
    )
    assert c.set_mode(modes.ALT_HOLD) == M.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", lambda m: m.custom_mode == modes.ALT_HOLD, timeout=3.0)
    assert c.set_mode(99) == M.MAV_RESULT_FAILED
    assert c.wait_text("No such mode 99")
    assert c.command(M.MAV_CMD_DO_SET_MODE, 0, modes.MANUAL) == M.MAV_RESULT_DENIED, (
        "custom mode flag unset"
    )
    n = c.count("COMMAND_ACK")
    c.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes.STABILIZE)  # SET_MODE
    ack = c.wait("COMMAND_ACK", lambda m: m.command == M.MAV_CMD_DO_SET_MODE, after=n)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", lambda m: m.custom_mode == modes.STABILIZE, timeout=3.0)
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=3.0)
    assert c.command(M.MAV_CMD_DO_MOTOR_TEST, 1, 0, 0, 0) == M.MAV_RESULT_UNSUPPORTED


def test_alt_hold_depth_target_streamed_at_4_hz_settles_and_reports_depth(tcp_sim):
    running, c = tcp_sim
    ready(running, c)
    c.heartbeat()
    assert c.arm() == 0 and c.set_mode(modes.ALT_HOLD) == 0
    at_5m = lambda: abs(running.sim.physics.state.down_m - 5.0) <= 0.1  # noqa: E731
    assert stream(c, 20.0, depth_m=5.0, until=at_5m), "within 0.1 m in 20 s"
    stream(c, 5.0, depth_m=5.0)
    gpi = c.last("GLOBAL_POSITION_INT")
    assert gpi.relative_alt == pytest.approx(-5000, abs=100), "mm, negative underwater"
    bar30 = c.last("SCALED_PRESSURE2")
    assert bar30.press_abs == pytest.approx((101325 + 1025 * 9.80665 * 5.0) / 100, abs=10.0), "hPa"
    local = c.last("LOCAL_POSITION_NED")
    assert local.z == pytest.approx(5.0, abs=0.1)
    rng = c.last("DISTANCE_SENSOR")
    assert rng.orientation == M.MAV_SENSOR_ROTATION_PITCH_270 and rng.signal_quality == 100
    assert rng.current_distance == pytest.approx((10.0 - 5.0 - 0.15) * 100, abs=10), (
        "cm to the seabed"
    )
    assert c.last("VFR_HUD").climb == pytest.approx(0.0, abs=0.1)


def test_manual_control_moves_it_only_from_the_gcs_sysid(tcp_sim):
    running, c = tcp_sim
    running.do(lambda: running.sim.set_current((0.0, 0.0, 0.0)))  # still water: no drift
    ready(running, c)
    c.heartbeat()
    assert c.arm() == 0 and c.set_mode(modes.ALT_HOLD) == 0
    stream(c, 10.0, depth_m=2.0, heading_deg=0.0)
    other = MavClient(f"tcp:127.0.0.1:{running.vehicle.endpoint.port}", sysid=254)
    try:
        start = running.sim.physics.state.north_m
        end = time.monotonic() + wall(8.0)
        while time.monotonic() < end:  # a second GCS that is not MAV_GCS_SYSID
            other.manual(x=800)
            c.heartbeat()
            c.depth_target(2.0)
            time.sleep(wall(0.04))
        assert abs(running.sim.physics.state.north_m - start) < 0.5
    finally:
        other.close()
    x0 = c.last("LOCAL_POSITION_NED").x
    stream(c, 10.0, depth_m=2.0, x=500, heading_deg=0.0)
    assert c.last("LOCAL_POSITION_NED").x - x0 > 2.5, "surges forward (north) at 0.3-0.5 m/s"
    assert abs(math.degrees(c.last("ATTITUDE").yaw)) < 3.0


def test_heading_hold_from_set_attitude_target(tcp_sim):
    running, c = tcp_sim
    ready(running, c)
    c.heartbeat()
    assert c.arm() == 0 and c.set_mode(modes.ALT_HOLD) == 0
    stream(c, 15.0, depth_m=3.0, heading_deg=90.0)
    errors = []
    end = time.monotonic() + wall(20.0)
    while time.monotonic() < end:
        stream(c, 0.5, depth_m=3.0, heading_deg=90.0)
        errors.append(abs(math.degrees(c.last("ATTITUDE").yaw) - 90.0))
    # ArduSub's yaw gains and the ESC dead band: a current swings it a few degrees
    assert max(errors) <= 5.0


def test_surface_brings_it_up_then_holds_in_alt_hold(tcp_sim):
    running, c = tcp_sim
    ready(running, c)
    c.heartbeat()
    assert c.arm() == 0 and c.set_mode(modes.ALT_HOLD) == 0
    stream(c, 12.0, depth_m=3.0)
    assert c.last("GLOBAL_POSITION_INT").relative_alt < -2500
    assert c.set_mode(modes.SURFACE) == 0
    n = c.count("HEARTBEAT")
    assert stream(c, 30.0, until=lambda: c.last("HEARTBEAT").custom_mode == modes.ALT_HOLD)
    assert any(m.custom_mode == modes.SURFACE for m in c.messages["HEARTBEAT"][n:])
    stream(c, 3.0)
    assert c.last("GLOBAL_POSITION_INT").relative_alt > -200, "held at the surface"


def test_gcs_failsafe_after_fs_gcs_timeout_over_mavlink(tcp_sim):
    running, c = tcp_sim
    ready(running, c)
    for name, value in (("FS_GCS_ENABLE", 4), ("FS_GCS_TIMEOUT", 10.0)):
        assert c.set_param(name, value).param_value == value
    c.heartbeat()
    assert c.arm() == 0 and c.set_mode(modes.ALT_HOLD) == 0
    stream(c, 10.0, depth_m=2.0)
    hb = c.wait("HEARTBEAT", lambda m: m.custom_mode == modes.SURFACE, timeout=5.0)
    ap = running.sim.autopilot  # the GCS was last seen when our last message arrived
    waited = ap.mode_t - ap.gcs_last_seen
    assert 10.0 <= waited <= 10.0 + 0.5, f"failsafe after {waited:.2f} s of sim time"
    assert hb.system_status == M.MAV_STATE_CRITICAL
    assert c.wait_text("MYGCS: 255, heartbeat lost")


def test_leak_failsafe_over_mavlink(tcp_sim):
    running, c = tcp_sim
    ready(running, c)
    assert c.set_param("FS_LEAK_ENABLE", 2).param_value == 2
    c.heartbeats(wall(1.0))
    assert c.arm() == 0 and c.set_mode(modes.ALT_HOLD) == 0
    stream(c, 8.0, depth_m=2.0)  # dived: SURFACE then takes a while to come up
    running.do(lambda: running.sim.set_leak(True))
    text = c.wait("STATUSTEXT", lambda m: m.text == "Leak Detected", timeout=5.0, after=0)
    assert text.severity == M.MAV_SEVERITY_CRITICAL
    hb = c.wait("HEARTBEAT", lambda m: m.custom_mode == modes.SURFACE, timeout=5.0, after=0)
    assert hb.system_status == M.MAV_STATE_CRITICAL


def test_parameters(tcp_sim):
    running, c = tcp_sim
    c.wait("HEARTBEAT")
    n = len(running.sim.params)
    c.mav.param_request_list_send(1, 1)
    c.wait("PARAM_VALUE", lambda m: m.param_index == n - 1, after=0)
    values = {m.param_id: m for m in c.messages["PARAM_VALUE"]}
    assert {
        "FS_GCS_ENABLE",
        "FS_GCS_TIMEOUT",
        "FS_LEAK_ENABLE",
        "MAV_GCS_SYSID",
        "JS_GAIN_DEFAULT",
    } <= set(values)
    assert values["FS_GCS_ENABLE"].param_value == 2 and values["FS_GCS_ENABLE"].param_count == n
    assert values["FS_GCS_TIMEOUT"].param_type == M.MAV_PARAM_TYPE_REAL32
    assert c.read_param("SYSID_MYGCS").param_value == 255  # the pre-4.7 name
    assert c.read_param("MAV_GCS_SYSID").param_value == 255
    assert c.set_param("JS_GAIN_DEFAULT", 0.8).param_value == pytest.approx(0.8)
    before = c.count("PARAM_VALUE")
    c.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    c.mav.param_set_send(1, 1, b"FS_GCS_TIMEOUT", float("nan"), M.MAV_PARAM_TYPE_REAL32)
    time.sleep(0.5)
    assert c.count("PARAM_VALUE") == before, "ArduPilot does not answer those"
    assert running.sim.params["FS_GCS_TIMEOUT"] == 30.0, "as the fixture set it"


def test_streams_and_message_intervals(tcp_sim):
    running, c = tcp_sim
    c.wait("HEARTBEAT")
    time.sleep(wall(3.0))
    for kind in (
        "SYS_STATUS",
        "ATTITUDE",
        "GLOBAL_POSITION_INT",
        "VFR_HUD",
        "SCALED_PRESSURE2",
        "BATTERY_STATUS",
        "LOCAL_POSITION_NED",
        "DISTANCE_SENSOR",
        "SYSTEM_TIME",
    ):
        assert c.count(kind) > 0, f"{kind} is in the default stream set"
    # 4 Hz: another rate than the default's 10 Hz. (At 10x speed a fast rate also needs the
    # loop to wake that often in wall time; a loaded machine may not.)
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 250_000) == 0
    since = c.last("ATTITUDE").time_boot_ms + 300
    time.sleep(wall(6.0))
    stamps = [m.time_boot_ms for m in c.messages["ATTITUDE"] if m.time_boot_ms > since]
    rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1000)  # by the vehicle's clock
    assert 3.6 <= rate <= 4.4, f"ATTITUDE at {rate:.1f} Hz of sim time"
    assert c.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE) == 0
    assert c.wait("MESSAGE_INTERVAL", after=0).interval_us == 250_000
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1) == 0
    time.sleep(0.2)
    n = c.count("ATTITUDE")
    time.sleep(wall(2.0))
    assert c.count("ATTITUDE") == n, "disabled"
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100_000) == M.MAV_RESULT_DENIED
    assert c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    version = c.wait("AUTOPILOT_VERSION", after=0)
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    c.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_EXTRA2, 0, 0)  # stop VFR_HUD
    time.sleep(0.2)
    n = c.count("VFR_HUD")
    time.sleep(wall(2.0))
    assert c.count("VFR_HUD") == n


def test_udp_in_and_out():
    port = free_port()
    running = RunningSim(f"udpin:127.0.0.1:{port}", SPEED)
    client = MavClient(f"udpout:127.0.0.1:{port}")
    try:
        client.heartbeat()  # a udpin vehicle answers whoever writes to it
        assert client.wait("HEARTBEAT").type == M.MAV_TYPE_SUBMARINE
        time.sleep(wall(2.0))
        assert client.arm() == 0
    finally:
        client.close()
        running.close()
    port = free_port()
    listener = MavClient(f"udpin:127.0.0.1:{port}")
    running = RunningSim(f"udpout:127.0.0.1:{port}", SPEED)  # like SITL sending to 14550
    try:
        assert listener.wait("HEARTBEAT").custom_mode == modes.MANUAL
        time.sleep(wall(2.0))
        assert listener.arm() == 0, "replies come back to the vehicle's socket"
    finally:
        listener.close()
        running.close()


def _garbage(rng: random.Random) -> bytes:
    junk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
    frame = bytearray(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(M.MAVLink(None, 255, 190)))
    frame[-1] ^= 0xFF  # a frame with a bad CRC
    return rng.choice([junk, bytes(frame), b"\xfd\xff" + junk, b"\xfe\x09" + junk[:5]])


def test_garbage_bytes_are_dropped_and_counted_over_tcp_and_udp(tcp_sim):
    running, c = tcp_sim
    c.wait("HEARTBEAT")
    rng = random.Random(4)
    raw = socket.create_connection(("127.0.0.1", running.vehicle.endpoint.port))
    try:
        for _ in range(200):
            raw.sendall(_garbage(rng))
            c.conn.write(_garbage(rng))
    finally:
        raw.close()
    time.sleep(0.3)
    assert running.vehicle.gcs.counters["rx_bad"] > 50
    time.sleep(wall(2.0))
    c.heartbeat()
    assert c.arm() == 0, "still answers"
    port = free_port()
    udp_sim = RunningSim(f"udpin:127.0.0.1:{port}", SPEED)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _ in range(200):
                s.sendto(_garbage(rng), ("127.0.0.1", port))
        client = MavClient(f"udpout:127.0.0.1:{port}")
        try:
            client.heartbeat()
            client.wait("HEARTBEAT")
            assert udp_sim.vehicle.gcs.counters["rx_bad"] > 50
        finally:
            client.close()
    finally:
        udp_sim.close()


def test_reboot_drops_tcp_and_comes_back_fresh(tcp_sim):
    running, c = tcp_sim
    ready(running, c)
    c.heartbeat()
    assert c.arm() == 0
    assert c.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == M.MAV_RESULT_FAILED, (
        "refused while armed"
    )
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == 0
    before = running.sim.elapsed_s
    assert c.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == M.MAV_RESULT_ACCEPTED
    time.sleep(wall(0.5))
    assert running.sim.autopilot is None and running.vehicle.link.peer_count == 0
    time.sleep(wall(2.0))
    again = MavClient(f"tcp:127.0.0.1:{running.vehicle.endpoint.port}")
    try:
        hb = again.wait("HEARTBEAT")
        assert hb.custom_mode == modes.MANUAL and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        boot_s = again.wait("SYSTEM_TIME").time_boot_ms / 1000
        assert boot_s < running.sim.elapsed_s - before, (
            "a fresh boot: its clock started after the reboot"
        )
    finally:
        again.close()
