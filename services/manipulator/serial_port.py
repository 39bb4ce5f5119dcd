"""The driver's serial port on the service's asyncio loop, never blocking it.

pyserial opens and configures the port (baud, raw 8N1, exclusive lock) in non-blocking mode;
the loop watches its file descriptor (``add_reader``) and reads what is there; writes are single
non-blocking ``os.write`` calls (a full buffer drops the frame and counts it: the driver's
watchdog, not a stalled loop, handles a port that stopped draining). A read error or an empty
read on a readable port is an unplug: the port is closed and ``on_lost`` says why. A port that
goes away while it is being opened (pyserial's termios calls then fail with ``termios.error``,
which is not an ``OSError``) is a port that could not be opened, never an exception.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import select
import termios
from collections.abc import Callable

import serial

# What opening a port can raise: a missing or busy device, bad settings, and a device that
# vanished between pyserial's os.open and its termios calls (an unplug during the open).
OPEN_ERRORS = (serial.SerialException, OSError, ValueError, termios.error)


def _reason(exc: BaseException) -> str:
    if isinstance(exc, termios.error) and len(exc.args) == 2:
        return f"{exc.args[1]} (errno {exc.args[0]}): the device went away while opening it"
    return str(exc)


class SerialPort:
    def __init__(
        self,
        path: str,
        baud: int,
        loop: asyncio.AbstractEventLoop,
        on_data: Callable[[bytes], None],
        on_lost: Callable[[str], None],
    ) -> None:
        self.path, self.baud, self.loop = path, baud, loop
        self.on_data, self.on_lost = on_data, on_lost
        self._serial: serial.Serial | None = None
        self.bytes_out = 0
        self.tx_dropped = 0

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    def open(self) -> str:
        """Open the port; returns "" or why it could not be opened."""
        if self._serial is not None:
            return ""
        ser = None
        try:
            ser = serial.Serial(self.path, self.baud, timeout=0, write_timeout=0, exclusive=True)
            ser.reset_input_buffer()  # stale bytes from before we opened it
            fd = ser.fileno()
        except OPEN_ERRORS as exc:
            if ser is not None:
                with contextlib.suppress(Exception):
                    ser.close()
            return f"cannot open {self.path}: {_reason(exc)}"
        self._serial = ser
        self.loop.add_reader(fd, self._readable)
        return ""

    def close(self) -> None:
        ser, self._serial = self._serial, None
        if ser is None:
            return
        with contextlib.suppress(Exception):
            self.loop.remove_reader(ser.fileno())
        with contextlib.suppress(Exception):
            ser.close()

    def _lost(self, reason: str) -> None:
        self.close()
        self.on_lost(reason)

    def read_pending(self) -> None:
        """Hand over whatever bytes are waiting now: a loop that was starved must see the
        driver's readbacks before it judges the driver silent."""
        while self._readable():
            pass

    def _readable(self) -> bool:
        """Read once; True if bytes came."""
        if self._serial is None:
            return False
        fd = self._serial.fileno()
        # With VMIN = 0 an empty read means a hang-up only when select said there was data; a
        # callback queued before read_pending() drained the line finds none, which is no loss.
        if not select.select([fd], [], [], 0)[0]:
            return False
        try:
            data = os.read(fd, 4096)
        except BlockingIOError:
            return False
        except OSError as exc:
            self._lost(f"{self.path}: read failed: {exc.strerror or exc}")
            return False
        if not data:
            self._lost(f"{self.path}: device disconnected")
            return False
        self.on_data(data)
        return True

    def write(self, data: bytes) -> bool:
        """Write one frame now; False if it was dropped (full buffer) or the port is gone."""
        if self._serial is None:
            return False
        try:
            n = os.write(self._serial.fileno(), data)
        except BlockingIOError:
            self.tx_dropped += 1
            return False
        except OSError as exc:
            self._lost(f"{self.path}: write failed: {exc.strerror or exc}")
            return False
        self.bytes_out += n
        if n < len(data):  # the driver sees a truncated frame, rejects it and resynchronises
            self.tx_dropped += 1
            return False
        return True
