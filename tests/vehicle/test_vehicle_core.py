"""VehicleCore without I/O: what it sends, when, and what it refuses (nothing sent)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle.core import CoreSettings, Refused, VehicleCore, pose_transforms
from services.vehicle.motion import Axes
from tests.vehicle.mav import ALT_HOLD, MANUAL, SURFACE, Autopilot

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE


class Rig:
    """The core, a simulated clock and an autopilot that only reports what the test says."""

    def __init__(self, **settings) -> None:
        self.core = VehicleCore(CoreSettings(**settings))
        self.ap = Autopilot()
        self.now = 0.0
        self.sent: list = []
        self.armed, self.mode = False, MANUAL
        self._next = {"hb": 0.0, "sup": 0.0, "man": 0.0}

    def rx(self, msg):
        out = self.core.receive(msg, self.now)
        self.sent += self.core.take_outbox()
        return out

    def connect(self, armed: bool = False, mode: int = MANUAL) -> None:
        self.armed, self.mode = armed, mode
        self.rx(self.ap.heartbeat(armed, mode))

    def run(self, seconds: float, heartbeats: bool = True, each=None) -> None:
        end = self.now + seconds
        while self.now < end - 1e-9:
            self.now = round(self.now + 0.01, 6)
            if heartbeats and self.now >= self._next["hb"]:
                self._next["hb"] = self.now + 1.0
                self.rx(self.ap.heartbeat(self.armed, self.mode))
            if self.now >= self._next["sup"] - 1e-9:
                self._next["sup"] = self.now + 0.05
                self.core.supervise(self.now)
            if self.now >= self._next["man"] - 1e-9:
                self._next["man"] = self.now + 0.04
                self.core.manual_tick(self.now)
            if each is not None:
                each(self)
            self.sent += self.core.take_outbox()

    def take(self, name: str) -> list:
        out = [m for m in self.sent if m.get_type() == name]
        self.sent = [m for m in self.sent if m.get_type() != name]
        return out


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.connect()
    r.sent.clear()
    return r


def test_arm_sends_one_command_and_settles_on_the_ack(rig):
    ticket = rig.core.arm(True, False, rig.now)
    rig.sent += rig.core.take_outbox()
    (cmd,) = rig.take("COMMAND_LONG")
    assert (cmd.command, cmd.param1, cmd.param2, cmd.target_system, cmd.target_component) == (
        ARM,
        1.0,
        0.0,
        1,
        1,
    )
    rig.rx(rig.ap.ack(ARM, 0))
    assert ticket.outcome.verdict == "accepted" and rig.core.state.armed


def test_arm_refused_with_the_autopilots_reason(rig):
    ticket = rig.core.arm(True, False, rig.now)
    rig.rx(rig.ap.text("PreArm: Depth sensor not healthy"))
    rig.rx(rig.ap.ack(ARM, mavlink.MAV_RESULT_FAILED))
    assert ticket.outcome.verdict == "rejected"
    assert (
        "MAV_RESULT_FAILED" in ticket.outcome.detail
        and "Depth sensor not healthy" in ticket.outcome.detail
    )


def test_set_mode_confirmed_by_heartbeat_and_unknown_mode_sends_nothing(rig):
    with pytest.raises(Refused, match="unknown mode 'DIVE'"):
        rig.core.set_mode("DIVE", rig.now)
    assert rig.core.take_outbox() == []
    ticket = rig.core.set_mode("alt_hold", rig.now)
    (cmd,) = [m for m in rig.core.take_outbox() if m.get_type() == "COMMAND_LONG"]
    assert (cmd.command, cmd.param1, cmd.param2) == (SET_MODE, 1.0, 2.0)
    rig.mode = ALT_HOLD
    rig.rx(rig.ap.heartbeat(False, ALT_HOLD))
    assert ticket.outcome.verdict == "accepted" and rig.core.state.mode == "ALT_HOLD"


def test_unanswered_command_is_resent_then_times_out(rig):
    ticket = rig.core.set_mode("SURFACE", rig.now)
    rig.run(3.5)
    sent = [m for m in rig.take("COMMAND_LONG") if m.command == SET_MODE]
    assert [m.confirmation for m in sent] == [0, 1, 2]
    assert ticket.outcome.verdict == "timeout"


def test_link_lost_rejects_commands_in_flight_and_new_ones(rig):
    ticket = rig.core.set_mode("SURFACE", rig.now)
    rig.run(3.2, heartbeats=False)
    assert ticket.outcome.verdict == "rejected" and "autopilot link lost" in ticket.outcome.detail
    with pytest.raises(Refused, match=r"autopilot link lost \(no HEARTBEAT for 3\.\d s\)"):
        rig.core.arm(True, False, rig.now)
    assert rig.core.telemetry(rig.now, 0).link == "lost"
    rig.rx(rig.ap.heartbeat())
    rig.core.supervise(rig.now)
    assert rig.core.telemetry(rig.now, 0).link == "connected"


def _intervals(r) -> list[tuple[float, float]]:
    return [(m.param1, m.param2) for m in r.take("COMMAND_LONG") if m.command == 511]


def test_streams_are_asked_one_at_a_time_each_confirmed_and_again_after_a_reboot():
    streams = ((30, 20.0), (33, 20.0), (29, 2.0))
    r = Rig(streams=streams)
    r.connect()
    assert _intervals(r) == [(30.0, 50_000.0)]  # one in flight: an ACK names only the command
    r.rx(r.ap.ack(511, 0))
    assert _intervals(r) == [(33.0, 50_000.0)]  # the next at once on the ACK
    r.run(2.5)  # unanswered: resent every second
    assert _intervals(r) == [(33.0, 50_000.0)] * 2
    r.rx(r.ap.ack(511, mavlink.MAV_RESULT_DENIED))
    assert _intervals(r) == [(29.0, 500_000.0)]
    assert (
        r.core.take_notes()[-1]
        == "the autopilot refused to stream GLOBAL_POSITION_INT (MAV_RESULT_DENIED)"
    )
    r.rx(r.ap.ack(511, 0))
    r.run(3.0)
    assert _intervals(r) == [] and r.core.streams.confirmed == {30, 29}
    assert r.core.stream_refusals == 1
    r.rx(r.ap.attitude(0.0, boot_ms=600_000))
    r.rx(r.ap.attitude(0.0, boot_ms=500))  # rebooted: everything afresh
    assert _intervals(r) == [(30.0, 50_000.0)] and r.core.streams.confirmed == set()
    assert r.core.take_notes()[-1].startswith("the autopilot restarted")


def test_a_stream_never_acknowledged_is_given_up_with_a_note_and_the_rest_still_asked():
    r = Rig(streams=((30, 20.0), (33, 20.0)))
    r.connect()
    r.run(5.5)
    assert _intervals(r) == [(30.0, 50_000.0)] * 5 + [(33.0, 50_000.0)]
    assert any(
        "never answered SET_MESSAGE_INTERVAL for ATTITUDE (5 requests)" in n
        for n in r.core.take_notes()
    )


def test_all_parameters_are_read_at_connect_missing_ones_asked_by_index_then_published_once():
    r = Rig()
    r.connect()
    assert len(r.take("PARAM_REQUEST_LIST")) == 1
    names = ["FRAME_CONFIG", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "MAV_GCS_SYSID"]
    for i, name in enumerate(names):
        if i != 2:  # index 2 is lost on the way
            r.rx(r.ap.parsed(mavlink.MAVLink_param_value_message(name.encode(), i + 1.0, 9, 4, i)))
    r.run(2.0)
    (again,) = r.take("PARAM_REQUEST_READ")
    assert again.param_index == 2 and r.core.param_list.take_result() is None
    r.rx(r.ap.parsed(mavlink.MAVLink_param_value_message(b"FS_GCS_TIMEOUT", 3.0, 9, 4, 2)))
    values, expected, complete = r.core.param_list.take_result()
    assert complete and expected == 4 and values["FS_GCS_TIMEOUT"] == 3.0 and len(values) == 4
    r.run(5.0)
    assert r.core.param_list.take_result() is None and not r.take("PARAM_REQUEST_LIST")


def test_the_ekf_origin_is_asked_for_then_set_when_the_vehicle_has_none():
    from services.vehicle.origin import EkfOrigin

    r = Rig(ekf_origin=EkfOrigin(lat_deg=-35.5, lon_deg=149.25, alt_m=2.0, wait_s=3.0))
    r.connect()
    asks = [m for m in r.take("COMMAND_LONG") if m.command == mavlink.MAV_CMD_REQUEST_MESSAGE]
    assert [m.param1 for m in asks] == [49.0] and not r.take("SET_GPS_GLOBAL_ORIGIN")
    r.run(4.5)
    (origin,) = r.take("SET_GPS_GLOBAL_ORIGIN")
    assert (origin.latitude, origin.longitude, origin.altitude) == (
        -355_000_000,
        1_492_500_000,
        2000,
    )
    r.rx(
        r.ap.parsed(mavlink.MAVLink_gps_global_origin_message(-355_000_000, 1_492_500_000, 2000, 0))
    )
    r.run(6.0)
    assert not r.take("SET_GPS_GLOBAL_ORIGIN") and r.core.origin.known


def test_an_autopilot_with_an_origin_keeps_it():
    from services.vehicle.origin import EkfOrigin

    r = Rig(ekf_origin=EkfOrigin(wait_s=3.0))
    r.connect()
    r.rx(r.ap.parsed(mavlink.MAVLink_gps_global_origin_message(10, 20, 30, 0)))
    r.run(8.0)
    assert not r.take("SET_GPS_GLOBAL_ORIGIN") and r.core.origin.reported == (1e-6, 2e-6, 0.03)


def test_gcs_heartbeat_follows_vehicle_time_when_it_runs_ahead_of_the_service_clock():
    r = Rig()
    r.connect()
    assert r.core.heartbeat_due(r.now)
    r.core.heartbeat(r.now)
    assert not r.core.heartbeat_due(r.now + 0.5)
    assert r.core.heartbeat_due(r.now + 1.0)  # by the service clock
    r.rx(r.ap.attitude(0.0, boot_ms=10_000))
    r.core.heartbeat(r.now)
    r.rx(r.ap.attitude(0.0, boot_ms=10_500))
    assert not r.core.heartbeat_due(r.now)
    r.rx(r.ap.attitude(0.0, boot_ms=11_000))  # a lockstep SITL at 5x: 1 s of its time passed
    assert r.core.heartbeat_due(r.now)


def test_hold_depth_needs_armed_alt_hold_and_a_sane_depth(rig):
    for depth in (float("nan"), float("inf"), -1.0, 51.0):
        with pytest.raises(Refused, match="depth_m must be a number in 0..50 m"):
            rig.core.hold_depth(depth, rig.now)
    with pytest.raises(Refused, match="hold_depth needs the vehicle armed"):
        rig.core.hold_depth(5.0, rig.now)
    rig.connect(armed=True, mode=MANUAL)
    with pytest.raises(Refused, match="hold_depth needs ALT_HOLD mode \\(the mode is MANUAL\\)"):
        rig.core.hold_depth(5.0, rig.now)
    assert [m for m in rig.core.take_outbox() if m.get_type() != "COMMAND_LONG"] == []


def test_depth_target_is_streamed_at_4_hz_until_released(rig):
    rig.connect(armed=True, mode=ALT_HOLD)
    ticket = rig.core.hold_depth(5.0, rig.now)
    assert ticket.outcome.verdict == "accepted"
    first = [m for m in rig.core.take_outbox() if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]
    assert len(first) == 1 and first[0].alt == -5.0  # on the wire at once, not at the next tick
    rig.run(10.0)
    targets = rig.take("SET_POSITION_TARGET_GLOBAL_INT")
    assert 39 <= len(targets) <= 41 and all(m.alt == -5.0 for m in targets)
    assert rig.core.telemetry(rig.now, 0).depth_target_m == 5.0
    assert rig.core.release(True, True, True) == "released depth"
    rig.run(2.0)
    assert rig.take("SET_POSITION_TARGET_GLOBAL_INT") == []


def test_hold_depth_wait_answers_when_settled_or_times_out(rig):
    rig.connect(armed=True, mode=ALT_HOLD)
    depth = {"m": 0.0}
    ticket = rig.core.hold_depth(5.0, rig.now, wait=True, tolerance_m=0.1, timeout_s=20.0)

    def dive(r):  # the vehicle descends at 1 m/s to the target
        depth["m"] = min(5.02, depth["m"] + 0.01)
        r.core.receive(r.ap.depth(depth["m"]), r.now)

    rig.run(8.0, each=dive)
    assert (
        ticket.outcome.verdict == "accepted"
        and "reached 5.00 m (depth 5.02 m)" in ticket.outcome.detail
    )
    stuck = rig.core.hold_depth(8.0, rig.now, wait=True, timeout_s=3.0)
    rig.run(3.5, each=lambda r: r.core.receive(r.ap.depth(5.0), r.now))
    assert stuck.outcome.verdict == "timeout" and "the hold stays" in stuck.outcome.detail
    assert rig.core.holds.depth is not None


def test_a_mode_change_ends_the_holds_and_their_waiters(rig):
    rig.connect(armed=True, mode=ALT_HOLD)
    rig.rx(rig.ap.attitude(0.0))
    waiting = rig.core.hold_depth(5.0, rig.now, wait=True)
    rig.core.hold_heading(1.0, rig.now)
    rig.core.take_outbox()
    rig.connect(armed=True, mode=SURFACE)  # e.g. the leak failsafe surfaced it
    assert (
        waiting.outcome.verdict == "rejected"
        and "the mode changed to SURFACE" in waiting.outcome.detail
    )
    assert rig.core.holds.depth is None and rig.core.holds.heading is None
    rig.run(2.0)
    assert (
        rig.take("SET_POSITION_TARGET_GLOBAL_INT") == [] and rig.take("SET_ATTITUDE_TARGET") == []
    )


def test_heading_target_resent_within_its_expiry(rig):
    rig.connect(armed=True, mode=ALT_HOLD)
    rig.core.hold_heading(-math.pi / 2, rig.now)
    rig.run(10.0)
    sent = rig.take("SET_ATTITUDE_TARGET")
    assert 20 <= len(sent) <= 22
    w, _, _, z = sent[0].q
    assert (2 * math.atan2(z, w)) % (2 * math.pi) == pytest.approx(3 * math.pi / 2)
    assert rig.core.telemetry(rig.now, 0).heading_target_rad == pytest.approx(3 * math.pi / 2)


def test_hold_altitude_follows_the_seabed(rig):
    rig.connect(armed=True, mode=ALT_HOLD)
    with pytest.raises(Refused, match="needs a valid downward rangefinder"):
        rig.core.hold_altitude(0.5, rig.now)
    rig.rx(rig.ap.depth(2.0))
    rig.rx(rig.ap.distance(800))  # seabed at 10 m
    rig.core.hold_altitude(0.5, rig.now)
    assert rig.core.holds.depth.depth_m == pytest.approx(9.5)
    rig.run(
        10.0,
        each=lambda r: (
            r.core.receive(r.ap.depth(2.0), r.now),
            r.core.receive(r.ap.distance(900), r.now),
        ),
    )  # the seabed drops to 11 m
    assert rig.core.holds.depth.depth_m == pytest.approx(10.5, abs=0.02)
    assert rig.take("SET_POSITION_TARGET_GLOBAL_INT")[-1].alt == pytest.approx(-10.5, abs=0.02)


def test_manual_control_at_25_hz_neutral_when_the_pilot_input_is_stale(rig):
    rig.core.on_pilot(Axes(300, 0, 500, 0), rig.now)
    rig.run(2.0)
    sent = rig.take("MANUAL_CONTROL")
    assert 49 <= len(sent) <= 51
    live = [m for m in sent if m.x == 300]
    assert 11 <= len(live) <= 12  # 0.45 s of input (manual_timeout_s): neutral within 0.5 s
    assert all((m.x, m.y, m.z, m.r) == (0, 0, 500, 0) for m in sent[len(live) :])


def test_active_policy_sends_only_while_moving_and_off_refuses_motion():
    r = Rig(manual_control="active")
    r.connect(armed=True)
    r.run(1.0)
    assert r.take("MANUAL_CONTROL") == []
    ticket = r.core.move(Axes(400, 0, 500, 0), 1.0, r.now)
    r.run(2.0)
    sent = r.take("MANUAL_CONTROL")
    assert ticket.outcome.verdict == "accepted" and ticket.outcome.detail == "moved for 1 s"
    assert 24 <= sum(m.x == 400 for m in sent) <= 26 and sent[-1].x == 0 and len(sent) <= 40
    off = Rig(manual_control="off")
    off.connect(armed=True)
    with pytest.raises(Refused, match="manual_control = off"):
        off.core.move(Axes(400, 0, 500, 0), 1.0, off.now)


def test_the_pilot_preempts_a_move_and_a_new_move_replaces_the_old(rig):
    rig.connect(armed=True)
    first = rig.core.move(Axes(400, 0, 500, 0), 10.0, rig.now)
    second = rig.core.move(Axes(0, 300, 500, 0), 10.0, rig.now)
    assert first.outcome.verdict == "rejected" and "replaced by a new move" in first.outcome.detail
    rig.run(0.5)
    rig.core.on_pilot(Axes(0, 0, 500, 20), rig.now)  # within the deadband: no preemption
    rig.run(0.2)
    assert second.outcome is None
    rig.core.on_pilot(Axes(-500, 0, 500, 0), rig.now, "teleop")
    rig.run(0.1)
    assert (
        second.outcome.verdict == "rejected"
        and "pilot's manual input (teleop)" in second.outcome.detail
    )
    assert rig.take("MANUAL_CONTROL")[-1].x == -500


def test_move_refusals(rig):
    with pytest.raises(Refused, match="move needs the vehicle armed"):
        rig.core.move(Axes(100, 0, 500, 0), 1.0, rig.now)
    rig.connect(armed=True, mode=ALT_HOLD)
    rig.core.hold_heading(0.0, rig.now)
    with pytest.raises(Refused, match="release the heading first"):
        rig.core.move(Axes(0, 0, 500, 300), 1.0, rig.now)
    rig.connect(armed=False, mode=ALT_HOLD)
    rig.run(0.1)


def test_disarm_stops_a_move(rig):
    rig.connect(armed=True)
    ticket = rig.core.move(Axes(400, 0, 500, 0), 10.0, rig.now)
    rig.run(0.3)
    rig.connect(armed=False)
    rig.run(0.1)
    assert ticket.outcome.verdict == "rejected" and "disarmed" in ticket.outcome.detail
    assert rig.take("MANUAL_CONTROL")[-1].x == 0


def test_goto_preconditions(rig):
    rig.connect(armed=True, mode=ALT_HOLD)
    rig.rx(rig.ap.attitude(0.0))
    with pytest.raises(Refused, match="needs the local position .*never received"):
        rig.core.goto(1.0, 1.0, 0.2, 60.0, False, rig.now)
    rig.rx(rig.ap.local(0.0, 0.0))
    with pytest.raises(Refused, match="beyond goto_max_distance_m"):
        rig.core.goto(500.0, 0.0, 0.2, 60.0, False, rig.now)
    with pytest.raises(Refused, match="finite"):
        rig.core.goto(float("nan"), 0.0, 0.2, 60.0, False, rig.now)
    rig.connect(armed=True, mode=MANUAL)
    with pytest.raises(Refused, match="goto needs ALT_HOLD"):
        rig.core.goto(1.0, 0.0, 0.2, 60.0, False, rig.now)


def test_goto_reaches_a_point_on_a_simple_plant_and_reports_lost_position(rig):
    """A damped point mass with the ArduSub stick->thrust scale, heading east, in a current."""
    rig.connect(armed=True, mode=ALT_HOLD)
    yaw = math.pi / 2
    s = {"n": 0.0, "e": 0.0, "vn": 0.0, "ve": 0.0}
    rig.rx(rig.ap.attitude(yaw))
    rig.rx(rig.ap.local(0.0, 0.0))
    ticket = rig.core.goto(4.0, -3.0, 0.25, 60.0, False, rig.now)

    def plant(r):
        mc = r.core.motion.sent
        fx, fy = mc.x / 1000 * 0.5 * 40.0, mc.y / 1000 * 0.5 * 40.0  # N in the body frame
        fn, fe = math.cos(yaw) * fx - math.sin(yaw) * fy, math.sin(yaw) * fx + math.cos(yaw) * fy
        for k, f in (("n", fn), ("e", fe)):
            v = s["v" + k]
            s["v" + k] += 0.01 * (f - 30.0 * (v - 0.05) * abs(v - 0.05) - 8.0 * (v - 0.05)) / 15.0
            s[k] += 0.01 * s["v" + k]
        if round(r.now * 100) % 5 == 0:
            r.core.receive(r.ap.local(s["n"], s["e"], 5.0, s["vn"], s["ve"]), r.now)
            r.core.receive(r.ap.attitude(yaw), r.now)

    rig.run(60.0, each=lambda r: ticket.outcome is None and plant(r))
    assert ticket.outcome is not None and ticket.outcome.verdict == "accepted", ticket.outcome
    assert math.hypot(s["n"] - 4.0, s["e"] + 3.0) <= 0.3
    rig.rx(rig.ap.local(s["n"], s["e"]))
    rig.rx(rig.ap.attitude(yaw))
    lost = rig.core.goto(0.0, 0.0, 0.25, 60.0, False, rig.now)
    rig.run(2.5)  # no more LOCAL_POSITION_NED
    assert lost.outcome.verdict == "rejected" and "lost the local position" in lost.outcome.detail


def test_param_read_and_pose_transform(rig):
    with pytest.raises(Refused, match="bad parameter name"):
        rig.core.param("BAD NAME!", None, rig.now)
    ticket = rig.core.param("fs_gcs_enable", None, rig.now)
    (req,) = [m for m in rig.core.take_outbox() if m.get_type() == "PARAM_REQUEST_READ"]
    assert req.param_id == "FS_GCS_ENABLE"
    rig.rx(rig.ap.param("FS_GCS_ENABLE", 2.0))
    assert ticket.outcome.value == 2.0
    rig.rx(rig.ap.attitude(math.pi / 2))
    rig.rx(rig.ap.depth(3.0))
    rig.rx(rig.ap.local(1.0, 2.0, 2.9))
    tf = pose_transforms(rig.core.telemetry(rig.now, 5)).transforms[0]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("ned", "base_link")
    assert (tf.translation.x, tf.translation.y, tf.translation.z) == (1.0, 2.0, 3.0)
    assert tf.rotation.z == pytest.approx(math.sin(math.pi / 4)) and tf.rotation.w == pytest.approx(
        math.cos(math.pi / 4)
    )


def test_the_pilot_climbing_or_yawing_takes_the_axis_from_its_hold(rig):
    rig.connect(armed=True, mode=ALT_HOLD)
    rig.core.hold_depth(5.0, rig.now)
    rig.core.hold_heading(1.0, rig.now)
    waiting = rig.core.hold_heading(1.0, rig.now, wait=True)
    rig.core.on_pilot(Axes(0, 0, 520, 30), rig.now)  # inside the deadband
    assert rig.core.holds.depth is not None and rig.core.holds.heading is not None
    rig.core.on_pilot(Axes(0, 0, 500, 400), rig.now)
    assert rig.core.holds.heading is None and rig.core.holds.depth is not None
    assert waiting.outcome.verdict == "rejected" and "the pilot is yawing" in waiting.outcome.detail
    rig.core.on_pilot(Axes(0, 0, 800, 0), rig.now)
    assert rig.core.holds.depth is None
    assert rig.core.take_notes()[-1] == "depth hold released: the pilot is climbing"


def test_a_reboot_is_an_uptime_going_back_by_half_a_second_or_at_all_across_a_link_loss():
    from services.vehicle.state import REBOOT_BACKSTEP_MS, LinkMonitor

    link = LinkMonitor(timeout_s=3.0)
    link.on_heartbeat(0.0)
    link.update(0.0)
    assert not link.on_boot_time(5_000)
    assert not link.on_boot_time(5_000 - REBOOT_BACKSTEP_MS + 100)  # a late datagram
    assert link.on_boot_time(1_000) and link.reboots == 1  # far back: rebooted
    assert not link.on_boot_time(1_200)
    assert link.update(10.0) == "lost"  # silence, then an autopilot that booted again lately
    assert link.on_boot_time(900) and link.reboots == 2
    assert not link.on_boot_time(800)  # after the first uptime heard: only by the margin


def test_the_goto_can_invert_a_quadratic_thrust_curve():
    """With thrust_expo 2 the stick is chosen so that a thrust ~ stick^2 is the force asked
    for (linear in the errors); with 1 (the default) the stick is the request itself."""
    from services.vehicle.goto import GotoController, GotoGains

    def stick(expo: float, speed_error: float) -> int:
        gains = GotoGains(thrust_expo=expo, ki_per_m=0.0)  # P on the velocity only
        ctl = GotoController(0.0, 100.0, 0.1, gains)  # far east: wants max speed east
        x, y = ctl.step((0.0, 0.0), (0.0, gains.max_speed_m_s - speed_error), 0.0, 0.05)
        assert x == 0
        return y

    for error in (0.02, 0.1, 0.3):
        asked = 1500.0 * error  # goto_kv x the velocity error: MANUAL_CONTROL units of force
        assert stick(1.0, error) == round(asked)
        assert (stick(2.0, error) / 1000.0) ** 2 * 1000.0 == pytest.approx(asked, rel=0.01)
    assert stick(2.0, 1.0) == 1000  # saturated either way
