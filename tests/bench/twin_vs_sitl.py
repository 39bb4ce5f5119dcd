"""Twin vs firmware: the same scripted manoeuvres, flown with pymavlink, on seapick's ArduSub
twin (``seapick sim vehicle --mavlink tcpin:...``, standalone, 1x) and on the real ArduSub SITL
(``INSTANCE=N SPEEDUP=1 $ARDUSUB_SITL``), side by side (issue 16 item 2).

How to run (from the repository root; ~3 min of wall time, most of it real-time flying)::

    .venv/bin/python tests/bench/twin_vs_sitl.py                    # twin only
    ARDUSUB_SITL=../shared/ardusub/run .venv/bin/python tests/bench/twin_vs_sitl.py
    ... --json                                                      # the figures as JSON

What it measures, all in vehicle time (the autopilot's time_boot_ms, never wall time):
- the streams each autopilot sends unasked (Hz over 10 s after boot), the rates in flight (after
  SET_MESSAGE_INTERVAL asks GLOBAL_POSITION_INT 10 Hz, ATTITUDE 20 Hz, VFR_HUD 10 Hz of both)
  and when each message is first seen;
- arm (retried every 1 s until the pre-arm checks pass), ALT_HOLD, then a depth target of 5 m
  streamed at 4 Hz: time until the depth stays within +/-0.15 m (settling time), time to 4.5 m,
  the overshoot and the band (max error) over the 5 s held;
- a 90 degree heading change (SET_ATTITUDE_TARGET at 2 Hz): settling time to within 3 degrees,
  the mean yaw rate from 10 % to 90 % of the turn and the peak rate (ATTITUDE.yawspeed);
- manual surge, MANUAL_CONTROL x=500 at 25 Hz for 5 s: the horizontal speed over the last 1 s
  (GLOBAL_POSITION_INT vx/vy, VFR_HUD groundspeed if those stay zero), the peak, and the true
  speed from positions (SITL's SIMSTATE, the twin's GLOBAL_POSITION_INT lat/lon);
- GCS loss: every GCS message stops (a tether cut); time from the last GCS heartbeat until the
  firmware's FS_GCS fires (HEARTBEAT system_status CRITICAL or disarmed, or a STATUSTEXT).
Each row prints twin | SITL | ratio (twin / SITL) and whether it is within 25 %. The SITL
instance is the first free one from --instance (default 20); SITL is stopped by its PID.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pymavlink import mavutil  # noqa: E402

from services.vehicle import mapping  # noqa: E402
from shared.runtime.launchfile import free_port  # noqa: E402
from sim.vehicle.json_link import defaults_arguments  # noqa: E402
from tests.foundation.stack import REPO, stop  # noqa: E402
from tests.sim_vehicle.sitl_json import free_instance  # noqa: E402

mavlink = mavutil.mavlink
ALT_HOLD = 2
TARGET_DEPTH_M, BAND_M, HOLD_S = 5.0, 0.15, 5.0
YAW_DEG, YAW_BAND_DEG, YAW_HOLD_S = 90.0, 3.0, 2.0
SURGE_X, SURGE_S = 500, 5.0
RATE_WINDOW_S = 10.0
TOLERANCE = 0.25
FLIGHT_RATES_HZ = {"GLOBAL_POSITION_INT": 10.0, "ATTITUDE": 20.0, "VFR_HUD": 10.0}
REPLIES = {"COMMAND_ACK", "PARAM_VALUE", "MESSAGE_INTERVAL"}  # not streams
FAILSAFE_TEXTS = ("failsafe", "heartbeat lost")


class Timeout(Exception):
    pass


class Gcs:
    """A pymavlink GCS (sysid 255) that keeps the autopilot's clock: ``t`` is the newest
    time_boot_ms seen, in s. Periodic senders run on that clock (before the first stamp, on the
    wall clock), so a 1 Hz heartbeat is 1 Hz of vehicle time."""

    def __init__(self, mav: Any, wall_limit_s: float) -> None:
        self.mav = mav
        self.wall_limit_s = wall_limit_s
        self.t: float | None = None
        self.seen: list[tuple[float, str]] = []  # (vehicle s, message type)
        self.first: dict[str, float] = {}
        self.depth: list[tuple[float, float]] = []
        self.yaw: list[tuple[float, float, float]] = []  # (t, yaw rad, yaw rate rad/s)
        self.speed: list[tuple[float, float]] = []
        self.ground: list[tuple[float, float]] = []  # VFR_HUD groundspeed
        # (t, lat, lon in deg): SIMSTATE (SITL's true position) or GLOBAL_POSITION_INT
        self.truth: list[tuple[float, float, float]] = []
        self.fixes: list[tuple[float, float, float]] = []
        self.events: list[tuple[float, str]] = []  # failsafe-like events
        self.texts: list[tuple[float, str]] = []
        self.state: dict[str, Any] = {}
        self.senders: dict[str, tuple[float, Callable[[], None], float]] = {}
        self.last_heartbeat_t: float | None = None
        self._early: list[Any] = []
        self.every("heartbeat", 1.0, self._heartbeat)

    # -- sending -----------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        self.mav.mav.send(msg)

    def _heartbeat(self) -> None:
        self.send(mapping.gcs_heartbeat())
        self.last_heartbeat_t = self.t

    def every(self, name: str, period_s: float, fn: Callable[[], None]) -> None:
        self.senders[name] = (period_s, fn, -math.inf)

    def quiet(self, *names: str) -> None:
        for name in names or list(self.senders):
            self.senders.pop(name, None)

    def _run_senders(self) -> None:
        now = self.t if self.t is not None else time.monotonic()
        for name, (period, fn, last) in list(self.senders.items()):
            if now - last >= period or now < last:
                self.senders[name] = (period, fn, now)
                fn()

    # -- receiving ---------------------------------------------------------------------------
    def pump(self, until: Callable[[], bool], vehicle_s: float, what: str) -> None:
        """Read and send until ``until()``; Timeout after ``vehicle_s`` of vehicle time (or the
        wall limit: a stalled autopilot)."""
        start = self.t
        wall_s = max(self.wall_limit_s, 3 * vehicle_s)
        deadline = time.monotonic() + wall_s
        while not until():
            if start is None:
                start = self.t
            if start is not None and self.t is not None and self.t - start > vehicle_s:
                raise Timeout(f"{what}: not within {vehicle_s:g} s of vehicle time")
            if time.monotonic() > deadline:
                raise Timeout(f"{what}: not within {wall_s:.0f} s of wall time")
            self._run_senders()
            msg = self.mav.recv_match(blocking=True, timeout=0.01)
            while msg is not None:
                self._note(msg)
                msg = self.mav.recv_match(blocking=False)

    def sleep(self, vehicle_s: float) -> None:
        end = (self.t or 0.0) + vehicle_s
        self.pump(lambda: self.t is not None and self.t >= end, vehicle_s + 5, "waiting")

    def _note(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA" or msg.get_srcSystem() != 1:
            return
        stamp = getattr(msg, "time_boot_ms", None)
        if stamp is not None and stamp > 0:
            self.t = max(self.t or 0.0, stamp / 1000.0)
        if self.t is None:  # before the first stamp: noted with it
            self._early.append(msg)
            return
        early, self._early = self._early, []
        for m in early:
            self._note(m)
        t = self.t
        if kind not in REPLIES:
            self.seen.append((t, kind))
            self.first.setdefault(kind, t)
        st = self.state
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if st.get("armed") and not armed:
                self.events.append((t, "disarmed"))
            if msg.system_status == mavlink.MAV_STATE_CRITICAL and st.get("status") != 5:
                self.events.append((t, "system_status CRITICAL"))
            st.update(armed=armed, mode=msg.custom_mode, status=msg.system_status)
        elif kind == "GLOBAL_POSITION_INT":
            self.depth.append((t, -msg.relative_alt / 1000.0))
            self.speed.append((t, math.hypot(msg.vx, msg.vy) / 100.0))
            if msg.lat or msg.lon:
                self.fixes.append((t, msg.lat / 1e7, msg.lon / 1e7))
        elif kind == "SIMSTATE":
            self.truth.append((t, msg.lat / 1e7, msg.lng / 1e7))
        elif kind == "ATTITUDE":
            self.yaw.append((t, msg.yaw, msg.yawspeed))
        elif kind == "VFR_HUD":
            self.ground.append((t, msg.groundspeed))
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.texts.append((t, text))
            if any(k in text.lower() for k in FAILSAFE_TEXTS):
                self.events.append((t, f"STATUSTEXT {text!r}"))
        elif kind == "PARAM_VALUE":
            st[f"param {msg.param_id}"] = msg.param_value
        elif kind == "COMMAND_ACK":
            st[f"ack {msg.command}"] = msg.result


# -- the manoeuvres ------------------------------------------------------------------------
def settled(samples: list[tuple[float, float]], target: float, band: float, hold_s: float):
    """(start of the final in-band stretch, max |error| in it) once it has lasted hold_s."""
    start, worst = None, 0.0
    for t, v in samples:
        err = abs(v - target)
        if err > band:
            start, worst = None, 0.0
        else:
            start = t if start is None else start
            worst = max(worst, err)
    if start is not None and samples and samples[-1][0] - start >= hold_s:
        return start, worst
    return None


def mean_since(samples: list[tuple[float, float]], t0: float) -> float | None:
    values = [v for t, v in samples if t >= t0]
    return sum(values) / len(values) if values else None


def speed_between(fixes: list[tuple[float, float, float]], t0: float, t1: float) -> float | None:
    """Mean horizontal speed (m/s) from the first to the last position in [t0, t1]."""
    inside = [f for f in fixes if t0 <= f[0] <= t1]
    if len(inside) < 2 or inside[-1][0] - inside[0][0] < 0.5 * (t1 - t0):
        return None
    (ta, la, oa), (tb, lb, ob) = inside[0], inside[-1]
    north = math.radians(lb - la) * 6378137.0
    east = math.radians(ob - oa) * 6378137.0 * math.cos(math.radians(la))
    return math.hypot(north, east) / (tb - ta)


def ask(gcs: Gcs, key: str, send: Callable[[], None], what: str, vehicle_s: float = 10.0) -> Any:
    """Send every 1 s of vehicle time until ``gcs.state[key]`` appears; its value."""
    gcs.state.pop(key, None)
    gcs.every("ask", 1.0, send)
    try:
        gcs.pump(lambda: key in gcs.state, vehicle_s, what)
    finally:
        gcs.quiet("ask")
    return gcs.state[key]


def rates(gcs: Gcs, t0: float, t1: float) -> dict[str, float]:
    counts: dict[str, int] = {}
    for t, kind in gcs.seen:
        if t0 <= t < t1:
            counts[kind] = counts.get(kind, 0) + 1
    return {k: n / (t1 - t0) for k, n in sorted(counts.items())}


def fly(gcs: Gcs, out: dict[str, Any]) -> None:
    """The script; fills ``out`` as it goes (a phase that times out ends the flight)."""
    gcs.pump(lambda: gcs.t is not None and "armed" in gcs.state, 120, "the first HEARTBEAT")
    t0 = gcs.t + 2.0
    gcs.pump(lambda: gcs.t >= t0 + RATE_WINDOW_S, RATE_WINDOW_S + 5, "the default streams")
    out["streams at boot"] = rates(gcs, t0, t0 + RATE_WINDOW_S)

    for name in ("FS_GCS_ENABLE", "FS_GCS_TIMEOUT"):
        out[name] = ask(
            gcs, f"param {name}", lambda n=name: gcs.send(mapping.param_request_read(1, 1, n)), name
        )
    if out["FS_GCS_ENABLE"] == 0:  # the failsafe must be on to time it (2: disarm)
        gcs.send(mapping.param_set(1, 1, "FS_GCS_ENABLE", 2))
    for name, hz in FLIGHT_RATES_HZ.items():
        msgid = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        send = lambda m=msgid, r=hz: gcs.send(mapping.message_interval(1, 1, m, r))  # noqa: E731
        ask(gcs, f"ack {mavlink.MAV_CMD_SET_MESSAGE_INTERVAL}", send, f"{name} interval")

    arm = mapping.command_long(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
    gcs.every("arm", 1.0, lambda: gcs.send(arm))
    gcs.pump(lambda: gcs.state.get("armed"), 120, "arming")
    gcs.quiet("arm")
    out["armed at (s after boot)"] = gcs.t
    flight_t0 = gcs.t
    gcs.every("mode", 1.0, lambda: gcs.send(mavlink.MAVLink_set_mode_message(1, 1, ALT_HOLD)))
    gcs.pump(lambda: gcs.state.get("mode") == ALT_HOLD, 10, "ALT_HOLD")
    gcs.quiet("mode")

    # 0 -> 5 m
    gcs.every("depth", 0.25, lambda: gcs.send(mapping.depth_target(1, 1, TARGET_DEPTH_M)))
    t_dive, n0 = gcs.t, len(gcs.depth)
    dive = lambda: gcs.depth[n0:]  # noqa: E731
    gcs.pump(lambda: settled(dive(), TARGET_DEPTH_M, BAND_M, HOLD_S), 60, "5 m held")
    start, band = settled(dive(), TARGET_DEPTH_M, BAND_M, HOLD_S)
    out["time to depth, +/-0.15 m (s)"] = start - t_dive
    out["time to 4.5 m (s)"] = next(t for t, d in dive() if d >= 4.5) - t_dive
    out["overshoot (m)"] = max(0.0, max(d for _, d in dive()) - TARGET_DEPTH_M)
    out["depth band held (m)"] = band

    # 90 degrees
    yaw0 = gcs.yaw[-1][1]
    goal = yaw0 + math.radians(YAW_DEG)
    gcs.every("attitude", 0.5, lambda: gcs.send(mapping.attitude_target(1, 1, goal)))
    t_yaw, n0 = gcs.t, len(gcs.yaw)

    def turned() -> list[tuple[float, float]]:
        return [(t, math.degrees(math.remainder(y - yaw0, math.tau))) for t, y, _ in gcs.yaw[n0:]]

    gcs.pump(lambda: settled(turned(), YAW_DEG, YAW_BAND_DEG, YAW_HOLD_S), 30, "90 deg")
    start, _ = settled(turned(), YAW_DEG, YAW_BAND_DEG, YAW_HOLD_S)
    out["yaw 90 deg, +/-3 deg (s)"] = start - t_yaw
    t10 = next(t for t, a in turned() if a >= 0.1 * YAW_DEG)
    t90 = next(t for t, a in turned() if a >= 0.9 * YAW_DEG)
    out["yaw rate 10-90 % (deg/s)"] = 0.8 * YAW_DEG / max(t90 - t10, 1e-3)
    out["peak yaw rate (deg/s)"] = max(abs(math.degrees(r)) for _, _, r in gcs.yaw[n0:])

    # surge
    stick = mapping.manual_control(1, SURGE_X, 0, 500, 0)
    gcs.every("stick", 0.04, lambda: gcs.send(stick))
    t_surge, n_gpi, n_hud = gcs.t, len(gcs.speed), len(gcs.ground)
    gcs.pump(lambda: gcs.t >= t_surge + SURGE_S, SURGE_S + 5, "surge")
    gcs.quiet("stick")
    speed, ground = gcs.speed[n_gpi:], gcs.ground[n_hud:]
    if not any(v > 0 for _, v in speed):  # no velocity in GLOBAL_POSITION_INT (no EKF origin)
        speed = ground
        out["surge speed source"] = "VFR_HUD"
    out["surge speed, last 1 s (m/s)"] = mean_since(speed, t_surge + SURGE_S - 1.0)
    out["peak surge speed (m/s)"] = max((v for _, v in speed), default=None)
    out["VFR_HUD groundspeed, last 1 s (m/s)"] = mean_since(ground, t_surge + SURGE_S - 1.0)
    # The vehicle's own speed from positions: SITL's truth (SIMSTATE) where there is one,
    # else the autopilot's position (the twin's: dead-reckoned from its DVL)
    fixes = gcs.truth or gcs.fixes
    out["true surge speed source"] = "SIMSTATE" if gcs.truth else "GLOBAL_POSITION_INT lat/lon"
    out["true surge speed, last 1 s (m/s)"] = speed_between(
        fixes, t_surge + SURGE_S - 1.0, t_surge + SURGE_S
    )
    gcs.sleep(1.0)
    out["streams in flight"] = rates(gcs, flight_t0, gcs.t)

    # GCS loss: everything stops, as on a tether cut
    gcs.quiet()
    last_hb, n_ev = gcs.last_heartbeat_t, len(gcs.events)
    gcs.pump(lambda: len(gcs.events) > n_ev, 60, "the GCS failsafe")
    t_fs, what = gcs.events[n_ev]
    out["GCS failsafe after (s)"] = t_fs - last_hb
    out["GCS failsafe seen as"] = what


# -- the two autopilots --------------------------------------------------------------------
def connect(port: int, proc: subprocess.Popen, wall_s: float) -> Any:
    import socket

    deadline = time.monotonic() + wall_s
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), 1.0).close()
            break
        except OSError:
            if proc.poll() is not None:
                raise RuntimeError(f"the autopilot exited with status {proc.returncode}") from None
            if time.monotonic() > deadline:
                raise RuntimeError(f"nothing listens on tcp {port} after {wall_s:g} s") from None
            time.sleep(0.2)
    return mavutil.mavlink_connection(
        f"tcp:127.0.0.1:{port}", source_system=255, source_component=190
    )


def measure(proc: subprocess.Popen, port: int, wall_limit_s: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    mav = None
    try:
        mav = connect(port, proc, 120.0)
        gcs = Gcs(mav, wall_limit_s)
        try:
            fly(gcs, out)
        except Timeout as exc:
            out["error"] = str(exc)
        out["first seen (s after boot)"] = dict(sorted(gcs.first.items()))
        out["texts"] = [f"{t:7.2f} {text}" for t, text in gcs.texts]
    except RuntimeError as exc:
        out["error"] = str(exc)
    finally:
        if mav is not None:
            mav.close()
        stop(proc)
    return out


def run_twin(workdir: Path, wall_limit_s: float) -> dict[str, Any]:
    port = free_port()
    cmd = [sys.executable, "-m", "shared.cli", "sim", "vehicle"]
    cmd += ["--mavlink", f"tcpin:127.0.0.1:{port}", "--speed", "1", "--quiet"]
    cmd += ["--current", "0", "--seabed", "20"]
    log = (workdir / "twin.out").open("w")
    proc = subprocess.Popen(
        cmd, cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)), stdout=log, stderr=log
    )
    return measure(proc, port, wall_limit_s)


def run_sitl(
    launcher: str, first: int, workdir: Path, wall_limit_s: float, external_nav: bool = True
) -> dict[str, Any]:
    """SITL on its own vectored physics; with ``external_nav`` (the default) also its
    external-navigation device, as the twin's DVL: a position and velocity for the EKF."""
    instance = free_instance(first)
    env = dict(os.environ, INSTANCE=str(instance), SPEEDUP="1", TMPDIR=str(workdir))
    env.pop("MODEL", None)
    args = [launcher, *(defaults_arguments(launcher, external_nav=True) if external_nav else [])]
    log = (workdir / "sitl.out").open("w")
    proc = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT)
    out = measure(proc, 5760 + 10 * instance, wall_limit_s)
    out["instance"] = instance
    return out


# -- the table -----------------------------------------------------------------------------
ROWS = (
    "time to depth, +/-0.15 m (s)",
    "time to 4.5 m (s)",
    "overshoot (m)",
    "depth band held (m)",
    "yaw 90 deg, +/-3 deg (s)",
    "yaw rate 10-90 % (deg/s)",
    "peak yaw rate (deg/s)",
    "surge speed, last 1 s (m/s)",
    "peak surge speed (m/s)",
    "VFR_HUD groundspeed, last 1 s (m/s)",
    "true surge speed, last 1 s (m/s)",
    "GCS failsafe after (s)",
)


def _fmt(v: Any) -> str:
    return "-" if v is None else f"{v:.2f}" if isinstance(v, float) else str(v)


def compare(a: Any, b: Any) -> tuple[str, str]:
    if not isinstance(a, (int, float)) or not isinstance(b, (int, float)):
        return "-", "-"
    if b == 0:
        return "-", "yes" if a == 0 else "NO"
    ratio = a / b
    return f"{ratio:.2f}", "yes" if abs(ratio - 1) <= TOLERANCE else "NO"


def table(twin: dict[str, Any], sitl: dict[str, Any] | None) -> str:
    s = sitl or {}
    lines = [f"{'row':40s} {'twin':>9s} {'SITL':>9s} {'ratio':>6s}  within 25 %"]
    rows = [(r, twin.get(r), s.get(r)) for r in ROWS]
    rows += [(f"param {p}", twin.get(p), s.get(p)) for p in ("FS_GCS_ENABLE", "FS_GCS_TIMEOUT")]
    for phase in ("streams at boot", "streams in flight"):
        ta, sa = twin.get(phase, {}), s.get(phase, {})
        label = "boot" if phase.endswith("boot") else "flight"
        for kind in sorted(set(ta) | set(sa)):
            rows.append((f"{kind} {label} (Hz)", ta.get(kind), sa.get(kind)))
    for name, a, b in rows:
        ratio, ok = compare(a, b) if sitl is not None else ("-", "-")
        lines.append(f"{name:40s} {_fmt(a):>9s} {_fmt(b):>9s} {ratio:>6s}  {ok}")
    lines.append("")
    fa, fb = twin.get("first seen (s after boot)", {}), s.get("first seen (s after boot)", {})
    lines.append(f"{'first seen (vehicle s)':40s} {'twin':>9s} {'SITL':>9s}")
    for kind in sorted(set(fa) | set(fb)):
        lines.append(f"{kind:40s} {_fmt(fa.get(kind)):>9s} {_fmt(fb.get(kind)):>9s}")
    for who, res in (("twin", twin), ("SITL", sitl)):
        if res is None:
            continue
        for key in (
            "GCS failsafe seen as",
            "surge speed source",
            "true surge speed source",
            "error",
        ):
            if key in res:
                lines.append(f"{who}: {key}: {res[key]}")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instance", type=int, default=20, help="first SITL instance to try")
    parser.add_argument("--wall-limit", type=float, default=180.0, help="wall s per phase")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--texts", action="store_true", help="also print every STATUSTEXT")
    parser.add_argument(
        "--no-external-nav",
        action="store_true",
        help="SITL without its position source (as a vehicle without a DVL; the twin has one)",
    )
    args = parser.parse_args()
    if args.instance < 20:
        parser.error("--instance: use 20 or more (lower instances belong to the tests)")
    launcher = os.environ.get("ARDUSUB_SITL", "")
    with tempfile.TemporaryDirectory(prefix="twin-vs-sitl-") as tmp:
        workdir = Path(tmp)
        twin = run_twin(workdir, args.wall_limit)
        sitl = None
        if not launcher:
            print("ARDUSUB_SITL is unset: SITL skipped (e.g. ARDUSUB_SITL=../shared/ardusub/run)")
        elif not Path(launcher).exists():
            print(f"ARDUSUB_SITL={launcher}: no such file; SITL skipped")
        else:
            sitl = run_sitl(
                launcher, args.instance, workdir, args.wall_limit, not args.no_external_nav
            )
    if args.json:
        print(json.dumps({"twin": twin, "sitl": sitl}, indent=1))
        return 0
    print(table(twin, sitl))
    if args.texts:
        for who, res in (("twin", twin), ("SITL", sitl)):
            for line in (res or {}).get("texts", []):
                print(f"{who} STATUSTEXT {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
