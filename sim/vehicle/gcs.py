"""The simulated ArduSub's MAVLink side: channels, message handling and telemetry (pure, no sockets).

A ``Channel`` is one peer (a TCP client, a UDP address): its own parser, sequence numbers and
stream schedule. ``Gcs.receive(channel, data)`` parses bytes and acts on each message as
ArduSub does (GCS_MAVLink_Sub.cpp, GCS_Common.cpp); ``Gcs.tick()`` after each simulation
advance sends what is due. Replies go back on the channel they came from; STATUSTEXT, mode
changes and PARAM_VALUE after a PARAM_SET go to every channel, as ArduPilot sends them.

Garbage never raises: pymavlink's robust parser turns it into BAD_DATA, which is counted;
anything pymavlink still raises resets that channel's parser and is counted too.
"""

from __future__ import annotations

import logging
import math
import struct
from collections import Counter
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from shared.security.mavlink_signing import (
    TICKS_PER_S,
    disable_signing,
    enable_signing,
    is_rejected,
    signing_timestamp,
)
from sim.vehicle import modes as apm
from sim.vehicle.autopilot import Autopilot
from sim.vehicle.simulator import VehicleSim
from sim.vehicle.streams import STREAMABLE, StreamSchedule
from sim.vehicle.telemetry import EARTH_RADIUS_M, Origin, Telemetry

M = mavlink
log = logging.getLogger("seapick.sim.vehicle")
FORCE_ARM = (2989.0, 21196.0)  # ArduPilot's magic param2 values that skip the arming checks
FTP_NAK, FTP_FILE_NOT_FOUND = 129, 10  # MAVLink FTP: we hold no files
REBOOT_S = 2.0  # an autopilot reboot asked over MAVLink takes this long
WARN_EVERY_S = 10.0
_POS_IGNORE = (
    M.POSITION_TARGET_TYPEMASK_X_IGNORE
    | M.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | M.POSITION_TARGET_TYPEMASK_Z_IGNORE
)


class _Writer:
    """pymavlink's ``file``: packed bytes go to the transport."""

    def __init__(self, write: Callable[[bytes], None]) -> None:
        self._write = write
        self.bytes = 0

    def write(self, data: bytes) -> None:
        self.bytes += len(data)
        self._write(bytes(data))


class Channel:
    def __init__(
        self,
        name: str,
        write: Callable[[bytes], None],
        sysid: int,
        signing: mavlink.MAVLinkSigning | None = None,
    ) -> None:
        self.name = name
        self._writer = _Writer(write)
        self.mav = mavlink.MAVLink(self._writer, srcSystem=sysid, srcComponent=1)
        self.mav.robust_parsing = True
        if signing is not None:  # one signing state for all channels, as ArduPilot's
            self.mav.signing = signing
        self.streams = StreamSchedule()
        self.rx_bytes = 0

    @property
    def tx_bytes(self) -> int:
        return self._writer.bytes

    def send(self, msg: mavlink.MAVLink_message | None) -> None:
        if msg is not None:
            self.mav.send(msg)

    def parse(self, data: bytes) -> mavlink.MAVLink_message | None:
        """Take ``data`` and return its first whole message; ``parse(b"")`` the next. One at a
        time, as ArduPilot: a SETUP_SIGNING applies to the very next frame."""
        self.rx_bytes += len(data)
        return self.mav.parse_char(data)

    def reset_parser(self) -> None:
        self.mav.buf = bytearray()
        self.mav.buf_index = 0


class Gcs:
    """Everything the vehicle says and hears on MAVLink."""

    def __init__(
        self,
        sim: VehicleSim,
        origin: Origin | None = None,
        origin_delay_s: float = -1.0,
        signing_key: bytes | None = None,
    ) -> None:
        self.sim = sim
        self.telemetry = Telemetry(sim)
        self.channels: list[Channel] = []
        self.counters: Counter[str] = Counter()
        self.sysid = int(sim.params["MAV_SYSID"])
        self.mute_until = -math.inf  # injected: ignore every incoming message until then
        self._auto_origin = origin if origin_delay_s >= 0 else None
        self._origin_delay_s = origin_delay_s
        self._ap: Autopilot | None = sim.autopilot
        self._warned: dict[str, float] = {}
        # MAVLink 2 signing (ArduPilot's GCS_Signing.cpp): a key from the config or SETUP_SIGNING
        self.signing = mavlink.MAVLinkSigning()
        if signing_key is not None:
            enable_signing(self.signing, signing_key)
        self._handlers: dict[str, Callable[[Channel, Autopilot, mavlink.MAVLink_message], None]] = {
            "HEARTBEAT": self._heartbeat,
            "MANUAL_CONTROL": self._manual_control,
            "RC_CHANNELS_OVERRIDE": self._rc_override,
            "COMMAND_LONG": self._command,
            "COMMAND_INT": self._command,
            "SET_MODE": self._set_mode,
            "SET_POSITION_TARGET_GLOBAL_INT": self._position_target_global,
            "SET_POSITION_TARGET_LOCAL_NED": self._position_target_local,
            "SET_ATTITUDE_TARGET": self._attitude_target,
            "PARAM_REQUEST_LIST": self._param_list,
            "PARAM_REQUEST_READ": self._param_read,
            "PARAM_SET": self._param_set,
            "REQUEST_DATA_STREAM": self._data_stream,
            "MISSION_REQUEST_LIST": self._mission_list,
            "MISSION_CLEAR_ALL": self._mission_clear,
            "TIMESYNC": self._timesync,
            "SET_GPS_GLOBAL_ORIGIN": self._set_origin,
            "FILE_TRANSFER_PROTOCOL": self._ftp,
            "SETUP_SIGNING": self._setup_signing,
        }

    # -- channels ----------------------------------------------------------------------------
    def add_channel(self, name: str, write: Callable[[bytes], None]) -> Channel:
        ch = Channel(name, write, self.sysid, self.signing)
        self.channels.append(ch)
        return ch

    def remove_channel(self, ch: Channel) -> None:
        if ch in self.channels:
            self.channels.remove(ch)

    def warn(self, kind: str, message: str) -> None:
        """A log line per kind of bad input, at most every WARN_EVERY_S of sim time."""
        self.counters[kind] += 1
        last = self._warned.get(kind, -math.inf)
        if self.sim.t - last >= WARN_EVERY_S:
            self._warned[kind] = self.sim.t
            log.warning("%s (%d so far)", message, self.counters[kind])

    # -- receiving ---------------------------------------------------------------------------
    def receive(self, ch: Channel, data: bytes) -> None:
        while True:
            try:
                msg = ch.parse(data)
            except Exception as exc:  # pymavlink raises on some malformed frames even if robust
                ch.reset_parser()
                self.warn(
                    "rx_bad",
                    f"{ch.name}: unparsable MAVLink bytes dropped ({type(exc).__name__}: {exc})",
                )
                break
            if msg is None:
                break
            data = b""
            ap = self.sim.autopilot
            kind = msg.get_type()
            if is_rejected(msg):
                self.warn(
                    "rx_signing_rejected",
                    f"{ch.name}: unsigned or wrongly signed MAVLink dropped (signing is on)",
                )
                continue
            if kind == "BAD_DATA":
                self.warn(
                    "rx_bad", f"{ch.name}: bad MAVLink data dropped ({getattr(msg, 'reason', '')})"
                )
                continue
            self.counters["rx_packets"] += 1
            if ap is None:
                self.counters["rx_while_rebooting"] += 1
                continue
            if self.sim.t < self.mute_until:
                self.counters["rx_muted"] += 1
                continue
            handler = self._handlers.get(kind)
            if handler is not None:
                try:
                    handler(ch, ap, msg)
                except Exception as exc:  # odd field values must not take the link down
                    self.warn(
                        "rx_invalid", f"{ch.name}: {kind} ignored: {type(exc).__name__}: {exc}"
                    )
        self.flush()

    def _for_us(self, target_system: int) -> bool:
        return target_system in (0, self.sysid)

    # -- sending -----------------------------------------------------------------------------
    def broadcast(self, msg: mavlink.MAVLink_message | None) -> None:
        for ch in self.channels:
            ch.send(msg)

    def flush(self) -> None:
        """Send what the autopilot asked to say (STATUSTEXT, an immediate HEARTBEAT)."""
        ap = self.sim.autopilot
        if ap is None:
            return
        for severity, text in ap.out.texts:
            self.broadcast(Telemetry.statustext(severity, text))
        ap.out.texts.clear()
        if ap.out.heartbeat:
            ap.out.heartbeat = False
            self.broadcast(self.telemetry.heartbeat(ap))

    def tick(self) -> None:
        """After the simulation advanced: a fresh boot resets the channels; send what is due."""
        ap = self.sim.autopilot
        if ap is not self._ap:
            self._ap = ap
            self.telemetry.origin = None
            for ch in self.channels:
                ch.streams = StreamSchedule()
        if ap is None:
            return
        if (
            self.telemetry.origin is None
            and self._auto_origin is not None
            and self.sim.t - ap.boot_t >= self._origin_delay_s
        ):
            self.telemetry.origin = self._auto_origin
            self.broadcast(self.telemetry.gps_global_origin(ap))
        self.flush()
        t = self.sim.t
        for ch in self.channels:
            for mid in ch.streams.due(t):
                ch.send(self.telemetry.build(mid, ap))

    # -- handlers ----------------------------------------------------------------------------
    def _heartbeat(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        ap.heartbeat_from(m.get_srcSystem())

    def _manual_control(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if m.target != self.sysid:
            return
        if not ap.manual_control(m.get_srcSystem(), m.x, m.y, m.z, m.r):
            self.counters["manual_control_not_from_gcs"] += 1

    def _rc_override(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if self._for_us(m.target_system):
            ap.rc_override(m.get_srcSystem(), [getattr(m, f"chan{i}_raw") for i in range(1, 9)])

    def _set_mode(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if not self._for_us(m.target_system):
            return
        result = self._mode_result(ap, m.base_mode, m.custom_mode)
        ch.send(
            Telemetry.command_ack(
                M.MAV_CMD_DO_SET_MODE, result, m.get_srcSystem(), m.get_srcComponent()
            )
        )

    @staticmethod
    def _mode_result(ap: Autopilot, base_mode: float, custom_mode: float) -> int:
        if not int(base_mode) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return apm.DENIED
        return apm.ACCEPTED if ap.set_mode(int(custom_mode)) else apm.FAILED

    def _command(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if not self._for_us(m.target_system):
            return
        p = (m.param1, m.param2, m.param3, m.param4)
        result, extra = self._run_command(ch, ap, m.command, p)
        ch.send(Telemetry.command_ack(m.command, result, m.get_srcSystem(), m.get_srcComponent()))
        ch.send(extra)

    def _run_command(
        self, ch: Channel, ap: Autopilot, cmd: int, p: tuple[float, ...]
    ) -> tuple[int, mavlink.MAVLink_message | None]:
        """(MAV_RESULT, a message to send after the ACK) for one COMMAND_LONG/INT."""
        tel = self.telemetry
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return apm.DENIED, None
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] == 1.0:
                return ap.arm(force=p[1] in FORCE_ARM), None
            if p[0] == 0.0:
                return ap.disarm(), None
            return apm.UNSUPPORTED, None
        if cmd == M.MAV_CMD_DO_SET_MODE:
            return self._mode_result(ap, p[0], p[1]), None
        if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid = int(p[0])
            if not ch.streams.set_interval_us(msgid, p[1]):
                ap.text(apm.SEV_INFO, f"No ap_message for mavlink id ({msgid})")
                return apm.DENIED, None
            return apm.ACCEPTED, None
        if cmd == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            msgid = int(p[0])
            if msgid not in STREAMABLE:
                return apm.DENIED, M.MAVLink_message_interval_message(msgid, 0)
            iv = ch.streams.interval_s(msgid)
            return apm.ACCEPTED, M.MAVLink_message_interval_message(
                msgid, -1 if iv is None else int(iv * 1e6)
            )
        if cmd == M.MAV_CMD_REQUEST_MESSAGE:
            msgid = int(p[0])
            if msgid not in tel.builders:
                return apm.DENIED, None
            msg = tel.build(msgid, ap)
            return (apm.ACCEPTED, msg) if msg is not None else (apm.FAILED, None)
        if cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return apm.ACCEPTED, tel.autopilot_version(ap)
        if cmd == M.MAV_CMD_GET_HOME_POSITION:
            msg = tel.home_position(ap)
            return (apm.ACCEPTED, msg) if msg is not None else (apm.FAILED, None)
        if cmd == M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            if p[0] != 1.0:
                return apm.UNSUPPORTED, None
            if ap.armed:
                return apm.FAILED, None
            self.sim.reboot(REBOOT_S)
            return apm.ACCEPTED, None
        if cmd == M.MAV_CMD_NAV_LAND:
            return (apm.ACCEPTED if ap.set_mode(apm.SURFACE) else apm.FAILED), None
        if cmd == M.MAV_CMD_NAV_LOITER_UNLIM:
            return (apm.ACCEPTED if ap.set_mode(apm.POSHOLD) else apm.FAILED), None
        if cmd == M.MAV_CMD_DO_FLIGHTTERMINATION:
            return (ap.disarm() if p[0] > 0.5 else apm.FAILED), None
        if cmd == M.MAV_CMD_CONDITION_YAW:
            if not (0.0 <= p[0] <= 360.0 and p[3] in (0.0, 1.0)):
                return apm.DENIED, None
            yaw = math.radians(p[0])
            if p[3] == 1.0:  # relative: turn by p[0] degrees, counter-clockwise if p[2] < 0
                yaw = ap.est.yaw_rad + (-yaw if p[2] < 0 else yaw)
            ap.set_guided_yaw(math.remainder(yaw, math.tau))
            return apm.ACCEPTED, None
        return apm.UNSUPPORTED, None

    def _position_target_global(
        self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message
    ) -> None:
        if not self._for_us(m.target_system):
            return
        mask = m.type_mask
        if ap.mode == apm.ALT_HOLD:
            if not mask & M.POSITION_TARGET_TYPEMASK_Z_IGNORE and not ap.set_depth_target(m.alt):
                self.warn("rx_invalid", f"{ch.name}: depth target {m.alt!r} ignored")
            return
        origin = self.telemetry.origin
        if (
            ap.mode != apm.GUIDED
            or mask & _POS_IGNORE
            or origin is None
            or m.coordinate_frame
            not in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
        ):
            return  # ArduSub: GUIDED needs a full lat/lon/alt target above home
        north = math.radians(m.lat_int / 1e7 - origin.lat_deg) * EARTH_RADIUS_M
        east = (
            math.radians(m.lon_int / 1e7 - origin.lon_deg)
            * EARTH_RADIUS_M
            * math.cos(math.radians(origin.lat_deg))
        )
        ap.set_guided_position(north, east, m.alt)

    def _position_target_local(
        self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message
    ) -> None:
        if not self._for_us(m.target_system) or ap.mode != apm.GUIDED or m.type_mask & _POS_IGNORE:
            return
        x, y, z = m.x, m.y, m.z
        frame = m.coordinate_frame
        if frame in (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD):
            c, s = math.cos(ap.est.yaw_rad), math.sin(ap.est.yaw_rad)
            x, y = c * x - s * y, s * x + c * y
        elif frame not in (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED):
            return
        if frame != M.MAV_FRAME_LOCAL_NED:
            x, y, z = x + ap.est.north_m, y + ap.est.east_m, z + ap.est.depth_m
        ap.set_guided_position(x, y, -z)

    def _attitude_target(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if (
            not self._for_us(m.target_system)
            or not m.type_mask & M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
        ):
            return
        if not ap.set_attitude_target(tuple(m.q)):
            self.warn(
                "rx_invalid", f"{ch.name}: SET_ATTITUDE_TARGET with quaternion {list(m.q)} ignored"
            )

    def _param_list(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if self._for_us(m.target_system):
            for i in range(len(self.sim.params)):
                ch.send(self.telemetry.param_value(i))

    def _param_read(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if not self._for_us(m.target_system):
            return
        store = self.sim.params
        if m.param_index >= 0:
            if m.param_index < len(store):
                ch.send(self.telemetry.param_value(m.param_index))
            return
        name = m.param_id
        if store.canonical(name) is None:
            self.warn(
                "param_unknown", f"{ch.name}: PARAM_REQUEST_READ of unknown parameter {name!r}"
            )
            return
        ch.send(self.telemetry.param_value(store.index(name), name))

    def _param_set(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if not self._for_us(m.target_system):
            return
        store, name = self.sim.params, m.param_id
        if not store.set(name, m.param_value):
            self.warn(
                "param_refused",
                f"{ch.name}: PARAM_SET {name}={m.param_value!r} refused "
                "(unknown parameter or not finite)",
            )
            return
        log.info("parameter %s set to %g", name, store[name])
        self.broadcast(self.telemetry.param_value(store.index(name), name))

    def _data_stream(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if self._for_us(m.target_system):
            ch.streams.set_group_hz(m.req_stream_id, m.req_message_rate if m.start_stop else 0.0)

    def _mission_list(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if self._for_us(m.target_system):
            ch.send(
                M.MAVLink_mission_count_message(
                    m.get_srcSystem(), m.get_srcComponent(), 0, getattr(m, "mission_type", 0)
                )
            )

    def _mission_clear(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if self._for_us(m.target_system):
            ch.send(
                M.MAVLink_mission_ack_message(
                    m.get_srcSystem(),
                    m.get_srcComponent(),
                    M.MAV_MISSION_ACCEPTED,
                    getattr(m, "mission_type", 0),
                )
            )

    def _timesync(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if m.tc1 == 0:
            ch.send(M.MAVLink_timesync_message(int(self.sim.t * 1e9), m.ts1))

    def _set_origin(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        if not self._for_us(m.target_system):
            return
        self.telemetry.origin = Origin(m.latitude / 1e7, m.longitude / 1e7, m.altitude / 1000.0)
        self.broadcast(self.telemetry.gps_global_origin(ap))

    def _setup_signing(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        """ArduPilot stores the key and signs from now on, on every channel; an all-zero key
        with timestamp 0 turns signing off. Its timestamp starts a minute past the one given
        (or at the wall clock, as a GPS-timed autopilot: our peers stamp by the wall clock)."""
        key = bytes(m.secret_key)
        if not any(key) and m.initial_timestamp == 0:
            disable_signing(self.signing)
            log.info("MAVLink signing off (SETUP_SIGNING from %s)", ch.name)
            return
        if not any(key):
            return
        start = m.initial_timestamp + 60 * TICKS_PER_S
        enable_signing(self.signing, key, timestamp=max(start, signing_timestamp()))
        log.info("MAVLink signing on (SETUP_SIGNING from %s)", ch.name)

    def _ftp(self, ch: Channel, ap: Autopilot, m: mavlink.MAVLink_message) -> None:
        """MAVLink FTP: no files here, so every request gets a NAK (GCSs then fetch parameters
        with PARAM_REQUEST_LIST, as from an autopilot without FTP)."""
        if not self._for_us(m.target_system) or len(m.payload) < 12:
            return
        seq, session, opcode = struct.unpack_from("<HBB", bytes(m.payload))
        head = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, FTP_NAK, 1, opcode, 0, 0, 0)
        payload = list(head + bytes([FTP_FILE_NOT_FOUND])) + [0] * (251 - len(head) - 1)
        ch.send(
            M.MAVLink_file_transfer_protocol_message(
                0, m.get_srcSystem(), m.get_srcComponent(), payload
            )
        )
