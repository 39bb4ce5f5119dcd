"""The keyboard fallback: keys -> pad state, and ``seapick teleop --input keyboard`` in a real
pty driving vehicle/manual."""

from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
import time

from services.teleop.core import TeleopCore
from services.teleop.keyboard import KeyPad, TerminalKeyboard, parse_keys
from shared.runtime.launchfile import free_port
from tests.conftest import REPO
from tests.foundation.stack import wait_for


def test_parse_keys_reads_arrows():
    assert parse_keys("w\x1b[Aa\x1b[D ") == ["w", "UP", "a", "LEFT", " "]


def test_a_key_is_held_while_it_repeats_and_space_stops():
    kp = KeyPad(first_hold_s=0.6, repeat_hold_s=0.15)
    kp.feed("w", 0.0)
    assert kp.state(0.5).axes == {"lefty": -1.0}  # the first press covers the repeat delay
    assert kp.state(0.61).axes == {}  # a tap is a short nudge
    kp.feed("w", 1.0)
    for t in (1.5, 1.55, 1.6, 1.65):  # auto-repeat
        kp.feed("w", t)
    assert kp.state(1.75).axes == {"lefty": -1.0}
    assert kp.state(1.81).axes == {}  # let go: stops within repeat_hold_s
    kp.feed("wd", 2.0)
    assert kp.state(2.1).axes == {"lefty": -1.0, "leftx": 1.0}
    kp.feed(" ", 2.2)
    assert kp.state(2.2).axes == {} and kp.state(2.2).buttons == frozenset()
    kp.feed("m", 3.0)
    assert kp.state(3.0).buttons == {"y"}


def test_holding_a_key_for_a_second_arms():
    core = TeleopCore()
    kp = KeyPad()
    core.step(kp.state(0.0), 0.0)
    core.step(kp.state(0.3), 0.3)  # live
    kp.feed("A", 1.0)
    fired = []
    t = 1.0
    while t < 2.3:
        if t > 1.5:  # the terminal's repeat
            kp.feed("A", t)
        fired += core.step(kp.state(t), t).actions
        t += 0.04
    assert fired == ["arm"]
    kp2, core2 = KeyPad(), TeleopCore()
    core2.step(kp2.state(0.0), 0.0)
    core2.step(kp2.state(0.3), 0.3)
    kp2.feed("A", 1.0)  # one tap
    assert [
        a for i in range(60) for a in core2.step(kp2.state(1.0 + i * 0.04), 1.0 + i * 0.04).actions
    ] == []


def test_terminal_keyboard_reads_a_pty():
    master, slave = pty.openpty()
    try:
        kb = TerminalKeyboard(fd=slave)
        os.write(master, b"wq")
        time.sleep(0.05)
        state = kb.poll(time.monotonic())
        assert state.axes == {"lefty": -1.0, "rightx": -1.0}
        kb.close()
    finally:
        os.close(master)
        os.close(slave)


def test_teleop_in_a_terminal_drives_with_the_keyboard(router, bus_factory, child_env, recorder):
    port = free_port()
    master, slave = pty.openpty()
    env = dict(child_env)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "shared.cli",
            "teleop",
            "--input",
            "keyboard",
            "--station",
            "kb",
            "--port",
            str(port),
            "--connect",
            router,
        ],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        cwd=REPO,
        env=env,
        start_new_session=True,
    )
    os.close(slave)
    out = bytearray()
    try:

        def read_until(text: bytes, timeout: float) -> bool:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                try:
                    if select.select([master], [], [], 0.1)[0]:
                        out.extend(os.read(master, 4096))
                except OSError:
                    break
                if text in out:
                    return True
            return False

        assert read_until(b"keyboard teleop", 30.0), out.decode(errors="replace")
        wait_for(lambda: recorder.holder() == "kb", 10.0, what="kb takes the lease")
        t0 = time.monotonic()
        for _ in range(15):  # held: the terminal's auto-repeat
            os.write(master, b"w")
            time.sleep(0.04)
        recorder.wait_manual(
            lambda m: m.x == 500 and m.source == "kb", t0, what="surge from the w key"
        )
        os.write(master, b" ")
        t1 = time.monotonic()
        recorder.wait_manual(lambda m: m.x == 0, t1, what="space stops")
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        os.close(master)
    assert proc.returncode == 0, out.decode(errors="replace")
