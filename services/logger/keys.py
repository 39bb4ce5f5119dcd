"""Replay keys on a terminal: space pause/resume, → step, ↑/↓ rate, q quit.

``parse`` is pure (bytes -> commands); ``TerminalKeys`` puts the terminal in cbreak mode for the
replay's life (restored on exit, also after Ctrl-C) and reads it on a thread.
"""

from __future__ import annotations

import os
import select
import sys
import threading
from collections.abc import Callable

KEYS = {
    b" ": "toggle",
    b"\x1b[C": "step",
    b"\x1b[A": "faster",
    b"\x1b[B": "slower",
    b"q": "quit",
    b"\x1bOC": "step",
    b"\x1bOA": "faster",
    b"\x1bOB": "slower",
}
_PREFIXES = {k[:i] for k in KEYS for i in range(1, len(k))}


def parse(buffer: bytes) -> tuple[list[str], bytes]:
    """Commands in ``buffer`` and the unfinished escape sequence left at its end."""
    out: list[str] = []
    i = 0
    while i < len(buffer):
        for key, command in KEYS.items():
            if buffer.startswith(key, i):
                out.append(command)
                i += len(key)
                break
        else:
            if buffer[i:] in _PREFIXES:
                return out, buffer[i:]
            i += 1  # a key that means nothing here
    return out, b""


class TerminalKeys:
    """``with TerminalKeys(on_command):`` while stdin is a terminal; a no-op otherwise."""

    def __init__(self, on_command: Callable[[str], None], stream=None) -> None:
        self._on = on_command
        self._stream = stream or sys.stdin
        self._fd = -1
        self._saved = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def active(self) -> bool:
        return self._thread is not None

    def __enter__(self) -> TerminalKeys:
        try:
            if not self._stream.isatty():
                return self
            import termios
            import tty

            self._fd = self._stream.fileno()
            self._saved = termios.tcgetattr(self._fd)
            tty.setcbreak(self._fd)
        except (OSError, ValueError, ImportError):
            return self
        self._thread = threading.Thread(target=self._read, name="replay-keys", daemon=True)
        self._thread.start()
        return self

    def _read(self) -> None:
        pending = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self._fd], [], [], 0.1)
            if not ready:
                continue
            try:
                data = os.read(self._fd, 64)
            except OSError:
                return
            if not data:
                return
            commands, pending = parse(pending + data)
            for c in commands:
                self._on(c)

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(0.5)
        if self._saved is not None:
            import termios

            termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)
