"""The pneumatic driver's firmware, simulated (pure: bytes and time in, bytes out).

The paper's driver (STM32F103, PCF8591 DA converters, SMC ITV0030 proportional valves, ISE30A
sensors) runs a PID per channel on its sensors; 10 channels, 0-500 kPa each. Here, per channel:

- the valve is first order: its output pressure follows ``gain * command`` with time constant
  ``valve_tau_s`` (~100 ms), saturated at 0..500 kPa (the cap); ``gain`` is off by a few percent,
  which the integral term removes;
- the valve command is a PI on the measured pressure (with anti-windup);
- the sensor adds Gaussian noise;
- the watchdog vents every channel and disarms when no valid frame arrived for 500 ms.

It speaks docs/pneumatic-protocol.md: frames that fail the CRC or length checks are counted and
dropped, frames that decode but cannot be accepted are answered with a NAK; neither is acted on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from shared.messages.arm import (
    CHANNELS,
    MAX_COUNTS,
    PRESSURE_LSB_PA,
    PROTOCOL_VERSION,
    DriverStats,
    Fault,
    FrameParser,
    HelloAck,
    MsgType,
    Nak,
    NakReason,
    ProtocolError,
    Readback,
    Status,
    decode_hello,
    decode_setpoints,
    encode_frame,
)

FIRMWARE_VERSION = (1, 0, 0)
MAX_PRESSURE_PA = MAX_COUNTS * PRESSURE_LSB_PA
MAX_STEP_S = 0.005  # physics sub-step: the firmware's 200 Hz control loop

VentReason = Literal["", "power-on", "command", "watchdog"]


@dataclass(frozen=True)
class DriverParams:
    valve_tau_s: float = 0.1
    valve_gain_error: float = 0.03  # each valve's gain is drawn in 1 +- this
    sensor_noise_pa: float = 200.0
    # PI with ki / kp = 1 / valve_tau_s: the zero cancels the valve's pole, so the closed loop is
    # first order with time constant valve_tau_s / (gain * kp) (~67 ms), without overshoot.
    kp: float = 1.5
    ki_per_s: float = 15.0
    watchdog_s: float = 0.5
    readback_hz: int = 100
    seed: int = 1


class DriverFirmware:
    """One driver: ``receive`` host bytes, ``step`` the physics to a time, read frames back."""

    def __init__(self, params: DriverParams = DriverParams(), now_s: float = 0.0) -> None:
        self.p = params
        self.rng = np.random.default_rng(params.seed)
        self.gain = 1.0 + self.rng.uniform(-1, 1, CHANNELS) * params.valve_gain_error
        self.pressure_pa = np.zeros(CHANNELS)  # true output of each valve
        self.setpoint_pa = np.zeros(CHANNELS)
        self.integral = np.zeros(CHANNELS)
        self.command_pa = np.zeros(CHANNELS)
        self.parser = FrameParser()
        self.time_s = now_s
        self.armed = False
        self.vented = True
        self.vent_reason: VentReason = "power-on"
        self.watchdog_latched = False
        self.watchdog_trips = 0
        self.last_watchdog_delay_s = 0.0
        self.last_valid_s: float | None = None
        self.ack_seq = 0
        self.frames_ok = 0
        self.refused = 0
        self._seq = 0
        self._boot_s = now_s
        self._rejected_at_stats = 0

    # -- host -> driver ---------------------------------------------------------------------
    def receive(self, data: bytes, now_s: float) -> list[bytes]:
        """Act on the valid frames in ``data``; returns the reply frames (HELLO_ACK, NAK)."""
        out = []
        for frame in self.parser.feed(data):
            reply = self._handle(frame.type, frame.seq, frame.payload, now_s)
            if reply is not None:
                out.append(reply)
        return out

    def _handle(self, kind: int, seq: int, payload: bytes, now_s: float) -> bytes | None:
        try:
            if kind == MsgType.HELLO:
                major, _minor = decode_hello(payload)
                if major != PROTOCOL_VERSION[0]:
                    return self._nak(seq, kind, NakReason.VERSION)
                self._accepted(seq, now_s)
                self.armed = True
                self.watchdog_latched = False
                ack = HelloAck(PROTOCOL_VERSION, FIRMWARE_VERSION, CHANNELS, MAX_PRESSURE_PA,
                               int(self.p.watchdog_s * 1000), self.p.readback_hz)  # fmt: skip
                return self._frame(MsgType.HELLO_ACK, ack.encode())
            if kind == MsgType.SETPOINTS:
                if not self.armed:
                    return self._nak(seq, kind, NakReason.NOT_ARMED)
                values = decode_setpoints(payload)
                self._accepted(seq, now_s)
                self.setpoint_pa[:] = values
                self.vented, self.vent_reason = False, ""
                return None
            if kind == MsgType.VENT:
                if payload:
                    return self._nak(seq, kind, NakReason.BAD_PAYLOAD)
                self._accepted(seq, now_s)
                self._vent("command")
                return None
        except ProtocolError as exc:
            reason = exc.args[1] if len(exc.args) > 1 else NakReason.BAD_PAYLOAD
            return self._nak(seq, kind, reason)
        return self._nak(seq, kind, NakReason.UNKNOWN_TYPE)

    def _accepted(self, seq: int, now_s: float) -> None:
        self.frames_ok += 1
        self.ack_seq = seq
        self.last_valid_s = now_s

    def _nak(self, seq: int, kind: int, reason: int) -> bytes:
        self.refused += 1
        return self._frame(MsgType.NAK, Nak(seq, kind, int(reason)).encode())

    def _vent(self, reason: VentReason) -> None:
        self.setpoint_pa[:] = 0.0
        self.integral[:] = 0.0
        self.vented, self.vent_reason = True, reason

    # -- time --------------------------------------------------------------------------------
    def step(self, now_s: float) -> None:
        """Advance the valves, the PID and the watchdog to ``now_s`` in <= 5 ms sub-steps."""
        span = now_s - self.time_s
        if span <= 0:
            return
        n = max(1, math.ceil(span / MAX_STEP_S))
        dt = span / n
        alpha = 1.0 - math.exp(-dt / self.p.valve_tau_s)
        # the sensors' noise of the whole span in one draw (the same stream as a draw per step)
        noise = self.rng.normal(0.0, self.p.sensor_noise_pa, (n, CHANNELS))
        kp, ki, gain = self.p.kp, self.p.ki_per_s, self.gain
        ki_inv = 1.0 / max(ki, 1e-9)
        setpoint, integral, pressure = self.setpoint_pa, self.integral, self.pressure_pa
        for k in range(n):
            self.time_s += dt
            self._watchdog()
            if self.vented:
                self.command_pa[:] = 0.0
                pressure += -pressure * alpha  # valves to exhaust
                continue
            error = setpoint - pressure - noise[k]
            integral += error * dt
            raw = kp * error + ki * integral
            command = np.minimum(np.maximum(raw, 0.0), MAX_PRESSURE_PA)
            # anti-windup: do not integrate further into saturation
            integral -= (raw - command) * ki_inv
            self.command_pa = command
            target = np.minimum(np.maximum(gain * command, 0.0), MAX_PRESSURE_PA)
            pressure += (target - pressure) * alpha

    def _watchdog(self) -> None:
        if self.last_valid_s is None or (self.vented and not self.armed):
            return
        quiet = self.time_s - self.last_valid_s
        if quiet >= self.p.watchdog_s:
            self._vent("watchdog")
            self.armed = False
            self.watchdog_latched = True
            self.watchdog_trips += 1
            self.last_watchdog_delay_s = quiet

    # -- driver -> host ----------------------------------------------------------------------
    def _frame(self, kind: int, payload: bytes) -> bytes:
        self._seq = (self._seq + 1) & 0xFF
        return encode_frame(kind, self._seq, payload)

    @property
    def status(self) -> int:
        flags = (
            (Status.ARMED.value if self.armed else 0)
            | (Status.VENTED.value if self.vented else 0)
            | (Status.WATCHDOG.value if self.watchdog_latched else 0)
        )
        short = (self.command_pa >= MAX_PRESSURE_PA) & (self.setpoint_pa - self.pressure_pa > 5e3)
        return flags | (Status.SATURATED.value if short.any() else 0)

    @property
    def faults(self) -> int:
        return int(Fault.RX_ERRORS) if self.parser.rejected > self._rejected_at_stats else 0

    def measured_pa(self) -> np.ndarray:
        noisy = self.pressure_pa + self.rng.normal(0.0, self.p.sensor_noise_pa, CHANNELS)
        return np.clip(noisy, 0.0, 0xFFFF * PRESSURE_LSB_PA)

    def readback_frame(self) -> bytes:
        rb = Readback(self.status, self.faults, self.ack_seq, tuple(self.measured_pa()))
        return self._frame(MsgType.READBACK, rb.encode())

    def stats_frame(self) -> bytes:
        stats = DriverStats(int((self.time_s - self._boot_s) * 1000), self.frames_ok,
                            self.parser.bad_crc, self.parser.bad_length, self.refused,
                            self.watchdog_trips)  # fmt: skip
        frame = self._frame(MsgType.STATS, stats.encode())
        self._rejected_at_stats = self.parser.rejected
        return frame

    @property
    def frames_rejected(self) -> int:
        return self.parser.rejected + self.refused
