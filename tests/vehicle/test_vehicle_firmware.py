"""The same flight, through the vehicle service and the bus, on the twin (sim.vehicle) and on
the real firmware (ArduSub SITL, when ARDUSUB_SITL names its launcher): parameters read and
checked, arm, ALT_HOLD, 0 -> 5 m, a 90 degree turn, a surge, the GCS-loss failsafe (the surface
goes quiet as on a tether cut: the service stops its GCS traffic and ArduSub's own FS_GCS fires),
SURFACE, disarm.

One autopilot boot per module and autopilot (the tests run in order on it); every timing is in
vehicle time (the autopilot's uptime in telemetry, ``boot_time_s``), never wall time. SITL runs
at SPEEDUP=1 against the service on the wall clock, on its own INSTANCE, killed by its PID.
"""

from __future__ import annotations

import math
import os
import statistics
import threading

import pytest

from shared.messages.tether import SurfaceHeartbeat
from shared.messages.vehicle import (
    ArmRequest,
    HoldDepthRequest,
    HoldHeadingRequest,
    MoveRequest,
    ParamRequest,
    SetModeRequest,
    VehicleParams,
)
from shared.topics import topic
from tests.foundation.stack import wait_for
from tests.vehicle import sitl
from tests.vehicle.stack import SimStack, arm_when_ready

PARAMS = topic("vehicle/params")
TETHER = topic("vehicle/tether")
MAVLINK = topic("vehicle/mavlink")
SURFACE_HB = topic("teleop/{station}/heartbeat")
SITL_HOME = (-35.363261, 149.165230, 0.0)  # the launcher's default home: the origin we set
GCS_TIMEOUT_S = 3.0
# Vehicle-time limits. The twin is slower to depth than the firmware (issue 16: 12.3 s vs
# 6.0 s); until it is tuned to match (item 2) it gets its own bound.
LIMITS = {
    "twin": {"to_depth_s": 20.0, "turn_s": 10.0, "heading_band_deg": 3.0, "surge_m_s": 0.2},
    # the firmware overshoots a 90 degree turn by ~5 degrees and takes ~8 s to come back
    "sitl": {"to_depth_s": 10.0, "turn_s": 10.0, "heading_band_deg": 6.0, "surge_m_s": 0.2},
}
SERVICE = {
    "link_timeout_s": 5.0,
    "tether_policy": "hold",  # pairs with FS_GCS_ENABLE = 3 (depth hold)
    "origin_lat_deg": SITL_HOME[0],
    "origin_lon_deg": SITL_HOME[1],
    "origin_alt_m": SITL_HOME[2],
}


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class Surface:
    """A surface station's heartbeats (teleop/<station>/heartbeat at 2 Hz), cut at will."""

    def __init__(self, stack: SimStack) -> None:
        self.stack, self.on = stack, threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seq = 0
        while not self._stop.wait(0.5):
            if self.on.is_set():
                seq += 1
                self.stack.bus.publish(
                    SURFACE_HB, SurfaceHeartbeat(station="test", seq=seq), station="test"
                )

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)


class Flight:
    def __init__(self, kind: str, stack: SimStack, params: list[VehicleParams]) -> None:
        self.kind, self.stack, self.params = kind, stack, params
        self.limits = LIMITS[kind]
        self.surface = Surface(stack)
        self.tether: list = []
        self.gcs_sent_ns = 0  # the service's last HEARTBEAT or MANUAL_CONTROL (stamp)
        stack.bus.subscribe(TETHER, self.tether.append)
        stack.bus.subscribe(MAVLINK, self._on_packet)

    def _on_packet(self, p) -> None:
        if p.direction == "tx" and p.name in ("HEARTBEAT", "MANUAL_CONTROL"):
            self.gcs_sent_ns = max(self.gcs_sent_ns, p.stamp_ns)

    def vt(self) -> float:
        """Vehicle time now (the autopilot's uptime in the newest telemetry)."""
        return self.stack.until(lambda t: t.boot_time_s is not None, 10, "boot time").boot_time_s

    def window(self, since_s: float) -> list:
        return [t for t in list(self.stack.tm) if (t.boot_time_s or 0.0) >= since_s]

    def vsleep(self, seconds: float) -> None:
        end = self.vt() + seconds
        self.stack.until(
            lambda t: t.boot_time_s >= end, seconds * 5 + 30, f"{seconds} s of vehicle time"
        )

    def request(self, name: str, req, timeout: float = 60.0):
        return self.stack.request(name, req, timeout=timeout)

    def at_depth(self) -> None:
        """Armed in ALT_HOLD holding 5 m (what the later tests start from)."""
        tm = self.stack.last()
        if not tm.armed:
            arm_when_ready(self.stack, 60)
        self.request("set_mode", SetModeRequest(mode="ALT_HOLD"))
        if tm.depth_target_m != 5.0:
            self.request(
                "hold_depth",
                HoldDepthRequest(depth_m=5.0, wait=True, tolerance_m=0.15, timeout_s=30),
            )


@pytest.fixture(scope="module", params=["twin", "sitl"])
def flight(request, tmp_path_factory):
    kind = request.param
    folder = tmp_path_factory.mktemp(kind)
    autopilot = None
    if kind == "sitl":
        why = sitl.skip_reason()
        if why:
            pytest.skip(why)
        autopilot = sitl.Sitl(folder / "sitl")
        service = {**SERVICE, "mavlink": autopilot.endpoint, "reconnect_s": 0.2}
        twin = False
    else:
        service = dict(SERVICE)
        twin = True
    stack = None
    try:
        stack = SimStack(
            folder, speed=4.0, service=service, twin=twin, sim={"origin_delay_s": -1.0}
        )
        params: list[VehicleParams] = []
        stack.bus.subscribe(PARAMS, params.append)
        try:
            stack.until(
                lambda t: t.link == "connected" and t.depth_m is not None and t.attitude_valid,
                60,
                f"the vehicle service connected to the {kind}",
            )
        except BaseException:
            print(stack.log(), autopilot.tail() if autopilot else stack.log("sim.vehicle"))
            raise
        f = Flight(kind, stack, params)
        yield f
        f.surface.close()
    finally:
        if stack is not None:
            out = stack.close()
            if os.environ.get("SEAPICK_TEST_VERBOSE"):
                print(out, stack.log())
        if autopilot is not None:
            autopilot.close()
            assert not autopilot.alive()


def test_parameters_are_read_at_connect_and_the_failsafe_set_through_the_service(flight):
    got = wait_for(lambda: flight.params and flight.params[-1], 90, what="vehicle/params")
    p = got.params
    assert got.complete and len(p) == got.expected >= 4, f"{len(p)} of {got.expected}"
    assert p["FRAME_CONFIG"] == 1.0  # BlueROV2 vectored
    assert p.get("MAV_GCS_SYSID", p.get("SYSID_MYGCS")) == 255.0  # ours: MANUAL_CONTROL obeyed
    assert {"FS_GCS_ENABLE", "FS_GCS_TIMEOUT"} <= p.keys()
    for name, value in (("FS_GCS_ENABLE", 3.0), ("FS_GCS_TIMEOUT", GCS_TIMEOUT_S)):
        assert flight.request("param", ParamRequest(name=name, value=value)).value == value
        assert flight.request("param", ParamRequest(name=name)).value == value
    # every stream asked for, each confirmed by its own COMMAND_ACK
    wait_for(
        lambda: (
            (h := flight.stack.health.get("vehicle")) and h.counters.get("streams.confirmed") == 7
        ),
        10,
        what="7 streams confirmed in the vehicle's health",
    )


def test_arm_alt_hold_and_dive_0_to_5_m_held_within_15_cm(flight):
    arm_when_ready(flight.stack, 60)
    assert flight.stack.until(lambda t: t.armed, 10, "armed in HEARTBEAT").armed
    flight.request("set_mode", SetModeRequest(mode="ALT_HOLD"))
    assert flight.stack.until(lambda t: t.mode == "ALT_HOLD", 10, "ALT_HOLD").custom_mode == 2
    t0 = flight.vt()
    assert abs(flight.stack.last().depth_m) < 0.5
    flight.request(
        "hold_depth", HoldDepthRequest(depth_m=5.0, wait=True, tolerance_m=0.15, timeout_s=30)
    )
    flight.vsleep(5.0)
    samples = flight.window(t0)
    first = next(i for i, t in enumerate(samples) if abs(t.depth_m - 5.0) <= 0.15)
    reached = samples[first].boot_time_s - t0
    assert reached <= flight.limits["to_depth_s"], f"within 0.15 m of 5 m after {reached:.1f} s"
    held = [t.depth_m for t in samples[first:]]  # and it stays there: no overshoot, no bounce
    assert samples[-1].boot_time_s - samples[first].boot_time_s >= 4.0
    assert max(abs(d - 5.0) for d in held) <= 0.15, f"{min(held):.3f}..{max(held):.3f}"


def test_a_90_degree_heading_change(flight):
    flight.at_depth()
    start_heading = flight.stack.last().heading_rad
    target = (start_heading + math.pi / 2) % (2 * math.pi)
    t0 = flight.vt()
    flight.request("hold_heading", HoldHeadingRequest(heading_rad=target, wait=True, timeout_s=30))
    took = flight.vt() - t0
    assert took <= flight.limits["turn_s"], f"90 degrees in {took:.1f} s"
    t1 = flight.vt()
    flight.vsleep(3.0)
    errors = [abs(wrap(t.heading_rad - target)) for t in flight.window(t1)]
    limit = flight.limits["heading_band_deg"]
    assert math.degrees(max(errors)) <= limit, (
        f"heading error up to {math.degrees(max(errors)):.1f}"
    )
    assert all(abs(t.depth_m - 5.0) <= 0.15 for t in flight.window(t1))


def test_manual_surge_moves_the_vehicle_forward(flight):
    flight.at_depth()
    stack = flight.stack
    # LOCAL_POSITION_NED needs an EKF origin (the service sets one: SITL's own comes from GPS
    # only ~20 s after boot, a real ROV has none) and a position estimate: on SITL the EKF has
    # one once it fuses its simulated GPS, ~40 s after boot
    heading = stack.until(
        lambda t: t.local_position_valid, 90, "LOCAL_POSITION_NED (an EKF origin)"
    ).heading_rad
    health = stack.health["vehicle"]
    if flight.kind == "twin":  # started without an origin: the service set it
        assert health.counters.get("origin.sets", 0) >= 1, health.counters

    def forward(samples) -> float:
        return statistics.mean(
            t.velocity_ned_m_s[0] * math.cos(heading) + t.velocity_ned_m_s[1] * math.sin(heading)
            for t in samples
            if t.velocity_ned_m_s is not None
        )

    t0 = flight.vt()
    assert flight.request("move", MoveRequest(x=600, duration_s=5.0)).detail == "moved for 5 s"
    during = forward([t for t in flight.window(t0 + 3.0) if t.boot_time_s <= t0 + 5.0])
    assert during >= flight.limits["surge_m_s"], f"surge {during:.2f} m/s forward"


def test_gcs_loss_fires_ardusubs_own_failsafe(flight):
    """The surface goes quiet (a tether cut): the service stops HEARTBEAT and MANUAL_CONTROL,
    and ArduSub's FS_GCS fires FS_GCS_TIMEOUT of vehicle time after the last of them."""
    flight.at_depth()
    stack = flight.stack
    flight.surface.on.set()
    wait_for(lambda: flight.tether and flight.tether[-1].link == "linked", 20, what="tether linked")
    flight.vsleep(2.0)
    n_texts = len(stack.texts)
    flight.surface.on.clear()  # the cut
    stack.until(lambda t: "gcs" in t.failsafe, 60, "ArduSub's GCS failsafe")
    texts = [m for m in stack.texts[n_texts:] if "heartbeat lost" in m.text]
    assert texts, [m.text for m in stack.texts[n_texts:]]
    critical = stack.until(lambda t: t.system_status == "CRITICAL", 10, "HEARTBEAT: CRITICAL")
    assert critical.armed and critical.mode == "ALT_HOLD"  # FS_GCS_ENABLE 3: depth hold
    # when: the last GCS frame the service sent vs the text, both in vehicle time
    hb_stop = flight.gcs_sent_ns
    text_at = texts[0].stamp_ns
    boots = [(t.stamp_ns, t.boot_time_s) for t in list(stack.tm)]

    def vehicle_time(stamp_ns: int) -> float:
        return min(boots, key=lambda b: abs(b[0] - stamp_ns))[1]

    after = vehicle_time(text_at) - vehicle_time(hb_stop)
    assert GCS_TIMEOUT_S - 0.2 <= after <= GCS_TIMEOUT_S + 1.5, f"failsafe {after:.2f} s after"
    assert any(m.message == texts[0].text and m.name == "autopilot" for m in stack.logs), (
        "STATUSTEXT not on vehicle/log"
    )
    flight.surface.on.set()  # the tether is back: GCS traffic again, the failsafe clears
    stack.until(lambda t: "gcs" not in t.failsafe and t.system_status != "CRITICAL", 60, "clear")


def test_surface_and_disarm(flight):
    flight.at_depth()
    flight.request("set_mode", SetModeRequest(mode="SURFACE"))
    t0 = flight.vt()
    up = flight.stack.until(lambda t: t.depth_m < 0.3, 120, "the vehicle surfacing")
    assert up.boot_time_s - t0 <= 60
    flight.request("disarm", ArmRequest())
    assert not flight.stack.until(lambda t: not t.armed, 10, "disarmed in HEARTBEAT").armed
