"""sim.pneumatic's adapter: the firmware twin behind a pty, its truth on the bus.

The pty's slave end gets a symlink at ``port`` (e.g. /tmp/seapick-rov1-pneumatic) which the
manipulator opens with pyserial like a USB serial adapter. The simulator keeps its own handle
on the slave end so the port survives the host closing it (as a real adapter does). Unplug
closes both ends and removes the link: the host's reads fail as on a USB unplug; replug makes a
new pty behind the same path. The firmware keeps running meanwhile (its watchdog vents).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import tty

from shared.bus import Bus, Reject
from shared.clock import Clock
from shared.config import Config
from shared.messages import Accepted, PneumaticInject, PneumaticTruth
from shared.runtime import Health
from shared.topics import topic
from sim.pneumatic.firmware import DriverFirmware, DriverParams

log = logging.getLogger("seapick.sim.pneumatic")

TRUTH = topic("sim/pneumatic/truth")
INJECT = topic("sim/pneumatic/inject")


class PtyPort:
    """A pty pair whose slave end is reachable at ``link``; reads feed ``on_data``."""

    def __init__(self, link: str, loop: asyncio.AbstractEventLoop, on_data) -> None:
        self.link, self.loop, self.on_data = link, loop, on_data
        self.master: int | None = None
        self.slave: int | None = None
        self.tx_dropped = 0

    @property
    def plugged(self) -> bool:
        return self.master is not None

    def plug(self) -> None:
        if self.plugged:
            return
        if os.path.lexists(self.link) and not os.path.islink(self.link):
            raise FileExistsError(f"{self.link} exists and is not a symlink: not replacing it")
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline until the host configures it
        os.set_blocking(master, False)
        tmp = f"{self.link}.{os.getpid()}.tmp"
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.link)  # atomic: the path never points at a dead pty
        self.master, self.slave = master, slave
        self.loop.add_reader(master, self._readable)
        log.info("pneumatic driver on %s -> %s", self.link, os.ttyname(slave))

    def unplug(self) -> None:
        if not self.plugged:
            return
        self.loop.remove_reader(self.master)
        with contextlib.suppress(FileNotFoundError):
            if os.path.realpath(self.link) == os.ttyname(self.slave):
                os.unlink(self.link)
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self.master = self.slave = None

    def read_pending(self) -> None:
        """Hand over every byte waiting now, before the firmware steps: a late loop must not
        let its watchdog judge frames that already arrived."""
        while self.plugged and self._readable():
            pass

    def _readable(self) -> bool:
        """Read once; True if bytes came."""
        try:
            data = os.read(self.master, 4096)
        except BlockingIOError:
            return False
        except OSError as exc:  # pragma: no cover - we hold the slave end, so no EIO
            log.warning("pty read failed: %s", exc)
            return False
        if data:
            self.on_data(data)
        return bool(data)

    def write(self, data: bytes) -> None:
        """Write a frame; dropped (counted) when nobody reads the port and its buffer is full."""
        if self.master is None:
            return
        try:
            n = os.write(self.master, data)
        except (BlockingIOError, OSError):
            self.tx_dropped += 1
            return
        if n < len(data):
            self.tx_dropped += 1  # the host sees a truncated frame and resynchronises


def truth_message(fw: DriverFirmware, port: PtyPort, stamp_ns: int) -> PneumaticTruth:
    age = -1.0 if fw.last_valid_s is None else max(fw.time_s - fw.last_valid_s, 0.0)
    return PneumaticTruth(
        stamp_ns=stamp_ns, pressures_pa=fw.pressure_pa.tolist(),
        setpoints_pa=fw.setpoint_pa.tolist(), plugged=port.plugged, armed=fw.armed,
        vented=fw.vented, vent_reason=fw.vent_reason, watchdog_trips=fw.watchdog_trips,
        last_watchdog_delay_s=fw.last_watchdog_delay_s, last_frame_age_s=age,
        frames_ok=fw.frames_ok, frames_rejected=fw.frames_rejected,
        counters={"bad_crc": fw.parser.bad_crc, "bad_length": fw.parser.bad_length,
                  "garbage_bytes": fw.parser.garbage_bytes, "refused": fw.refused,
                  "tx_dropped": port.tx_dropped},
    )  # fmt: skip


async def run(config: Config, bus: Bus, clock: Clock, health: Health) -> None:
    params = DriverParams(
        valve_tau_s=config.valve_tau_s, valve_gain_error=config.valve_gain_error,
        sensor_noise_pa=config.sensor_noise_pa, kp=config.kp, ki_per_s=config.ki_per_s,
        watchdog_s=config.watchdog_s, readback_hz=config.readback_hz, seed=config.seed,
    )  # fmt: skip
    fw = DriverFirmware(params, clock.now())
    link = config.port.replace("{vehicle}", bus.vehicle)
    loop = asyncio.get_running_loop()

    def on_data(data: bytes) -> None:
        # Frames first, physics after: when this process was late, frames waiting in the pty
        # were sent in time and must not look like a silent host to the watchdog.
        for reply in fw.receive(data, clock.now()):
            port.write(reply)

    port = PtyPort(link, loop, on_data)
    port.plug()

    def on_inject(req: PneumaticInject) -> Accepted:
        if req.action == "unplug":
            if not port.plugged:
                raise Reject("already unplugged")
            port.unplug()
        else:
            if port.plugged:
                raise Reject("already plugged in")
            try:
                port.plug()
            except OSError as exc:
                raise Reject(f"cannot create the pty at {link}: {exc}") from None
        health.count(req.action)
        return Accepted(stamp_ns=clock.now_ns(), detail=f"{req.action}ged {link}")

    bus.serve(INJECT, on_inject)
    health.ok()
    readback_every = 1.0 / config.readback_hz
    truth_every = 1.0 / config.truth_hz
    next_readback = next_truth = next_stats = clock.now()
    try:
        async for _ in clock.every(1.0 / config.rate_hz):
            port.read_pending()
            now = clock.now()
            fw.step(now)
            if now >= next_readback:
                next_readback = max(next_readback + readback_every, now - readback_every)
                port.write(fw.readback_frame())
            if now >= next_stats:
                next_stats = now + 1.0
                port.write(fw.stats_frame())
                health.figures["watchdog_trips"] = fw.watchdog_trips
                health.figures["frames_rejected"] = fw.frames_rejected
            if now >= next_truth:
                next_truth = max(next_truth + truth_every, now - truth_every)
                bus.publish(TRUTH, truth_message(fw, port, clock.now_ns()))
    finally:
        port.unplug()
