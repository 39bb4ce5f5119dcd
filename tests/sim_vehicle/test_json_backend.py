"""sim.vehicle as SITL's JSON physics backend, without SITL: the packet codec, ArduSub's
vectored mixing through the twin's physics, the lockstep, and the UDP adapter on a real socket."""

from __future__ import annotations

import asyncio
import json
import math
import socket
from pathlib import Path

import pytest

from sim.vehicle import PARAMS
from sim.vehicle.json_backend import (
    MAGIC_16,
    VECTORED_FACTORS,
    JsonPhysics,
    PacketError,
    ServoPacket,
    decode_servos,
    encode_servos,
    encode_state,
    thruster_commands,
)
from sim.vehicle.json_link import JsonBackend, json_port, physics_from_config, sitl_arguments
from sim.vehicle.physics import BodyState, Hull
from sim.vehicle.simulator import uniform_environment

RATE = 1200
DT = 1.0 / RATE


def ardusub_pwm(forward=0.0, lateral=0.0, yaw=0.0, throttle=0.0, roll=0.0) -> list[int]:
    """What ArduSub's FRAME_CONFIG 1 writes on servos 1..16 for these demands (-1..1;
    throttle > 0 climbs): pwm = 1500 + 400 * clamp(sum of factor * demand)."""
    pwm = [0] * 16
    for i, (fr, ff, fl, fy, ft) in enumerate(VECTORED_FACTORS):
        out = fr * roll + ff * forward + fl * lateral + fy * yaw + ft * throttle
        pwm[i] = round(1500 + 400 * min(max(out, -1.0), 1.0))
    return pwm


def deep(current=(0.0, 0.0, 0.0)) -> JsonPhysics:
    return JsonPhysics(start=BodyState(down_m=5.0), environment=uniform_environment(current, 10.0))


def fly(ph: JsonPhysics, seconds: float, pwm: list[int], rate: int = RATE):
    state = None
    for _ in range(round(seconds * rate)):
        state = ph.step(pwm, 1.0 / rate)
    return state


def test_servo_packets_round_trip_and_bad_ones_say_what_is_wrong():
    pkt = ServoPacket(1200, 77, tuple(range(1100, 1116)))
    data = encode_servos(pkt)
    assert len(data) == 40 and int.from_bytes(data[:2], "little") == MAGIC_16
    assert decode_servos(data) == pkt
    wide = ServoPacket(400, 1, tuple([1500] * 32))
    assert decode_servos(encode_servos(wide)) == wide
    for bad, reason in [
        (b"\x1a", "shorter than its 8-byte header"),
        (b"\x00\x00" + data[2:], "magic 0: expected 18458 or 29569"),
        (data[:-2], "magic 18458 means 16 channels, 40 bytes"),
        (data[:2] + b"\x00\x00" + data[4:], "frame_rate 0"),
    ]:
        with pytest.raises(PacketError, match=reason):
            decode_servos(bad)


def test_the_reply_is_compact_json_with_what_sitl_reads():
    ph = deep()
    text = encode_state(ph.step(ardusub_pwm(), DT))
    assert text.endswith(b"\n") and b" " not in text, "ArduPilot's parser is positional"
    reply = json.loads(text)
    assert set(reply) == {"timestamp", "imu", "position", "velocity", "quaternion", "rng_1"}
    assert set(reply["imu"]) == {"gyro", "accel_body"}
    assert reply["timestamp"] == pytest.approx(DT)


def test_at_rest_the_imu_feels_gravity_and_the_rangefinder_sees_the_seabed():
    ph = JsonPhysics(environment=uniform_environment((0.0, 0.0, 0.0), 10.0))  # afloat
    state = fly(ph, 20.0, ardusub_pwm())
    assert state.accel_body_m_s2 == pytest.approx((0.0, 0.0, -9.80665), abs=0.01)
    assert state.gyro_rad_s == (0.0, 0.0, 0.0) and state.quaternion == (1.0, 0.0, 0.0, 0.0)
    # 0.15 m deep (afloat), the echosounder 0.15 m below base_link: 9.7 m of water under it
    assert state.rangefinder_m == pytest.approx(10.0 - ph.physics.state.down_m - 0.15)
    assert state.rangefinder_m == pytest.approx(9.7, abs=0.02)


def test_time_is_the_sum_of_the_steps_exactly():
    ph = deep()
    fly(ph, 10.0, ardusub_pwm())
    assert ph.t == 10.0 and ph.steps == 12_000
    ph.step(ardusub_pwm(), 1.0 / 400)
    assert ph.t == pytest.approx(10.0025, abs=1e-12)
    with pytest.raises(ValueError, match="expected 0 < dt"):
        ph.step(ardusub_pwm(), 0.0)


@pytest.mark.parametrize(
    ("demand", "axis", "sign"),
    [
        ({"forward": 0.5}, "north", 1),
        ({"forward": -0.5}, "north", -1),
        ({"lateral": 0.5}, "east", 1),
        ({"yaw": 0.2}, "yaw", 1),
        ({"throttle": -0.5}, "down", 1),
        ({"throttle": 0.5}, "down", -1),
    ],
)
def test_ardusub_s_vectored_mixing_moves_the_twin_as_asked(demand, axis, sign):
    # A symmetric hull (no reverse-thrust deficit, no centre-of-pressure offset, neutral) so
    # that only the mixing geometry shows: each demand moves one axis and no other.
    hull = Hull(buoyancy_n=0.0, thrust_reverse_n=Hull.thrust_forward_n, cop_offset_m=0.0)
    ph = JsonPhysics(hull, BodyState(down_m=5.0), uniform_environment((0.0, 0.0, 0.0), 10.0))
    fly(ph, 4.0, ardusub_pwm(**demand), rate=200)
    s = ph.physics.state
    moved = {"north": s.north_m, "east": s.east_m, "down": s.down_m - 5.0, "yaw": s.yaw_rad}
    assert sign * moved[axis] > 0.4, (demand, moved)
    for name, value in moved.items():
        if name != axis:
            assert abs(value) < 0.01, f"{demand} also moved {name}: {moved}"


def test_neutral_and_unset_channels_give_no_thrust():
    assert thruster_commands([1500] * 16) == [0.0] * 6
    assert thruster_commands([0] * 16) == [0.0] * 6  # SITL's channels that nothing drives
    assert thruster_commands([1900, 1100, 2500, 900, 1700, 1300]) == pytest.approx(
        [-1.0, 1.0, 0.0, 0.0, -0.5, 0.5]
    )


def test_accelerating_forward_shows_in_the_imu_and_the_current_carries_it():
    ph = deep()
    state = fly(ph, 0.1, ardusub_pwm(forward=1.0))
    assert state.accel_body_m_s2[0] > 1.0 and abs(state.accel_body_m_s2[1]) < 1e-6
    drifting = deep(current=(0.0, 0.3, 0.0))
    fly(drifting, 30.0, ardusub_pwm(), rate=200)
    s = drifting.physics.state
    assert s.east_m > 5.0 and abs(s.north_m) < 0.5
    assert s.velocity_ned()[1] == pytest.approx(0.3, abs=0.02)


def test_the_config_builds_the_twin_s_hull_world_and_start():
    config = PARAMS.load(
        {"depth_m": 12.0, "start_depth_m": 2.0, "start_heading_deg": 90.0, "buoyancy_n": -2.0},
        "test",
    )
    ph = physics_from_config(config)
    s = ph.physics.state
    assert ph.physics.hull.buoyancy_n == -2.0 and s.down_m == 2.0
    assert s.yaw_rad == pytest.approx(math.pi / 2)
    assert ph.physics.seabed_depth_m == 12.0
    assert json_port(5) == 9052
    with pytest.raises(ValueError, match="instance -1"):
        json_port(-1)


def test_sitl_arguments_name_its_own_sub_parm_then_ours(tmp_path):
    (tmp_path / "run").write_text("#!/bin/sh\n")
    with pytest.raises(FileNotFoundError, match="no sub.parm next to the SITL launcher"):
        sitl_arguments(tmp_path / "run")
    (tmp_path / "sub.parm").write_text("")
    args = sitl_arguments(tmp_path / "run")
    assert args[0] == "--defaults" and args[1].startswith(str(tmp_path / "sub.parm") + ",")
    assert "RNGFND1_TYPE 100" in Path(args[1].split(",")[1]).read_text()


def test_the_udp_backend_answers_each_packet_once_and_drops_garbage():
    async def main():
        ph = deep()
        backend = JsonBackend(ph, port=0)
        await backend.start()
        port = backend.transport.get_extra_info("sockname")[1]
        sitl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sitl.setblocking(False)
        loop = asyncio.get_running_loop()

        async def ask(data: bytes) -> bytes | None:
            sitl.sendto(data, ("127.0.0.1", port))
            try:
                return await asyncio.wait_for(loop.sock_recv(sitl, 4096), 2.0)
            except TimeoutError:
                return None

        try:
            first = await ask(encode_servos(ServoPacket(RATE, 1, tuple(ardusub_pwm()))))
            again = await ask(encode_servos(ServoPacket(RATE, 1, tuple(ardusub_pwm()))))
            assert first == again and ph.steps == 1, "a re-sent frame is answered, not re-run"
            second = json.loads(await ask(encode_servos(ServoPacket(RATE, 2, (1500,) * 16))))
            assert second["timestamp"] == pytest.approx(2 * DT) and ph.steps == 2
            assert await ask(b"hello") is None
            assert backend.counters == {"packets": 2, "resent": 1, "bad": 1}
            assert backend.peer == ("127.0.0.1", sitl.getsockname()[1])
        finally:
            sitl.close()
            backend.close()

    asyncio.run(main())
