"""MAVLink 2 signing between the vehicle service (a real process on a real bus) and the twin
(in-process, on real TCP): with one key the service arms the vehicle through the bus while a
raw unsigned pymavlink client's arm is ignored (no COMMAND_ACK, still disarmed); with another
key the service drops all the autopilot says, counts it in health and never connects; a bad
key file is refused with one line. Optionally the same against ArduSub SITL (ARDUSUB_SITL)."""

from __future__ import annotations

import pytest

from shared.bus import CommandRejected
from shared.messages import Health
from shared.messages.vehicle import ArmRequest, VehicleTelemetry
from shared.runtime.launchfile import free_port
from shared.security.mavlink_signing import new_key, setup_signing_message, write_key
from shared.topics import topic
from tests.foundation.stack import spawn_component, stop, wait_for
from tests.sim_vehicle.helpers import MavClient, RunningSim
from tests.sim_vehicle.signing import M, arms_acked, probe, ready, sign, unsigned_arm
from tests.vehicle.test_vehicle_service import Observer as ServiceObserver

ARM_CMD = topic("vehicle/cmd/arm")


class Observer(ServiceObserver):
    def telemetry(self, pred, what: str, timeout: float = 60.0) -> VehicleTelemetry:
        return wait_for(lambda: self.tm and pred(self.tm[-1]) and self.tm[-1], timeout, what=what)

    def vehicle_health(self, pred, what: str, timeout: float = 60.0) -> Health:
        return wait_for(
            lambda: (h := self.health.get("vehicle")) is not None and pred(h) and h,
            timeout,
            what=what,
        )


@pytest.fixture
def twin(tmp_path):
    """A keyed twin on tcpin (real time: the service's heartbeats are wall-clock here)."""
    key = new_key()
    key_file = write_key(tmp_path / "twin.key", key)
    port = free_port()
    running = RunningSim(
        f"tcpin:127.0.0.1:{port}", speed=1.0, mavlink_signing_key_file=str(key_file)
    )
    yield running, key, key_file, f"tcp:127.0.0.1:{port}"
    running.close()


@pytest.fixture
def vehicle_service(router, child_env):
    procs = []

    def start(**config):
        proc = spawn_component("services.vehicle", "vehicle", router, child_env, config)
        procs.append(proc)
        return proc

    yield start
    for p in procs:
        stop(p)


def test_signed_service_arms_and_an_unsigned_client_is_ignored(twin, vehicle_service, bus_factory):
    running, key, key_file, endpoint = twin
    ready(running)
    raw = MavClient(endpoint)
    try:
        unsigned_arm(raw)
        sign(raw, key, link_id=7)  # the probe after it is signed, so it is answered
        probe(raw)
        assert arms_acked(raw) == 0
        assert not running.sim.autopilot.armed
        assert running.vehicle.gcs.counters["rx_signing_rejected"] >= 1
    finally:
        raw.close()

    obs = Observer(bus_factory("observer"))
    vehicle_service(mavlink=endpoint, mavlink_signing_key_file=str(key_file), mavlink_link_id=1)
    obs.telemetry(lambda t: t.link == "connected", "the signed service connected")
    reply = obs.bus.request(ARM_CMD, ArmRequest(), timeout=30.0)
    assert reply is not None
    obs.telemetry(lambda t: t.armed, "armed telemetry")
    assert running.sim.autopilot.armed
    h = obs.vehicle_health(lambda h: "mavlink.signing.rejected" in h.counters, "signing counters")
    assert h.counters["mavlink.signing.rejected"] == 0


def test_a_service_with_another_key_rejects_the_autopilot(
    twin, vehicle_service, bus_factory, tmp_path
):
    running, _key, _key_file, endpoint = twin
    other = write_key(tmp_path / "other.key", new_key())
    obs = Observer(bus_factory("observer"))
    vehicle_service(mavlink=endpoint, mavlink_signing_key_file=str(other))
    h = obs.vehicle_health(
        lambda h: h.counters.get("mavlink.signing.rejected", 0) > 0 and "signing" in h.last_error,
        "rejected frames in health",
    )
    assert h.counters.get("mavlink.signing.bad_signatures", 0) > 0
    assert obs.telemetry(lambda t: True, "telemetry").link != "connected"
    with pytest.raises(CommandRejected):
        obs.bus.request(ARM_CMD, ArmRequest(), timeout=30.0)
    assert not running.sim.autopilot.armed
    # and the twin drops what the service sends
    wait_for(
        lambda: running.vehicle.gcs.counters["rx_signing_rejected"] > 0, 30, what="twin rejects"
    )


@pytest.mark.parametrize(
    "content, reason",
    [
        (None, "missing"),
        (b"abc\n", "64 hex digits"),
        (b"zz" * 32 + b"\n", "not hex"),
        (b"00" * 32 + b"\n", "all-zero"),
    ],
)
def test_a_bad_key_file_is_refused_with_one_line(vehicle_service, tmp_path, content, reason):
    path = tmp_path / "bad.key"
    if content is not None:
        path.write_bytes(content)
        path.chmod(0o600)
    proc = vehicle_service(mavlink="tcp:127.0.0.1:9", mavlink_signing_key_file=str(path))
    proc.wait(60)
    out = proc.stdout.read().decode()
    assert proc.returncode != 0
    assert "mavlink_signing_key_file" in out and reason in out, out
    assert "Traceback" not in out, out


def test_on_the_firmware_after_setup_signing(vehicle_service, bus_factory, tmp_path):
    """ArduSub SITL: SETUP_SIGNING on serial0 (which the firmware trusts, signed or not), then
    an unsigned arm on serial1 is ignored and the keyed service on serial2 arms it."""
    from tests.vehicle import sitl

    why = sitl.skip_reason()
    if why is not None:
        pytest.skip(why)
    key = new_key()
    key_file = write_key(tmp_path / "sitl.key", key)
    autopilot = sitl.Sitl(tmp_path / "sitl")
    console = raw = None
    try:
        console = MavClient(f"tcp:127.0.0.1:{autopilot.port}")  # serial0: SITL boots on it
        console.heartbeats(1.0)
        console.wait("HEARTBEAT", timeout=120.0, after=0)
        sign(console, None)  # MAVLink 2 now: SETUP_SIGNING exists only there
        console.mav.send(setup_signing_message(key, 1, 1))
        raw = MavClient(f"tcp:127.0.0.1:{autopilot.port + 2}")  # serial1
        raw.wait("HEARTBEAT", timeout=60.0, after=0)
        unsigned_arm(raw)
        sign(raw, key, link_id=9)
        probe(raw)
        assert arms_acked(raw) == 0
        assert not raw.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED

        obs = Observer(bus_factory("observer"))
        vehicle_service(
            mavlink=f"tcp:127.0.0.1:{autopilot.port + 3}",  # serial2
            mavlink_signing_key_file=str(key_file),
            mavlink_link_id=2,
        )
        obs.telemetry(lambda t: t.link == "connected", "the signed service on SITL", 120.0)
        wait_for(lambda: _try_arm(obs.bus), 120.0, interval=1.0, what="arming (pre-arm checks)")
        obs.telemetry(lambda t: t.armed, "armed telemetry from SITL", 60.0)
        h = obs.vehicle_health(lambda h: "mavlink.signing.rejected" in h.counters, "counters")
        assert h.counters["mavlink.signing.rejected"] == 0
    except BaseException:
        print(autopilot.tail())
        raise
    finally:
        for c in (raw, console):
            if c is not None:
                c.close()
        autopilot.close()


def _try_arm(bus) -> bool:
    try:
        bus.request(ARM_CMD, ArmRequest(), timeout=10.0)
    except CommandRejected:
        return False
    return True
