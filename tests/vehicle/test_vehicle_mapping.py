"""The MAVLink <-> seapick table: real frames in, state and events out; outbound fields."""

from __future__ import annotations

import math

import msgspec
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle import ardusub, mapping
from services.vehicle.state import VehicleState
from shared.messages import decode, encode
from shared.messages.vehicle import VehicleTelemetry
from sim.vehicle import modes
from tests.vehicle.mav import ALT_HOLD, Autopilot


@pytest.fixture
def ap() -> Autopilot:
    return Autopilot()


def feed(state: VehicleState, msg, now: float = 10.0):
    return mapping.decode(state, msg, now, 1, 1)


def test_mode_table_matches_ardusub_mode_h():
    assert ardusub.MODES == {
        "STABILIZE": 0,
        "ACRO": 1,
        "ALT_HOLD": 2,
        "AUTO": 3,
        "GUIDED": 4,
        "CIRCLE": 7,
        "SURFACE": 9,
        "POSHOLD": 16,
        "MANUAL": 19,
        "MOTOR_DETECT": 20,
        "SURFTRAK": 21,
    }
    assert modes.MODES is ardusub.MODES  # the simulated autopilot speaks the same numbers
    assert (modes.ALT_HOLD, modes.SURFTRAK, modes.MANUAL) == (2, 21, 19)
    assert ardusub.mode_number("alt_hold") == 2
    assert ardusub.mode_name(21) == "SURFTRAK" and ardusub.mode_name(99) == "MODE_99"
    with pytest.raises(ValueError, match="unknown mode 'FLY'.*MANUAL"):
        ardusub.mode_number("FLY")


def test_heartbeat_sets_armed_mode_status_and_link(ap):
    st = VehicleState()
    assert isinstance(
        feed(st, ap.heartbeat(armed=True, mode=ALT_HOLD, status=4)), mapping.Heartbeat
    )
    assert st.armed and st.mode == "ALT_HOLD" and st.system_status == 4
    assert st.link.update(10.5) == "connected"
    assert st.link.update(13.6) == "lost" and "no HEARTBEAT for 3.6 s" in st.link.reason(13.6)


def test_only_the_autopilots_heartbeat_counts():
    st = VehicleState()
    gcs = Autopilot(sysid=255, compid=190)
    companion = Autopilot(sysid=1, compid=194)
    camera = companion.parsed(
        mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0x80, 0, 4, 3
        )
    )
    assert feed(st, gcs.heartbeat(armed=True)) is None
    assert feed(st, camera) is None
    assert not st.armed and st.link.last_heartbeat is None


def test_depth_attitude_local_position_and_rangefinder(ap):
    st = VehicleState()
    feed(st, ap.depth(5.25))
    feed(st, ap.attitude(-math.pi / 2, roll=0.01))
    feed(st, ap.local(3.0, -2.0, 5.2, vx=0.3))
    feed(st, ap.distance(480))
    tm = st.telemetry(10.2, 1)
    assert tm.depth_m == pytest.approx(5.25)
    assert tm.heading_rad == pytest.approx(3 * math.pi / 2) and tm.roll_rad == pytest.approx(0.01)
    assert tm.local_position_valid and tm.position_ned_m == pytest.approx((3.0, -2.0, 5.2))
    assert tm.velocity_ned_m_s[0] == pytest.approx(0.3)
    assert tm.altitude_valid and tm.altitude_m == pytest.approx(4.8)
    assert tm.seabed_depth_m == pytest.approx(10.05)
    stale = st.telemetry(12.5, 2)
    assert stale.depth_m is None and not stale.altitude_valid and not stale.local_position_valid
    assert stale.local_position_age_s == pytest.approx(2.5) and stale.heading_rad is None


def test_rangefinder_out_of_range_forward_sensor_and_bad_quality_are_not_altitude(ap):
    st = VehicleState()
    feed(st, ap.distance(9000))  # beyond max_distance
    assert st.altitude_m(10.0) is None
    feed(st, ap.distance(300, orientation=0))  # forward-looking: ignored
    assert st.altitude_m(10.0) is None
    feed(st, ap.distance(300, quality=1))
    assert st.altitude_m(10.0) is None
    feed(st, ap.distance(300, quality=90))
    assert st.altitude_m(10.0) == pytest.approx(3.0)


def test_bar30_pressure_depth(ap):
    st = VehicleState(surface_pressure_pa=101325.0, water_density_kg_m3=1025.0)
    p = 101325.0 + 1025.0 * 9.80665 * 4.0
    feed(st, ap.parsed(mavlink.MAVLink_scaled_pressure2_message(1000, p / 100.0, 0.0, 1234)))
    assert st.pressure_depth_m(10.0) == pytest.approx(4.0, abs=1e-3)
    assert st.depth_m(10.0) == pytest.approx(4.0, abs=1e-3)  # no EKF depth: the Bar30's
    assert st.telemetry(10.0, 0).water_temperature_c == pytest.approx(12.34)


def test_battery_from_sys_status_and_unknowns(ap):
    st = VehicleState()
    feed(
        st,
        ap.parsed(
            mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 15800, 1234, 77, 0, 0, 0, 0, 0, 0)
        ),
    )
    tm = st.telemetry(10.0, 0)
    assert (tm.battery_voltage_v, tm.battery_current_a, tm.battery_remaining_pct) == (
        15.8,
        12.34,
        77,
    )
    feed(
        st,
        ap.parsed(mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0)),
    )
    tm = st.telemetry(10.0, 0)
    assert (tm.battery_voltage_v, tm.battery_current_a, tm.battery_remaining_pct) == (
        None,
        None,
        None,
    )


def test_leak_failsafe_from_statustext_and_critical_state(ap):
    st = VehicleState()
    feed(st, ap.heartbeat(armed=True, status=4), now=1.0)
    event = feed(st, ap.text("Leak Detected"), now=2.0)
    assert event == mapping.Text(2, "Leak Detected")
    assert st.failsafes.leak(2.1) and st.failsafes.active(2.1) == ["leak"]
    feed(st, ap.heartbeat(armed=True, status=5), now=3.0)  # CRITICAL while wet
    assert st.telemetry(10.0, 0).leak and st.telemetry(10.0, 0).failsafe == ["leak"]
    feed(st, ap.heartbeat(armed=True, status=4), now=30.0)  # resolved
    assert not st.failsafes.leak(30.0) and st.failsafes.active(30.0) == []


def test_gcs_failsafe_text_and_unknown_critical(ap):
    st = VehicleState()
    feed(st, ap.heartbeat(status=5), now=1.0)
    assert st.failsafes.active(1.0) == ["unknown"]
    feed(st, ap.text("MYGCS: 255, heartbeat lost", severity=4), now=1.5)
    assert st.failsafes.active(1.6) == ["gcs"]


def test_leak_bit_in_sys_status_extended_health(ap):
    st = VehicleState()
    leak = mavlink.MAV_SYS_STATUS_SENSOR_LEAK
    ext = mavlink.MAV_SYS_STATUS_EXTENSION_USED
    feed(
        st,
        ap.parsed(
            mavlink.MAVLink_sys_status_message(
                ext, ext, ext, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0, leak, leak, 0
            )
        ),
    )
    assert st.failsafes.leak(10.0) and "leak" in st.failsafes.active(10.0)


def test_multipart_statustext_is_joined(ap):
    st = VehicleState()
    first = "A" * 50
    msg1 = ap.parsed(mavlink.MAVLink_statustext_message(4, first.encode(), 7, 0))
    msg2 = ap.parsed(mavlink.MAVLink_statustext_message(4, b"tail", 7, 1))
    assert feed(st, msg1) is None
    assert feed(st, msg2) == mapping.Text(4, first + "tail")


def test_reboot_detected_when_uptime_goes_back(ap):
    st = VehicleState()
    assert feed(st, ap.attitude(0.0, boot_ms=600_000)) is None
    assert isinstance(feed(st, ap.attitude(0.0, boot_ms=900)), mapping.Rebooted)
    assert st.link.reboots == 1


def test_acks_for_another_gcs_and_other_systems_are_ignored(ap):
    st = VehicleState()
    assert feed(st, ap.ack(400, 0, target_system=200)) is None
    assert feed(st, Autopilot(sysid=2).ack(400, 0)) is None
    assert feed(st, ap.ack(400, 4)) == mapping.Ack(400, 4)


def test_telemetry_never_carries_nan_and_round_trips(ap):
    st = VehicleState()
    feed(st, ap.parsed(mavlink.MAVLink_attitude_message(1, float("nan"), 0.0, 0.0, 0.0, 0.0, 0.0)))
    feed(
        st,
        ap.parsed(
            mavlink.MAVLink_local_position_ned_message(1, float("inf"), 0.0, 0.0, 0.0, 0.0, 0.0)
        ),
    )
    tm = st.telemetry(10.0, 123)
    assert not tm.attitude_valid and tm.position_ned_m is None
    back = decode(encode(tm), VehicleTelemetry)
    assert back == tm and msgspec.json.encode(tm).count(b"NaN") == 0


def test_outbound_depth_target_uses_only_z_in_metres_negative_down():
    msg = mapping.depth_target(1, 1, 5.0)
    assert msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"
    assert msg.alt == -5.0 and msg.target_system == 1
    assert not msg.type_mask & mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
    for bit in ("X", "Y", "VX", "VY", "VZ", "AX", "AY", "AZ", "YAW", "YAW_RATE"):
        assert msg.type_mask & getattr(mavlink, f"POSITION_TARGET_TYPEMASK_{bit}_IGNORE"), bit


def test_outbound_attitude_target_ignores_throttle_and_encodes_heading():
    msg = mapping.attitude_target(1, 1, math.pi / 2)
    assert msg.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
    w, x, y, z = msg.q
    assert (x, y) == (0.0, 0.0)
    assert 2 * math.atan2(z, w) == pytest.approx(math.pi / 2)


def test_outbound_manual_control_commands_and_intervals():
    mc = mapping.manual_control(1, 100, -200, 500, 0)
    assert (mc.target, mc.x, mc.y, mc.z, mc.r, mc.buttons) == (1, 100, -200, 500, 0, 0)
    cl = mapping.command_long(1, 1, mavlink.MAV_CMD_DO_SET_MODE, (1.0, 2.0), confirmation=257)
    assert (cl.command, cl.param1, cl.param2, cl.param7, cl.confirmation) == (176, 1.0, 2.0, 0.0, 1)
    mi = mapping.message_interval(1, 1, mavlink.MAVLINK_MSG_ID_ATTITUDE, 20.0)
    assert (mi.command, mi.param1, mi.param2) == (511, 30.0, 50_000.0)
    hb = mapping.gcs_heartbeat()
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID)


def test_depth_is_from_the_ekf_origin_once_known_not_from_a_home_that_moved(ap):
    """ArduSub holds depth targets in the EKF origin's frame and moves home to where it arms
    (once it has a position): relative_alt is then off by the depth it armed at (6 cm in a
    dive with the firmware, whose depth hold never "reached" its target)."""

    def position(alt_mm: int, rel_mm: int, boot_ms: int):
        msg = mavlink.MAVLink_global_position_int_message(
            boot_ms, 388700000, 1216000000, alt_mm, rel_mm, 0, 0, 0, 0xFFFF
        )
        return ap.parsed(msg)

    st = VehicleState()
    feed(st, position(0, -9680, 1000))  # no origin yet: relative_alt is all there is
    assert st.depth_ekf_m == pytest.approx(9.68)
    origin = mavlink.MAVLink_gps_global_origin_message(388700000, 1216000000, 0)
    assert isinstance(feed(st, ap.parsed(origin)), mapping.Origin)
    feed(st, position(-9740, -9680, 2000))  # home set 6 cm below the origin at arming
    assert st.depth_ekf_m == pytest.approx(9.74) and st.depth_m(10.0) == pytest.approx(9.74)
    # a restarted autopilot has no origin: relative_alt again, until the origin is set anew
    assert isinstance(feed(st, position(0, -1000, 500)), mapping.Rebooted)
    assert st.origin_alt_m is None and st.depth_ekf_m == pytest.approx(1.0)
