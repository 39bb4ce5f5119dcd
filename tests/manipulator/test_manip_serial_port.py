"""The manipulator's serial port against a device that comes and goes while it is being opened.

Real ptys behind a symlink, created and torn down as fast as a thread can (what the fuzz
campaign's unplug/replug injections did to sim.pneumatic): opening the port then sometimes finds
the device alive for pyserial's os.open and gone for its termios calls, which raise
``termios.error`` (not an ``OSError``). That took the manipulator down with exit status 1;
``open()`` must instead say why it could not open the port, every time.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import threading
import time
import tty

from services.manipulator.serial_port import SerialPort

ATTEMPTS = 40_000  # the race hit ~1 in 30 attempts here; ~1,300 expected hits
WALL_LIMIT_S = 60.0


def flap(link: str, stop: threading.Event) -> None:
    """A pty at ``link``, gone again after half a millisecond, over and over."""
    while not stop.is_set():
        master, slave = os.openpty()
        tty.setraw(slave)
        tmp = f"{link}.tmp"
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, link)
        time.sleep(0.0005)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(link)
        os.close(master)
        os.close(slave)


def test_a_port_vanishing_while_opening_is_a_reason_never_an_exception(tmp_path):
    link = str(tmp_path / "pneumatic")
    loop = asyncio.new_event_loop()
    lost: list[str] = []
    port = SerialPort(link, 115200, loop, lambda data: None, lost.append)
    stop = threading.Event()
    flapper = threading.Thread(target=flap, args=(link, stop), daemon=True)
    flapper.start()
    opened, reasons = 0, set()
    deadline = time.monotonic() + WALL_LIMIT_S
    try:
        for _ in range(ATTEMPTS):
            problem = port.open()  # raised termios.error before the fix
            if problem:
                reasons.add(problem.split(": ", 1)[1][:40])
                assert "\n" not in problem and problem.startswith(f"cannot open {link}: ")
                assert not port.is_open
            else:
                opened += 1
                assert port.is_open
                port.read_pending()  # a device gone since: a loss reported, not raised
                port.close()
            if time.monotonic() > deadline:
                break
    finally:
        stop.set()
        flapper.join(5.0)
        port.close()
        loop.close()
    assert opened > 0 and reasons  # both sides of the race were exercised
